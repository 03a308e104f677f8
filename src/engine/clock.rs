//! The frame clock: absolute deadlines `t0 + n*T`, minimal timer slack, an optional final
//! spin, SCHED_FIFO when permitted, late ticks skipped and counted.
//!
//! [`Ticker::wait`] sleeps to the next deadline with `clock_nanosleep(CLOCK_MONOTONIC,
//! TIMER_ABSTIME)` (elsewhere than Linux: `std::thread::sleep` of the remaining time).
//! Deadlines are computed from the tick index with exact integer arithmetic
//! (`t0 + n * 10^12 / rate_mHz` ns), never by adding periods, so there is no cumulative
//! drift. When the thread wakes after one or more later deadlines have also passed, the
//! ticks in between are skipped (counted, never sent in a burst) and the tick returned is the
//! latest one due.
//!
//! [`prepare_clock_thread`] sets the calling thread's timer slack to 1 ns
//! (`prctl(PR_SET_TIMERSLACK)`, a per-thread setting; the default of 50 µs lets every sleep
//! end up to 50 µs late) and, when asked, raises it to SCHED_FIFO, reporting why not when it
//! is not permitted. Neither touches any other thread.
//!
//! **The final spin** ([`ClockConfig::spin`], default off) sleeps until `spin` before the
//! deadline and then busy-waits on the clock. It trades CPU for the wake-up jitter of the
//! sleep: each tick burns `spin` plus however early the sleep returned, e.g. 50 µs at 1 kHz is
//! 5 % of a core. Without SCHED_FIFO a spin may itself be preempted, so it only pays on an
//! otherwise idle core.

use std::time::Duration;

/// How the clock ticks.
#[derive(Clone, Debug, PartialEq)]
pub struct ClockConfig {
    /// Ticks per second (> 0, at most 100 kHz).
    pub rate_hz: f64,
    /// Busy-wait this long before each deadline (0 = sleep only; see the module doc).
    pub spin: Duration,
    /// Try SCHED_FIFO for the clock thread (needs CAP_SYS_NICE or an rtprio limit).
    pub realtime: bool,
    /// The SCHED_FIFO priority (1..=99) when `realtime`.
    pub fifo_priority: i32,
}

impl Default for ClockConfig {
    fn default() -> Self {
        ClockConfig {
            rate_hz: 100.0,
            spin: Duration::ZERO,
            realtime: true,
            fifo_priority: 10,
        }
    }
}

/// Why a [`ClockConfig`] was refused.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ClockConfigError {
    /// The rate is not in 0 < rate <= 100000 Hz.
    #[error("clock rate {rate_hz} Hz: expected 0 < rate <= 100000")]
    Rate {
        /// The rate given.
        rate_hz: f64,
    },
    /// The SCHED_FIFO priority is not 1..=99.
    #[error("SCHED_FIFO priority {priority}: expected 1..=99")]
    Priority {
        /// The priority given.
        priority: i32,
    },
}

impl ClockConfig {
    /// A clock at `rate_hz` with the defaults otherwise.
    pub fn at(rate_hz: f64) -> Self {
        ClockConfig {
            rate_hz,
            ..Default::default()
        }
    }

    /// Checks the rate and priority.
    pub fn validate(&self) -> Result<(), ClockConfigError> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 100_000.0) {
            return Err(ClockConfigError::Rate {
                rate_hz: self.rate_hz,
            });
        }
        if self.realtime && !(1..=99).contains(&self.fifo_priority) {
            return Err(ClockConfigError::Priority {
                priority: self.fifo_priority,
            });
        }
        Ok(())
    }

    /// The nominal period.
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }
}

/// Nanoseconds on the monotonic clock (CLOCK_MONOTONIC on Linux).
#[inline]
pub fn now_ns() -> u64 {
    #[cfg(target_os = "linux")]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes the timespec it is given; CLOCK_MONOTONIC always exists.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
    }
    #[cfg(not(target_os = "linux"))]
    {
        use std::sync::OnceLock;
        use std::time::Instant;
        static EPOCH: OnceLock<Instant> = OnceLock::new();
        EPOCH.get_or_init(Instant::now).elapsed().as_nanos() as u64
    }
}

