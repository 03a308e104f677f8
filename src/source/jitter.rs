//! [`JitterBuffer`]: frames coming in are held and released at their sender timestamp plus a
//! delay (fixed, or sized from the measured jitter), so the network's jitter does not reach
//! the face. The rules and their counts
//! are the protocol's playout buffer's ([`PlayoutBuffer`], `PROTOCOL.md` §11.2: order by
//! sequence number, late frames released within a tolerance or dropped, due times pulled in
//! to a limit, overflow forcing the oldest out); this module supplies the clock map it needs.
//!
//! **The clock map** is estimated from the frames themselves, with no exchange with the
//! sender: `arrival - timestamp` is the offset between the two clocks plus the frame's
//! transit; its minimum over a sliding window (two windows of [`OFFSET_WINDOW_US`]) is the
//! offset plus the fastest transit, so the fastest frame is due after exactly the delay and a
//! slower one after less, down to 0 (and late beyond that). A sample more than
//! [`OFFSET_RESET_US`] above the estimate (the sender's clock jumped back, e.g. it
//! restarted) restarts the estimate; a new upstream session clears the buffer
//! ([`JitterBuffer::clear`]).
//!
//! **Sizing.** [`JitterBuffer::new`] holds frames for a fixed delay. [`JitterBuffer::sized`]
//! sizes the delay from what the source's timing shows: a [`JitterEstimate`] (RFC 3550
//! §6.4.1's inter-arrival jitter: the smoothed absolute change of `arrival - timestamp`
//! from one frame to the next) measured on every frame, and a delay of
//! [`JITTER_MULTIPLE`] times it (a spread that rarely reaches it), within the bounds given,
//! re-set when it moved by more than [`RESIZE_STEP_US`]. A steady sender gets the floor
//! (little latency), a jittery one as much delay as its jitter needs.
//!
//! Fixed capacity ([`JITTER_CAPACITY`] frames, about 22 KB), no allocation after
//! [`JitterBuffer::new`].

use fapstream_protocol::FapValues;
use fapstream_protocol::playout::{
    PlayoutBuffer, PlayoutConfig, PlayoutCounters, Pushed, Released,
};
use fapstream_protocol::time_sync::ClockMap;

/// Frames the jitter buffer holds at most: 640 ms at 100 Hz (a frame arriving when it is
/// full forces the oldest out, counted).
pub const JITTER_CAPACITY: usize = 64;
/// Length of one window of the transit-minimum estimate, µs.
pub const OFFSET_WINDOW_US: u64 = 2_000_000;
/// A sample this far above the estimate restarts it, µs.
pub const OFFSET_RESET_US: u32 = 1_000_000;

/// A sized buffer's delay is this many times the measured jitter.
pub const JITTER_MULTIPLE: f64 = 4.0;
/// A sized buffer's delay is re-set when the wanted one differs by more than this, µs.
pub const RESIZE_STEP_US: u32 = 2_000;
/// Frames measured before a sized buffer first sets its delay from them.
pub const SIZING_SAMPLES: u64 = 8;
/// The smallest delay a source sizes from the jitter by default, µs.
pub const SIZED_FLOOR_US: u32 = 5_000;
/// The largest delay a source sizes from the jitter by default, µs (what it starts at).
pub const SIZED_CEIL_US: u32 = 200_000;

/// The inter-arrival jitter of a stream (RFC 3550 §6.4.1): the running mean, with gain
/// 1/16, of |D|, where D is how much longer (or shorter) a frame took in transit than the
/// one before (`arrival - timestamp`, mod 2^32 µs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JitterEstimate {
    last_transit: Option<u32>,
    jitter_us: f64,
    samples: u64,
}

impl JitterEstimate {
    /// Measures a frame sent at `timestamp_us` (the sender's clock) arriving at `arrival_us`.
    pub fn sample(&mut self, timestamp_us: u32, arrival_us: u64) {
        let transit = (arrival_us as u32).wrapping_sub(timestamp_us);
        if let Some(prev) = self.last_transit {
            let d = f64::from((transit.wrapping_sub(prev) as i32).unsigned_abs());
            // A jump over a second is a sender restart, not jitter.
            if d < 1e6 {
                self.jitter_us += (d - self.jitter_us) / 16.0;
            }
        }
        self.last_transit = Some(transit);
        self.samples += 1;
    }

    /// The jitter, µs.
    pub fn jitter_us(&self) -> f64 {
        self.jitter_us
    }

    /// Frames measured.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The delay this jitter needs: [`JITTER_MULTIPLE`] × the jitter, within
    /// `floor_us..=ceil_us`.
    pub fn delay_us(&self, floor_us: u32, ceil_us: u32) -> u32 {
        let want = (self.jitter_us * JITTER_MULTIPLE).round();
        (want.min(f64::from(u32::MAX)) as u32).clamp(floor_us, ceil_us.max(floor_us))
    }
}

