//! `fapstream relay --from vaps://... / fba+tcp://... / fba+udp://...` (the real binary)
//! against fapstream's own VAPS server and FBA sinks in this process: the relayed
//! recording holds the frames sent, in order, and the summary says what the source's
//! jitter buffer held back.

use std::time::Duration;

use serde_json::Value;

use super::common::{assert_in_order, free_tcp_port, low, pace, stream, values, wait_for};
use crate::cli_support::relay_until_idle;

/// How the test's sender paces its 60 frames at 50 fps.
#[derive(Clone, Copy, PartialEq)]
enum Pacing {
    /// One every 20 ms.
    Even,
    /// Five at once every 100 ms (up to 80 ms of jitter).
    Bursts,
}

/// Runs a relay from `from` into a recording, feeds 60 frames at 50 fps into the sink at
/// `sink` (which the relay's source connects to or is sent by; `{port}` in both is a free
/// port), checks the recording and returns the source's part of the relay's summary.
fn relay_through(from: &str, sink: &str, connected: &str, pacing: Pacing) -> Value {
    let port = free_tcp_port().to_string();
    let (from, sink) = (
        &from.replace("{port}", &port),
        &sink.replace("{port}", &port),
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("relayed.fap");
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(sink, rx, s.clone())
        .unwrap();
    let to = format!("file://{}", out.display());
    let mut relay = relay_until_idle(from, &[&to], "1s", &["--fps", "50"]);
    assert!(
        wait_for(Duration::from_secs(30), || handle
            .stats()
            .own
            .is_some_and(|o| o.value[connected] == 1)),
        "the relay's source never reached {sink}"
    );
    match pacing {
        Pacing::Even => pace(&tx, 0..60, Duration::from_millis(20), &s),
        Pacing::Bursts => {
            for k in 0..12 {
                pace(&tx, k * 5..k * 5 + 5, Duration::ZERO, &s);
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    handle.shutdown();
    let r = relay.finish().json("relay");
    let src = &r["source"];
    assert_eq!(src["frames"], 60, "{src:#}");
    assert_eq!(src["rejected"]["malformed"], 0, "{src:#}");
    let file = fapstream::fap::text::read_fap_file(&out).unwrap().file;
    let mut got: Vec<Vec<i32>> = file.held().iter().map(low).collect();
    got.retain(|f| f.iter().any(|&v| v != 0));
    got.dedup();
    let sent: Vec<Vec<i32>> = (0..60).map(|i| low(&values(i))).collect();
    // Two clocks at one nominal rate: the relay may skip a frame, never reorder or invent.
    // A sized buffer starts at 200 ms and comes down to what the jitter needs 2 ms a frame,
    // so over these 60 frames it plays about 10% fast and the clock skips ~6 of them;
    // bursts: the first burst's frames are all due at once (the transit estimate has seen
    // only them); and a loaded machine stalls the relay's clock now and then.
    let least = if pacing == Pacing::Even { 40 } else { 36 };
    println!("{from}: {} of 60 frames relayed", got.len());
    assert!(
        got.len() >= least,
        "{from}: {} of 60 frames relayed",
        got.len()
    );
    assert_in_order(&got, &sent, from);
    src.clone()
}

/// The source's jitter buffer took every frame in and let none stay behind; returns
/// (delay ms, frames held back until their time).
fn jitter_took_all(src: &Value) -> (u64, u64) {
    let j = &src["jitter"];
    let n = |k: &str| {
        j[k].as_u64()
            .unwrap_or_else(|| panic!("jitter.{k}: {src:#}"))
    };
    // Taken in, or dropped as too late (a hiccup of this shared machine) or out of order.
    assert_eq!(
        n("queued") + n("late_dropped") + n("stale_dropped") + n("duplicates_dropped"),
        60,
        "{src:#}"
    );
    assert!(n("queued") >= 50, "{src:#}");
    assert_eq!(n("released"), n("queued"), "{src:#}");
    assert_eq!(n("holding"), 0, "{src:#}");
    (n("delay_ms"), src["held"].as_u64().unwrap())
}

const VAPS: [&str; 3] = [
    "vaps://127.0.0.1:{port}?rate=50",
    "vaps://127.0.0.1:{port}",
    "playing",
];
const FBA: [&str; 3] = [
    "fba+tcp://127.0.0.1:{port}",
    "fba+tcp://127.0.0.1:{port}",
    "receivers",
];

#[test]
fn relay_from_a_vaps_server() {
    let src = relay_through(VAPS[0], VAPS[1], VAPS[2], Pacing::Even);
    let (_, held) = jitter_took_all(&src);
    assert!(held >= 50, "{src:#}");
}

#[test]
fn relay_from_an_fba_tcp_server() {
    jitter_took_all(&relay_through(FBA[0], FBA[1], FBA[2], Pacing::Even));
}

/// Frames arriving in bursts: both sources size their buffer from the jitter the stream's
/// timing shows (well above the 5 ms a steady stream gets) and hold the frames back.
#[test]
fn bursty_vaps_and_fba_streams_are_held_back_by_a_sized_buffer() {
    for [from, sink, connected] in [VAPS, FBA] {
        let src = relay_through(from, sink, connected, Pacing::Bursts);
        let (delay_ms, held) = jitter_took_all(&src);
        assert!(
            delay_ms >= 20,
            "{from}: a {delay_ms} ms delay for bursts: {src:#}"
        );
        assert!(held >= 40, "{from}: {held} of 60 held back: {src:#}");
        println!("{from}: bursts held back by a {delay_ms} ms buffer ({held} of 60 frames)");
    }
}

/// `delay_ms=0`: no jitter buffer, frames go to the clock as they come.
#[test]
fn delay_ms_0_relays_without_a_jitter_buffer() {
    let from = format!("{}?delay_ms=0", FBA[0]);
    let src = relay_through(&from, FBA[1], FBA[2], Pacing::Even);
    assert!(src["jitter"].is_null(), "{src:#}");
    assert_eq!(src["held"], 0, "{src:#}");
}