/// Sleeps until `deadline` (ns on [`now_ns`]'s clock); returns at once if it has passed.
pub fn sleep_until_ns(deadline: u64) {
    #[cfg(target_os = "linux")]
    {
        let ts = libc::timespec {
            tv_sec: (deadline / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: an absolute sleep on CLOCK_MONOTONIC with a valid timespec.
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            if rc != libc::EINTR {
                break;
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let now = now_ns();
        if deadline > now {
            std::thread::sleep(Duration::from_nanos(deadline - now));
        }
    }
}

/// What [`prepare_clock_thread`] managed to set on the calling thread.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ThreadSetup {
    /// Timer slack in ns after the call (0 when it could not be read).
    pub timer_slack_ns: u64,
    /// Whether the thread runs under SCHED_FIFO.
    pub fifo: bool,
    /// Why SCHED_FIFO was not set, when it was asked for and refused.
    pub fifo_refused: Option<String>,
}

/// Sets the calling thread's timer slack to 1 ns and, with `realtime`, its policy to
/// SCHED_FIFO at `priority`. Per-thread settings only; nothing else in the process changes.
pub fn prepare_clock_thread(realtime: bool, priority: i32) -> ThreadSetup {
    let mut setup = ThreadSetup::default();
    #[cfg(target_os = "linux")]
    {
        // SAFETY: PR_SET_TIMERSLACK / PR_GET_TIMERSLACK take plain integers and affect only
        // the calling thread.
        unsafe {
            libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
            let got = libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0);
            setup.timer_slack_ns = u64::try_from(got).unwrap_or(0);
        }
        if realtime {
            let param = libc::sched_param {
                sched_priority: priority,
            };
            // SAFETY: pthread_self is always valid; the parameter struct is initialised.
            let rc = unsafe {
                libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param)
            };
            if rc == 0 {
                setup.fifo = true;
            } else {
                setup.fifo_refused = Some(format!(
                    "SCHED_FIFO priority {priority} not permitted ({}); the clock runs at normal priority",
                    std::io::Error::from_raw_os_error(rc)
                ));
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = priority;
        if realtime {
            setup.fifo_refused = Some("SCHED_FIFO is only set on Linux".into());
        }
    }
    setup
}

/// One tick of the clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tick {
    /// Tick number since the start (deadline `t0 + index * T`); skipped numbers are absent.
    pub index: u64,
    /// The deadline, ns after `t0`.
    pub offset_ns: u64,
    /// How late the wake-up was, ns after the deadline.
    pub lateness_ns: u64,
    /// Ticks skipped just before this one (their deadlines passed while asleep or busy).
    pub skipped: u64,
}

/// Sleeps to absolute deadlines. Owned by the clock thread; no allocation, no I/O.
#[derive(Debug)]
pub struct Ticker {
    t0: u64,
    rate_mhz: u128,
    spin_ns: u64,
    next: u64,
}

impl Ticker {
    /// A ticker whose tick 0 is due at `t0` (ns on [`now_ns`]'s clock).
    pub fn starting_at(cfg: &ClockConfig, t0: u64) -> Self {
        Ticker {
            t0,
            rate_mhz: (cfg.rate_hz * 1000.0).round().max(1.0) as u128,
            spin_ns: cfg.spin.as_nanos() as u64,
            next: 0,
        }
    }

    /// A ticker whose tick 0 is due now.
    pub fn start_now(cfg: &ClockConfig) -> Self {
        Self::starting_at(cfg, now_ns())
    }

    /// The start, ns on [`now_ns`]'s clock.
    pub fn t0(&self) -> u64 {
        self.t0
    }

    /// Deadline of tick `n`, ns after `t0`: `n * 10^12 / rate_mHz`, exactly.
    #[inline]
    pub fn offset_of(&self, n: u64) -> u64 {
        (u128::from(n) * 1_000_000_000_000 / self.rate_mhz) as u64
    }

    /// The index of the latest tick due at `offset` ns after `t0`.
    #[inline]
    fn due_at(&self, offset: u64) -> u64 {
        let i = (u128::from(offset) * self.rate_mhz / 1_000_000_000_000) as u64;
        // offset_of rounds down, so the next deadline may already be due.
        if self.offset_of(i + 1) <= offset {
            i + 1
        } else {
            i
        }
    }

    /// Moves on to the first deadline not yet passed, without counting the ones before it as
    /// skipped (for a start that happens some time after `t0`). Returns that tick's index.
    pub fn resume(&mut self) -> u64 {
        let since = now_ns().saturating_sub(self.t0);
        let mut i = self.due_at(since);
        if self.offset_of(i) < since {
            i += 1;
        }
        self.next = self.next.max(i);
        self.next
    }

    /// Waits for the next tick and returns it. When its deadline has already passed by a
    /// period or more, the ticks whose deadlines passed are skipped and the latest due one
    /// is returned.
    pub fn wait(&mut self) -> Tick {
        let deadline = self.t0 + self.offset_of(self.next);
        if self.spin_ns > 0 {
            sleep_until_ns(deadline.saturating_sub(self.spin_ns));
            while now_ns() < deadline {
                std::hint::spin_loop();
            }
        } else {
            sleep_until_ns(deadline);
        }
        let now = now_ns();
        let due = self.due_at(now.saturating_sub(self.t0)).max(self.next);
        let skipped = due - self.next;
        let offset = self.offset_of(due);
        self.next = due + 1;
        Tick {
            index: due,
            offset_ns: offset,
            lateness_ns: now.saturating_sub(self.t0 + offset),
            skipped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_exact_multiples() {
        let t = Ticker::starting_at(&ClockConfig::at(100.0), 0);
        assert_eq!(t.offset_of(1), 10_000_000);
        assert_eq!(t.offset_of(360_000), 3_600_000_000_000);
        let t = Ticker::starting_at(&ClockConfig::at(29.97), 0);
        // 29.97 Hz: 2,997 frames take exactly 100 s, however many times that repeats.
        assert_eq!(t.offset_of(2_997), 100_000_000_000);
        assert_eq!(t.offset_of(2_997 * 1_000), 100_000_000_000_000);
        assert_eq!(t.due_at(t.offset_of(12_345)), 12_345);
        assert_eq!(t.due_at(t.offset_of(12_345) - 1), 12_344);
    }

    #[test]
    fn a_late_wake_skips_instead_of_bursting() {
        let cfg = ClockConfig::at(1000.0);
        // Tick 0 was due 5.5 ms ago: ticks 0..=4 are skipped, tick 5 is returned.
        let mut t = Ticker::starting_at(&cfg, now_ns() - 5_500_000);
        let tick = t.wait();
        assert!(tick.index >= 5, "{tick:?}");
        assert_eq!(tick.skipped, tick.index);
        assert!(tick.lateness_ns < 1_000_000 + 50_000_000, "{tick:?}");
        let next = t.wait();
        assert!(next.index > tick.index);
    }

    #[test]
    fn validate_rejects_bad_rates() {
        assert!(ClockConfig::at(0.0).validate().is_err());
        assert!(ClockConfig::at(f64::NAN).validate().is_err());
        assert!(ClockConfig::at(100.0).validate().is_ok());
    }
}