/// Whether `a` is below `b` as offsets mod 2^32 (wrap-safe, within ±35 min).
fn below(a: u32, b: u32) -> bool {
    (a.wrapping_sub(b) as i32) < 0
}

/// The windowed minimum of `arrival - timestamp` (mod 2^32).
#[derive(Clone, Copy, Debug, Default)]
struct TransitMinimum {
    current: Option<u32>,
    previous: Option<u32>,
    window_start_us: u64,
}

impl TransitMinimum {
    fn sample(&mut self, host_timestamp_us: u32, now_us: u64) -> u32 {
        let sample = (now_us as u32).wrapping_sub(host_timestamp_us);
        if let Some(estimate) = self.estimate()
            && sample.wrapping_sub(estimate) as i32 > OFFSET_RESET_US as i32
        {
            *self = TransitMinimum::default();
        }
        if self.current.is_none() && self.previous.is_none() {
            self.window_start_us = now_us;
        }
        if now_us >= self.window_start_us.saturating_add(OFFSET_WINDOW_US) {
            self.previous = self.current.take();
            self.window_start_us = now_us;
        }
        self.current = Some(match self.current {
            Some(c) if below(c, sample) => c,
            _ => sample,
        });
        self.estimate().unwrap_or(sample)
    }

    fn estimate(&self) -> Option<u32> {
        match (self.current, self.previous) {
            (Some(c), Some(p)) => Some(if below(p, c) { p } else { c }),
            (c, p) => c.or(p),
        }
    }
}

/// Incoming frames held for a delay (see the module doc).
#[derive(Clone, Debug)]
pub struct JitterBuffer {
    buffer: PlayoutBuffer<FapValues, JITTER_CAPACITY>,
    transit: TransitMinimum,
    /// `Some((floor, ceil))`: the delay is sized from `estimate` within these bounds, µs.
    sizing: Option<(u32, u32)>,
    estimate: JitterEstimate,
}

impl JitterBuffer {
    /// A buffer holding frames for `delay_us` beyond the fastest transit; frames late by at
    /// most `late_tolerance_us` are released at once, later ones dropped.
    pub fn new(delay_us: u32, late_tolerance_us: u32) -> Self {
        let config = PlayoutConfig {
            delay_us,
            late_tolerance_us,
            max_ahead_us: delay_us.saturating_mul(2).max(100_000),
        };
        JitterBuffer {
            buffer: PlayoutBuffer::new(config),
            transit: TransitMinimum::default(),
            sizing: None,
            estimate: JitterEstimate::default(),
        }
    }

    /// A buffer whose delay is sized from the measured jitter (see the module doc), within
    /// `floor_us..=ceil_us`; it starts at `ceil_us` until [`SIZING_SAMPLES`] frames were
    /// measured (safe before anything is known).
    pub fn sized(floor_us: u32, ceil_us: u32, late_tolerance_us: u32) -> Self {
        let mut j = JitterBuffer::new(ceil_us.max(floor_us), late_tolerance_us);
        j.sizing = Some((floor_us, ceil_us.max(floor_us)));
        j
    }

    /// The jitter measured so far.
    pub fn estimate(&self) -> JitterEstimate {
        self.estimate
    }

    fn resize(&mut self) {
        let Some((floor, ceil)) = self.sizing else {
            return;
        };
        if self.estimate.samples() < SIZING_SAMPLES {
            return;
        }
        let want = self.estimate.delay_us(floor, ceil);
        let config = self.buffer.config();
        if want.abs_diff(config.delay_us) > RESIZE_STEP_US {
            self.buffer.set_config(PlayoutConfig {
                delay_us: want,
                max_ahead_us: want.saturating_mul(2).max(100_000),
                ..config
            });
        }
    }

    /// The configuration in force.
    pub fn config(&self) -> PlayoutConfig {
        self.buffer.config()
    }

    /// Offers one frame (its header's `seq` and `timestamp_us`) arriving at `now_us`. An
    /// [`Pushed::Overflow`] carries a frame to hand over at once.
    pub fn push(
        &mut self,
        seq: u16,
        host_timestamp_us: u32,
        values: FapValues,
        now_us: u64,
    ) -> Pushed<FapValues> {
        self.estimate.sample(host_timestamp_us, now_us);
        self.resize();
        let offset_us = self.transit.sample(host_timestamp_us, now_us);
        let map = ClockMap {
            reference_device_us: now_us,
            offset_us,
            skew_ppb: 0,
            rtt_us: 0,
        };
        self.buffer
            .push(seq, host_timestamp_us, values, now_us, Some(&map))
    }

    /// The next frame due by `now_us` (call until `None`).
    pub fn pop_due(&mut self, now_us: u64) -> Option<Released<FapValues>> {
        self.buffer.pop_due(now_us)
    }

    /// When the next held frame is due, µs.
    pub fn next_due(&self) -> Option<u64> {
        self.buffer.next_due()
    }

