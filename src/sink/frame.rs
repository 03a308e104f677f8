//! [`OutFrame`], the value the pipeline hands every sink, and [`StreamInfo`], what a sink
//! learns about the stream when it starts.

use std::time::Instant;

use fapstream_protocol::FapValues;

/// One FAP frame to deliver.
///
/// `values` carries the full state the stream drives (every driven FAP in the mask, absolute
/// values, never deltas), so a sink may send any frame as a key frame (a protocol session
/// does at a regular interval and after every reconnect, `PROTOCOL.md` §5.3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutFrame {
    /// The FAPs of this frame: mask, FAP 1 (viseme), FAP 2 (expression) and FAPs 3..=68.
    pub values: FapValues,
    /// Host time the frame is meant for (its clock deadline), µs on the pipeline's monotonic
    /// clock (from its start). Protocol links send it truncated to the header's u32.
    pub timestamp_us: u64,
    /// The producer asks for a key frame (for example after a mask change). Sinks add key
    /// frames of their own; they never drop one the producer asked for without counting it.
    pub key_frame: bool,
    /// The clock tick this frame was built at (0, 1, 2, ...; skipped ticks leave gaps).
    pub tick: u64,
}

impl OutFrame {
    /// A frame of `values` at tick `tick` and time `timestamp_us`, no key frame requested.
    pub fn new(values: FapValues, tick: u64, timestamp_us: u64) -> Self {
        OutFrame {
            values,
            timestamp_us,
            key_frame: false,
            tick,
        }
    }
}

/// What a sink is told about the stream when it is spawned.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamInfo {
    /// Frames per second the pipeline's clock runs at (sent in the protocol's Hello, written
    /// into `.fap`/`.fba` headers).
    pub rate_hz: f64,
    /// A name for the stream (the `.fap` header's name field).
    pub name: String,
    /// The instant [`OutFrame::timestamp_us`] counts from (the pipeline's start); sinks
    /// stamp their own messages (Hello, Heartbeat, commands) on the same clock.
    pub origin: Instant,
}

impl Default for StreamInfo {
    fn default() -> Self {
        StreamInfo {
            rate_hz: 25.0,
            name: "fapstream".to_string(),
            origin: Instant::now(),
        }
    }
}
