//! What the Zenoh tests share: free TCP ports, the host's arguments, JSON access.

use std::time::Duration;

use serde_json::Value;

use crate::cli_support::{Finished, Running};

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

/// The number at `path` in `v`, failing the test with `v` when absent.
pub fn n(v: &Value, path: &str) -> u64 {
    v.pointer(path)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("{path} missing in {v:#}"))
}

/// `stream --to TO... --fps 100 --duration SECONDS --play smile --json` and `extra`.
pub fn stream_args(to: &[&str], seconds: u64, extra: &[&str]) -> Vec<String> {
    let mut args = vec!["stream".to_string()];
    for t in to {
        args.push("--to".into());
        args.push(t.to_string());
    }
    let duration = format!("{seconds}s");
    for a in [
        "--fps",
        "100",
        "--duration",
        &duration,
        "--play",
        "smile",
        "--people",
        "3",
        "--no-realtime",
        "--json",
    ] {
        args.push(a.into());
    }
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

/// `relay --from FROM --to TO --until-idle 1s --json`, started and listening.
pub fn start_relay(from: &str, to: &str) -> Running {
    start(
        &[
            "relay",
            "--from",
            from,
            "--to",
            to,
            "--until-idle",
            "1s",
            "--duration",
            "120s",
            "--no-realtime",
            "--json",
        ]
        .map(String::from),
        "relay: from",
    )
}

/// Runs the host (`fapstream ARGS`) to its end.
pub fn host(args: &[String]) -> Finished {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    Running::start(&refs).finish()
}
