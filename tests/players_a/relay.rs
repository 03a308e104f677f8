//! `fapstream relay --from vaps://... / fba+tcp://... / fba+udp://...` (the real binary)
//! against fapstream's own VAPS server and FBA sinks in this process: the relayed
//! recording holds the frames sent, in order.

use std::time::Duration;

use super::common::{free_tcp_port, low, pace, stream, values, wait_for};
use crate::cli_support::Running;

/// Runs a relay from `from` into a recording, feeds 60 frames at 50 fps into the sink at
/// `sink` (which the relay's source connects to or is sent by), and checks the recording.
fn relay_through(from: &str, sink: &str, connected: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("relayed.fap");
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(sink, rx, s.clone())
        .unwrap();
    let to = format!("file://{}", out.display());
    let mut relay = Running::start(&[
        "relay",
        "--from",
        from,
        "--to",
        &to,
        "--fps",
        "50",
        "--until-idle",
        "1s",
        "--duration",
        "60s",
        "--no-realtime",
        "--json",
    ]);
    assert!(
        wait_for(Duration::from_secs(30), || handle
            .stats()
            .own
            .is_some_and(|o| o.value[connected] == 1)),
        "the relay's source never reached {sink}"
    );
    pace(&tx, 0..60, Duration::from_millis(20), &s);
    handle.shutdown();
    let r = relay.finish().json("relay");
    let src = &r["source"];
    assert_eq!(src["frames"], 60, "{src:#}");
    assert_eq!(src["rejected"]["malformed"], 0, "{src:#}");
    let file = fapstream::read_fap_file(&out).unwrap().file;
    let mut got: Vec<Vec<i32>> = file.held().iter().map(low).collect();
    got.retain(|f| f.iter().any(|&v| v != 0));
    got.dedup();
    let sent: Vec<Vec<i32>> = (0..60).map(|i| low(&values(i))).collect();
    // Two clocks at one nominal rate: the relay may skip a frame, never reorder or invent.
    assert!(got.len() >= 45, "{} of 60 frames relayed", got.len());
    let mut at = 0;
    for g in &got {
        let k = sent[at..]
            .iter()
            .position(|w| w == g)
            .unwrap_or_else(|| panic!("a relayed frame that was not sent (after {at})"));
        at += k + 1;
    }
}

#[test]
fn relay_from_a_vaps_server() {
    let port = free_tcp_port();
    relay_through(
        &format!("vaps://127.0.0.1:{port}?rate=50"),
        &format!("vaps://127.0.0.1:{port}"),
        "playing",
    );
}

#[test]
fn relay_from_an_fba_tcp_server() {
    let port = free_tcp_port();
    relay_through(
        &format!("fba+tcp://127.0.0.1:{port}"),
        &format!("fba+tcp://127.0.0.1:{port}"),
        "receivers",
    );
}
