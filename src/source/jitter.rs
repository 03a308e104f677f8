//! [`JitterBuffer`]: frames coming in are held and released at their sender timestamp plus a
//! fixed delay, so the network's jitter does not reach the face. The rules and their counts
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