    /// Frames held now.
    pub fn len(&self) -> usize {
        self.buffer.len()
    }

    /// Whether no frame is held.
    pub fn is_empty(&self) -> bool {
        self.buffer.is_empty()
    }

    /// The playout rules' counts so far.
    pub fn counters(&self) -> PlayoutCounters {
        self.buffer.counters()
    }

    /// Drops every held frame, the sequence history and the transit estimate (a new upstream
    /// session, a stop, a watchdog trip); returns how many frames were dropped.
    pub fn clear(&mut self) -> usize {
        self.transit = TransitMinimum::default();
        self.estimate = JitterEstimate::default();
        self.buffer.clear()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(n: i32) -> FapValues {
        let mut v = FapValues::default();
        v.set(3, n);
        v
    }

    /// Frames sent every 10 ms arrive with 0..=30 ms of jitter: they leave 10 ms apart, at
    /// their timestamp plus the fastest transit plus the delay, whatever their arrival.
    #[test]
    fn jittered_arrivals_leave_evenly_spaced() {
        let mut j = JitterBuffer::new(40_000, 20_000);
        let host0 = 7_000_000u32;
        let jitter = [0u64, 30_000, 5_000, 20_000, 0, 25_000, 10_000, 0];
        let mut out = Vec::new();
        let mut arrivals: Vec<(u64, u16)> = jitter
            .iter()
            .enumerate()
            .map(|(i, j)| (1_000_000 + i as u64 * 10_000 + j, i as u16))
            .collect();
        arrivals.sort();
        let mut now = 1_000_000;
        let mut next = arrivals.into_iter().peekable();
        while now < 1_300_000 {
            while let Some(&(at, seq)) = next.peek()
                && at <= now
            {
                let ts = host0 + u32::from(seq) * 10_000;
                assert!(matches!(
                    j.push(seq, ts, v(i32::from(seq)), now),
                    Pushed::Queued { .. }
                ));
                next.next();
            }
            while let Some(r) = j.pop_due(now) {
                out.push((now, r.seq));
            }
            now += 1_000;
        }
        let seqs: Vec<u16> = out.iter().map(|o| o.1).collect();
        assert_eq!(seqs, (0..8).collect::<Vec<u16>>());
        for (k, (at, _)) in out.iter().enumerate() {
            assert_eq!(*at, 1_040_000 + k as u64 * 10_000, "{out:?}");
        }
        let c = j.counters();
        assert_eq!((c.queued, c.released, c.late_released), (8, 8, 0));
    }

    #[test]
    fn a_frame_later_than_the_tolerance_is_dropped_and_counted() {
        let mut j = JitterBuffer::new(20_000, 10_000);
        assert!(matches!(
            j.push(0, 0, v(0), 1_000_000),
            Pushed::Queued { .. }
        ));
        // Sent 10 ms later, arriving 45 ms later: 15 ms late beyond the 20 ms delay.
        assert_eq!(j.push(1, 10_000, v(1), 1_045_000), Pushed::DroppedLate);
        // 5 ms past its due time: released at once.
        assert!(
            matches!(j.push(2, 20_000, v(2), 1_045_000), Pushed::Queued { due_us } if due_us == 1_045_000)
        );
        let c = j.counters();
        assert_eq!((c.late_dropped, c.late_released), (1, 1));
    }

    /// A steady stream gets the floor; one arriving with ±15 ms of jitter gets about four
    /// times its measured jitter, and frames then leave evenly spaced.
    #[test]
    fn a_sized_buffer_follows_the_measured_jitter() {
        let run = |spread: u64| {
            let mut j = JitterBuffer::sized(5_000, 200_000, 20_000);
            let mut seed = 12345u64;
            for i in 0..400u64 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let jitter = if spread == 0 {
                    0
                } else {
                    (seed >> 33) % spread
                };
                let now = 1_000_000 + i * 10_000 + jitter;
                j.push(i as u16, (i * 10_000) as u32, v(i as i32), now);
                while j.pop_due(now).is_some() {}
            }
            (j.config().delay_us, j.estimate().jitter_us())
        };
        assert_eq!(run(0).0, 5_000);
        let (delay, jitter) = run(30_000);
        assert!((5_000.0..15_000.0).contains(&jitter), "{jitter}");
        assert!(
            (f64::from(delay) - 4.0 * jitter).abs() <= 2_500.0,
            "delay {delay} for jitter {jitter}"
        );
    }

    #[test]
    fn a_sender_clock_jumping_back_restarts_the_estimate() {
        let mut j = JitterBuffer::new(20_000, 10_000);
        j.push(0, 50_000_000, v(0), 1_000_000);
        // The sender restarted: timestamps from 0 again. Without the reset every frame would
        // be ~50 s late.
        assert!(
            matches!(j.push(1, 1_000, v(1), 1_100_000), Pushed::Queued { due_us } if due_us == 1_120_000)
        );
    }
}
