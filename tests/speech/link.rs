//! The speech source through a real link: `fapstream say --to udp://...` (the protocol's UDP
//! link) to `fapstream sim --listen udp://...`, a simulated head in another process.

use std::time::Duration;

use super::cli_support::{Running, free_udp_port};
use super::synthesise;

#[test]
fn say_over_udp_reaches_a_simulated_head() {
    if synthesise("hello").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let listen = format!("udp://127.0.0.1:{}", free_udp_port());
    let sim = Running::start(&["sim", "--listen", &listen, "--json"]);
    assert!(
        sim.wait_for_stderr("listening on", Duration::from_secs(60)),
        "sim --listen did not start"
    );
    let wav = dir.path().join("udp.wav");
    let mut host = Running::start(&[
        "say",
        "Bob made a map",
        "--to",
        &listen,
        "--people",
        "2",
        "--wav",
        wav.to_str().unwrap(),
        "--json",
    ]);
    let h = host.finish().json("say --to udp");
    let s = sim.interrupt().json("sim --listen");
    let sink = &h["sinks"][0];
    let sent = sink["sent"].as_u64().unwrap();
    assert!(sent >= 25, "{sink}");
    let applied = s["frames_applied"].as_u64().unwrap();
    assert!(
        applied + 2 >= sent,
        "the head applied {applied} of {sent}: {s}"
    );
    assert_eq!(s["frames_corrupted_applied"], 0, "{s}");
    assert!(
        sink["device"]["messages"].as_u64().unwrap() >= 1,
        "the head answered: {sink}"
    );
    assert!(
        h["speech"]["lip_sync"]["max_ms"].as_f64().unwrap() <= 100.0,
        "{}",
        h["speech"]
    );
}
