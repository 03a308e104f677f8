//! What the Zenoh tests share: free TCP ports, the host's arguments, JSON access.

use std::time::Duration;

pub use crate::cli_support::n;
use crate::cli_support::{Finished, Running, smile_args};

/// Neutral frames a host session sends when it shuts down, after the clock's frames.
pub const NEUTRAL_FRAMES: u64 = 2;

/// The fewest frames a 2-s run at 100 Hz must carry: the clock skips the ticks it is late
/// for, and on a shared, busy machine (load 12 on 2 cores) it was late for up to 60 % of them.
/// What the tests check exactly is that every frame sent arrived, in order.
pub const MIN_FRAMES: u64 = 50;

/// A TCP port no socket on 127.0.0.1 had a moment ago (for a Zenoh endpoint).
pub fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free TCP port on 127.0.0.1")
        .port()
}

/// `tcp/127.0.0.1:PORT` on a free port.
pub fn endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_tcp_port())
}

/// `stream --to TO... --fps 100 --duration SECONDS --play smile --json` and `extra`
/// ([`smile_args`]).
pub fn stream_args(to: &[&str], seconds: u64, extra: &[&str]) -> Vec<String> {
    let mut args = smile_args(to, &format!("{seconds}s"));
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

/// Starts `fapstream ARGS` and waits for a stderr line containing `ready`.
pub fn start(args: &[String], ready: &str) -> Running {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let p = Running::start(&refs);
    assert!(
        p.wait_for_stderr(ready, Duration::from_secs(60)),
        "fapstream {args:?} did not print {ready:?}"
    );
    p
}

/// Starts `sim --listen LISTEN --json` and waits until it listens.
pub fn start_sim(listen: &str) -> Running {
    start(
        &["sim", "--listen", listen, "--json"].map(String::from),
        "listening on",
    )
}

/// Runs the host (`fapstream ARGS`) to its end.
pub fn host(args: &[String]) -> Finished {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    Running::start(&refs).finish()
}

/// `sim --listen LISTEN --json` driven by a 2-s `stream --to TO`: the host's run and the
/// head's summary.
pub fn drive_head(listen: &str, to: &str) -> (Finished, serde_json::Value) {
    let sim = start_sim(listen);
    let h = host(&stream_args(&[to], 2, &[]));
    (h, sim.interrupt().json("sim --listen zenoh://"))
}

/// Asserts that a host was refused at the transport: its head heard nothing, and the host,
/// its head silent, failed.
pub fn assert_refused(host: &Finished, sim: &serde_json::Value, what: &str) {
    assert_eq!(n(sim, "/frames_in"), 0, "{what}: {sim:#}");
    assert!(
        !host.status.success(),
        "{what}: the host succeeded: {}",
        host.stdout
    );
}
