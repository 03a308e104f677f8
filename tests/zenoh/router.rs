//! Through a router: a real `zenohd` when one is found (`$ZENOHD`, else `zenohd` on the
//! PATH; no Debian package exists, `cargo install zenohd` builds one), else `fapstream
//! zenoh-router` (a router-mode session of the same crate), saying which. A host and a head
//! in client mode; the router killed and started again on the same endpoint mid-stream; both
//! sessions reconnect and the stream carries on.

use std::os::unix::process::ExitStatusExt;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::cli_support::Running;
use crate::common::{endpoint, n, start, start_sim, stream_args};

/// The `zenohd` to test with: `$ZENOHD`, else the first `zenohd` on the PATH.
fn zenohd() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ZENOHD") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("zenohd"))
        .find(|p| p.is_file())
}

/// Waits until something accepts TCP connections on `endpoint` (`tcp/HOST:PORT`).
fn accepting(endpoint: &str, limit: Duration) -> bool {
    let addr = endpoint.trim_start_matches("tcp/");
    let until = Instant::now() + limit;
    while Instant::now() < until {
        if std::net::TcpStream::connect(addr).is_ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

/// A router listening on `e`: `zenohd` if found, else `fapstream zenoh-router`.
fn router(e: &str) -> Running {
    let Some(zenohd) = zenohd() else {
        return start(
            &["zenoh-router", "--listen", e].map(String::from),
            "zenoh-router:",
        );
    };
    let r = Running::start_program(&zenohd, &["--listen", e, "--no-multicast-scouting"]);
    assert!(
        accepting(e, Duration::from_secs(30)),
        "{} did not listen on {e}",
        zenohd.display()
    );
    r
}

#[test]
fn a_router_restart_is_survived() {
    match zenohd() {
        Some(z) => println!("router: zenohd ({})", z.display()),
        None => println!(
            "router: fapstream zenoh-router (no zenohd found: set ZENOHD or put it on the PATH)"
        ),
    }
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
    // fapstream's router ends on Ctrl-C; zenohd leaves SIGINT its default action.
    let ended = first.status.code().is_some() || first.status.signal() == Some(libc::SIGINT);
    assert!(ended, "{}: {}", first.status, first.stderr);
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
