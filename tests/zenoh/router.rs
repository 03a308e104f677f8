//! Through a router (`fapstream zenoh-router`, a router-mode Zenoh session: `zenohd` is not
//! packaged here): a host and a head in client mode, the router killed and started again on
//! the same endpoint mid-stream; both sessions reconnect and the stream carries on.

use std::time::Duration;

use crate::cli_support::Running;
use crate::common::{endpoint, n, start, start_sim, stream_args};

fn router(e: &str) -> Running {
    start(
        &["zenoh-router", "--listen", e].map(String::from),
        "zenoh-router:",
    )
}

#[test]
fn a_router_restart_is_survived() {
    let e = endpoint();
    let first = router(&e);
    let key = format!("zenoh://fapstream/head1/frames?connect={e}&mode=client");
    let sim = start_sim(&key);
    // The control queryable's line says the stream has started (the model is fitted).
    let args = stream_args(&[&key], 8, &["--control-zenoh", &key]);
    let host = start(&args, "control: answering Zenoh queries");
    // Two seconds of stream, then the router goes away for one.
    std::thread::sleep(Duration::from_secs(2));
    let first = first.interrupt();
    assert!(first.status.code().is_some(), "{}", first.stderr);
    std::thread::sleep(Duration::from_secs(1));
    let second = router(&e);
    let mut host = host;
    let h = host.finish();
    let s = sim.interrupt();
    let _ = second.interrupt();
    let h = h.json("stream through the router");
    let s = s.json("sim through the router");
    let ctx = format!("host: {h:#}\nsim: {s:#}");
    let sent = n(&h["sinks"][0], "/sent");
    let applied = n(&s, "/frames_applied");
    // 8 s at 100 Hz (the clock may skip a quarter of its ticks on a busy machine); about
    // 1 s of outage and up to 1 s to reconnect (the retry period's longest). A session that
    // did not come back would stop at the first 2 s, a quarter of what the host sent.
    assert!(sent >= 400, "{ctx}");
    assert!(
        applied >= sent / 2 && applied <= sent + 2,
        "the head applied {applied} of {sent}; {ctx}"
    );
    assert_eq!(n(&s, "/frames_stale_applied"), 0, "{ctx}");
    println!("zenoh router restart: host sent {sent}, the head applied {applied}");
}
