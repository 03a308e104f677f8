//! The hand-over of the latest frame from a source's I/O thread to the clock thread: a
//! triple buffer (the `triple_buffer` crate), lock-free and wait-free on both sides, no
//! allocation after [`handover`] (three [`Handed`] slots made once).
//!
//! The writer ([`HandoverWriter::publish`]) swaps its slot with the middle one and marks it
//! fresh; the reader ([`HandoverFeed`], a [`FrameSource`] on the clock thread) swaps the
//! middle slot with its own when it is fresh. Neither ever waits for the other, and a slot is
//! only ever touched by one side at a time, so a frame is never read half-written. The
//! newest frame wins: one published and replaced before the clock looked is counted as
//! overwritten; a tick with nothing new repeats the last frame (the face holds) and is
//! counted.

use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

use fapstream_protocol::FapValues;
use triple_buffer::{Input, Output};

use super::status::{SourceCounters, bump};
use crate::engine::{FrameSource, PerformerCommand};

/// One frame as handed over.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Handed {
    /// The full frame (every FAP the stream has set so far, held).
    pub values: FapValues,
    /// 1, 2, 3... in publication order (0: nothing published yet).
    pub number: u64,
}

/// The I/O thread's end.
pub struct HandoverWriter {
    input: Input<Handed>,
    number: u64,
    counters: Arc<SourceCounters>,
}

impl std::fmt::Debug for HandoverWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HandoverWriter")
            .field("published", &self.number)
            .finish()
    }
}

/// The clock thread's end: a [`FrameSource`] giving the latest frame at every tick.
pub struct HandoverFeed {
    output: Output<Handed>,
    last: u64,
    counters: Arc<SourceCounters>,
}

impl std::fmt::Debug for HandoverFeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HandoverFeed")
            .field("last", &self.last)
            .finish()
    }
}

/// A hand-over counting into `counters` (`handed_over`, `overwritten`, `taken`,
/// `repeated_ticks`); the feed ends when `counters.running` is cleared.
pub fn handover(counters: Arc<SourceCounters>) -> (HandoverWriter, HandoverFeed) {
    let (input, output) = triple_buffer::triple_buffer(&Handed::default());
    (
        HandoverWriter {
            input,
            number: 0,
            counters: counters.clone(),
        },
        HandoverFeed {
            output,
            last: 0,
            counters,
        },
    )
}

impl HandoverWriter {
    /// Hands `values` over as the newest frame. Never blocks, never allocates.
    pub fn publish(&mut self, values: &FapValues) {
        self.number += 1;
        let slot = self.input.input_buffer_mut();
        slot.values = *values;
        slot.number = self.number;
        if self.input.publish() {
            bump(&self.counters.overwritten);
        }
        bump(&self.counters.handed_over);
    }

    /// Frames published so far.
    pub fn published(&self) -> u64 {
        self.number
    }
}

impl HandoverFeed {
    /// The latest frame into `out`; whether it is one the clock had not taken yet.
    pub fn latest(&mut self, out: &mut FapValues) -> bool {
        self.output.update();
        let slot = self.output.output_buffer();
        *out = slot.values;
        if slot.number != self.last {
            self.last = slot.number;
            true
        } else {
            false
        }
    }
}

impl FrameSource for HandoverFeed {
    fn frame(&mut self, _now_ns: u64, out: &mut FapValues) -> bool {
        // Read `running` first: a frame handed over just before the producer ended is still
        // delivered (this call returns true), and the end is reported on the next call.
        let running = self.counters.running.load(Relaxed);
        if self.latest(out) {
            bump(&self.counters.taken);
            true
        } else {
            bump(&self.counters.repeated_ticks);
            running
        }
    }

    fn command(&mut self, cmd: PerformerCommand, now_ns: u64) {
        let _ = (cmd, now_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(n: i32) -> FapValues {
        let mut v = FapValues::default();
        for fap in 3..=68 {
            v.set(fap, n);
        }
        v
    }

    /// A writer publishing as fast as it can and a reader taking as fast as it can: every
    /// frame read is whole (all its values equal, none torn between two writes) and numbers
    /// never go back. Not a proof (no loom), but a torn or reordered read shows up here.
    #[test]
    fn frames_cross_whole_and_in_order_under_contention() {
        let counters = Arc::new(SourceCounters::default());
        counters.running.store(true, Relaxed);
        let (mut writer, mut feed) = handover(counters.clone());
        const N: i32 = 200_000;
        let producer = std::thread::spawn(move || {
            for n in 1..=N {
                writer.publish(&frame(n));
            }
            writer.published()
        });
        let mut out = FapValues::default();
        let mut last = 0;
        let mut fresh = 0u64;
        while last < N {
            if feed.latest(&mut out) {
                fresh += 1;
                let first = out.get(3).unwrap_or(-1);
                assert!(first > last, "went back from {last} to {first}");
                for fap in 3..=68 {
                    assert_eq!(out.get(fap), Some(first), "frame {first} torn at FAP {fap}");
                }
                last = first;
            }
        }
        assert_eq!(producer.join().unwrap(), N as u64);
        let c = counters.snapshot("test");
        assert_eq!(c.handed_over, N as u64);
        // Every frame was either taken by the reader or overwritten before it looked.
        assert_eq!(fresh + c.overwritten, N as u64, "{c:?} fresh {fresh}");
    }

    #[test]
    fn the_feed_repeats_the_last_frame_and_ends_with_the_source() {
        let counters = Arc::new(SourceCounters::default());
        counters.running.store(true, Relaxed);
        let (mut writer, mut feed) = handover(counters.clone());
        let mut out = FapValues::default();
        assert!(feed.frame(0, &mut out));
        assert_eq!(out, FapValues::default());
        writer.publish(&frame(7));
        assert!(feed.frame(1, &mut out));
        assert!(feed.frame(2, &mut out));
        assert_eq!(out, frame(7));
        let c = counters.snapshot("test");
        assert_eq!((c.taken, c.repeated_ticks), (1, 2));
        // A frame handed over just before the end is still delivered; then the end.
        writer.publish(&frame(8));
        counters.running.store(false, Relaxed);
        assert!(feed.frame(3, &mut out));
        assert_eq!(out, frame(8));
        assert!(!feed.frame(4, &mut out));
    }
}
