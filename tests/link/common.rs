//! Helpers shared by the link tests.

use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use fapstream::protocol::FapValues;
use fapstream::protocol::message::Message;
use fapstream::sink::{OutFrame, SinkHandle, StreamInfo};

/// A frame whose values depend on `i`: FAPs 3..=20 driven (so any frame is a full key frame).
pub fn values(i: u64) -> FapValues {
    let mut v = FapValues::default();
    for fap in 3..=20usize {
        v.set(fap, (i as i32 * 7 + fap as i32 * 13) % 400 - 200);
    }
    v
}

/// Frame `i` of a stream at `rate_hz`, stamped on `origin`.
pub fn frame(i: u64, stream: &StreamInfo) -> OutFrame {
    let ts = (i as f64 * 1e6 / stream.rate_hz) as u64;
    OutFrame::new(values(i), i, ts)
}

/// A stream description at `rate_hz`.
pub fn stream(rate_hz: f64) -> StreamInfo {
    StreamInfo {
        rate_hz,
        name: "link-test".to_string(),
        origin: Instant::now(),
    }
}

/// Sends frames `range` at `period` intervals.
pub fn pace(tx: &Sender<OutFrame>, range: std::ops::Range<u64>, period: Duration, s: &StreamInfo) {
    let start = Instant::now();
    for (k, i) in range.enumerate() {
        let due = start + period * k as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        tx.send(frame(i, s)).expect("sink worker alive");
    }
}

pub use crate::cli_support::wait_for;

/// The FapFrame body of a message, if it is one.
pub fn fap_frame(m: &Message) -> Option<&fapstream::protocol::message::FapFrame> {
    match &m.body {
        fapstream::protocol::message::Body::FapFrame(f) => Some(f),
        _ => None,
    }
}

/// A device's Hello (what a head answers ours with).
pub fn device_hello(channels: u8) -> fapstream::protocol::message::Hello {
    use fapstream::protocol::message::{Hello, Identity, capabilities};
    Hello {
        min_version: 1,
        max_version: 1,
        channel_count: channels,
        max_rate_hz: 200,
        capabilities: capabilities::FAP_FRAMES | capabilities::TELEMETRY,
        faps_supported: values(0).mask,
        session: 0,
        identity: Identity {
            vendor_id: 0xFA57,
            model_id: 1,
            firmware: [1, 2, 3],
            unique_id: 42,
        },
        links: 0,
        heartbeat_interval_ms: 0,
        telemetry_interval_ms: 0,
        playout_delay_ms: 0,
        stop_id: 1,
        replay_floor: 0,
    }
}

/// Sends frames `range` one at a time: each goes `period` after the worker took the previous
/// one, so the worker is never handed a backlog.
///
/// Why not [`pace`]: under load the worker thread can be held off the CPU for several periods;
/// it then finds two or more frames waiting and sends them back to back, and the baud-rate
/// budget rightly drops every frame beyond "one on the wire, one waiting"
/// ([`fapstream::link::DropReason::Bandwidth`]). That is the link doing its job, but a test that
/// then waits for every frame times out: with a busy core beside it, 29 runs in 30 of the two
/// tests below failed that way (`dropped_at_sender` 2-19, `errors` 0). Tests of the budget
/// itself use [`pace`].
pub fn pace_one_by_one(
    tx: &Sender<OutFrame>,
    range: std::ops::Range<u64>,
    period: Duration,
    s: &StreamInfo,
    handle: &SinkHandle,
) {
    for i in range {
        std::thread::sleep(period);
        let taken = handle.stats().frames_in;
        tx.send(frame(i, s)).expect("sink worker alive");
        assert!(
            wait_for(Duration::from_secs(5), || handle.stats().frames_in > taken),
            "the worker did not take frame {i}: {:?}",
            handle.stats()
        );
    }
}
