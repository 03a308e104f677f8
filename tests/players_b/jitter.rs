//! The relay's jitter buffer sized from the source's timing: `relay --from udp://...` without
//! `delay_ms` measures the stream's inter-arrival jitter and sets its delay from it (starting
//! at the 200-ms ceiling until it has measured), instead of holding every frame a fixed time.

use serde_json::Value;

use crate::cli_support::{free_udp_port, relay_until_idle, smile_summary};

fn n(v: &Value, path: &str) -> u64 {
    v.pointer(path)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("{path} missing in {v:#}"))
}

#[test]
fn the_udp_relay_sizes_its_delay_from_the_stream_s_jitter() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_udp_port();
    let from = format!("udp://127.0.0.1:{port}");
    let out = dir.path().join("relayed.fap");
    let relayed = format!("file://{}", out.display());
    let mut relay = relay_until_idle(&from, &[&relayed], "1s", &[]);
    let to = format!("udp://127.0.0.1:{port}");
    smile_summary(&[&to], "2s");
    let r = relay.finish().json("relay");
    let s = &r["source"];
    let j = &s["jitter"];
    let delay_ms = n(j, "/delay_ms");
    // Sized: off the 200-ms ceiling it starts at, at or above the 5-ms floor (a loopback
    // stream's jitter is a few ms, more on a loaded machine).
    assert!((5..200).contains(&delay_ms), "delay {delay_ms} ms: {s:#}");
    let frames = n(s, "/frames");
    assert!(frames >= 150, "{s:#}");
    assert_eq!(n(j, "/queued"), frames, "{s:#}");
    assert_eq!(n(j, "/holding"), 0, "{s:#}");
    assert_eq!(
        n(j, "/released") + n(j, "/cleared") + n(j, "/late_dropped"),
        frames,
        "{s:#}"
    );
    println!(
        "sized jitter buffer: {delay_ms} ms for {frames} frames ({} held back, {} late)",
        n(s, "/held"),
        n(s, "/late")
    );
}
