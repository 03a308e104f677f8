//! `fapstream sim --listen` answering `fapstream stream` running in another process: both
//! are the real binary, over a real UDP socket and over two pseudo-terminal pairs joined by a
//! relay (a null-modem cable). Both JSON summaries are checked against each other.
//!
//! Signed (`PROTOCOL.md` §10): `sim --listen udp://.. --keyfile K` and `stream --to
//! udp://..?keyfile=K` with the same key file exchange everything with no rejection; with
//! another key on the host, the head applies nothing, counts every refusal and, having bound
//! no host, sends it nothing (`PROTOCOL.md` §6.2), so the host's verdict is silent.

use std::io::{Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

use fapstream_protocol::message::capabilities;

use crate::cli_support::{Finished, Running, fapstream, free_udp_port, host_auth_total, stderr};
use crate::common::keys;

/// How long the host streams.
pub const STREAM_S: u64 = 2;

/// Neutral frames a host session sends when it shuts down, after the clock's frames.
pub const NEUTRAL_FRAMES: u64 = 2;

/// The host's arguments: the built-in face fitted from 3 people, a smile, 100 Hz for 2 s.
pub fn stream_args(to: &str) -> Vec<String> {
    crate::cli_support::smile_args(&[to], "2s")
}

/// Starts `sim --listen LISTEN --json` (no duration: it is interrupted once the host ended)
/// and waits until it listens.
pub fn start_listener(listen: &str) -> Running {
    start_listener_with(listen, &[])
}

/// [`start_listener`] with more arguments (`--keyfile K`).
pub fn start_listener_with(listen: &str, extra: &[&str]) -> Running {
    let mut args = vec!["sim", "--listen", listen, "--json"];
    args.extend_from_slice(extra);
    let sim = Running::start(&args);
    assert!(
        sim.wait_for_stderr("listening on", Duration::from_secs(30)),
        "sim --listen {listen} did not start"
    );
    sim
}

/// What the two summaries showed, for a report line.
pub struct Exchange {
    /// FapFrames the host sent.
    pub sent: u64,
    /// Frames the simulated head applied.
    pub applied: u64,
    /// Telemetry the head sent.
    pub telemetry_sent: u64,
    /// Messages the host accepted from the head.
    pub host_heard: u64,
}

/// Checks the host's and the bridge's summaries against each other: the host sent at least
/// `min_sent` frames, the head applied all but at most `max_missing` of them, rejected none,
/// answered the host's Hello (which the host shows) and sent Telemetry that the host received.
pub fn check_exchange(
    host: &Finished,
    sim: &Finished,
    what: &str,
    min_sent: u64,
    max_missing: u64,
) -> Exchange {
    let h = host.json(&format!("{what}: fapstream stream"));
    let s = sim.json(&format!("{what}: fapstream sim --listen"));
    let ctx = format!("{what}:\nhost: {h}\nsim: {s}");
    let sink = &h["sinks"][0];
    // `sent` counts the clock's frames; the session adds its neutral frames at shutdown.
    let sent = sink["sent"].as_u64().unwrap();
    // A loaded machine skips ticks (counted by the clock, never burst): they are not frames
    // the head could have missed.
    let skipped = h["clock"]["skipped"].as_u64().unwrap_or(0);
    assert!(
        (min_sent..=STREAM_S * 100 + 5).contains(&(sent + skipped)),
        "the host sent {sent} frames and skipped {skipped} ticks; {ctx}"
    );
    assert_eq!(sink["dropped_at_sender"], 0, "{ctx}");
    let real = &s["real_link"];
    assert_eq!(real["rejected"], 0, "{ctx}");
    assert_eq!(real["write_errors"], 0, "{ctx}");
    assert_eq!(s["frames_corrupted_detected"], 0, "{ctx}");
    assert_eq!(s["frames_corrupted_applied"], 0, "{ctx}");
    assert_eq!(s["frames_stale_applied"], 0, "{ctx}");
    let frames_in = s["frames_in"].as_u64().unwrap();
    let applied = s["frames_applied"].as_u64().unwrap();
    assert!(
        frames_in <= sent + NEUTRAL_FRAMES && frames_in + max_missing >= sent + NEUTRAL_FRAMES,
        "{frames_in} of {sent} + {NEUTRAL_FRAMES} frames reached the bridge; {ctx}"
    );
    // Every frame that arrived is newer than the last: all are applied.
    assert_eq!(applied, frames_in, "{ctx}");
    assert!(s["hellos_answered"].as_u64().unwrap() >= 1, "{ctx}");
    let telemetry_sent = s["telemetry_sent"].as_u64().unwrap();
    assert!(telemetry_sent >= 5, "{ctx}");
    // The host learned the head: its Hello (3 channels of head3) and its Telemetry.
    let device = &sink["device"];
    assert_eq!(device["hello"]["channels"], 3, "{ctx}");
    assert_eq!(device["rejected"], 0, "{ctx}");
    let telemetry = &device["telemetry"];
    let reported = telemetry["frames_applied"].as_u64().unwrap();
    assert!(
        reported > 0 && reported <= applied,
        "the head's Telemetry reported {reported} applied; {ctx}"
    );
    let host_heard = device["messages"].as_u64().unwrap();
    assert!(
        host_heard >= 5 && host_heard <= s["messages_out"].as_u64().unwrap(),
        "{ctx}"
    );
    assert!(
        real["messages_received"].as_u64().unwrap() >= frames_in,
        "{ctx}"
    );
    Exchange {
        sent,
        applied,
        telemetry_sent,
        host_heard,
    }
}

impl std::fmt::Display for Exchange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "host sent {} frames, head applied {} (with the neutral ones), sent {} Telemetry; host accepted {} messages from the head",
            self.sent, self.applied, self.telemetry_sent, self.host_heard
        )
    }
}

#[test]
fn udp_listener_answers_a_stream_process() {
    let port = free_udp_port();
    let sim = start_listener(&format!("udp://127.0.0.1:{port}"));
    // The form: no head id (a broadcast), which the simulated head answers.
    let mut host = Running::start(
        &stream_args(&format!("udp://127.0.0.1:{port}"))
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    let host = host.finish();
    let sim = sim.interrupt();
    // 127.0.0.1 loses nothing.
    let x = check_exchange(&host, &sim, "udp", 190, 0);
    println!("listen udp: {x}");
}

/// Copies bytes between two pty masters in both directions until stopped: the two slaves
/// then behave as the two ends of a null-modem cable.
struct Relay {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<u64>>,
}

impl Relay {
    fn new(a: &TTYPort, b: &TTYPort) -> Relay {
        let stop = Arc::new(AtomicBool::new(false));
        let pump = |from: &TTYPort, to: &TTYPort| {
            let mut from = from.try_clone_native().expect("clone a pty master");
            let mut to = to.try_clone_native().expect("clone a pty master");
            from.set_timeout(Duration::from_millis(5)).unwrap();
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                let mut total = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    match from.read(&mut buf) {
                        Ok(n) if n > 0 => {
                            to.write_all(&buf[..n]).expect("relay write");
                            total += n as u64;
                        }
                        _ => {}
                    }
                }
                total
            })
        };
        let threads = vec![pump(a, b), pump(b, a)];
        Relay { stop, threads }
    }

    /// Stops and returns the bytes copied each way.
    fn stop(self) -> Vec<u64> {
        self.stop.store(true, Ordering::Relaxed);
        self.threads
            .into_iter()
            .map(|t| t.join().unwrap())
            .collect()
    }
}

/// Runs `sim --listen serial://PTY1 [sim_extra]` against `stream --to serial://PTY2?...
/// [host_query]` with the test relaying bytes between the two pty masters; `None` (SKIPPED)
/// without pseudo-terminals. Returns both processes and the bytes relayed each way.
fn serial_run(sim_extra: &[&str], host_query: &str) -> Option<(Finished, Finished, Vec<u64>)> {
    let pair = |what: &str| match TTYPort::pair() {
        Ok(p) => Some(p),
        Err(e) => {
            println!("SKIPPED: no pseudo-terminal pair for the {what} ({e})");
            None
        }
    };
    let (Some((sim_master, sim_slave)), Some((host_master, host_slave))) =
        (pair("bridge"), pair("host"))
    else {
        return None;
    };
    let relay = Relay::new(&sim_master, &host_master);
    let sim_path = sim_slave.name().expect("pty slave path");
    let host_path = host_slave.name().expect("pty slave path");
    // Fast enough for 100 full frames a second (the host paces at the baud rate).
    let sim = start_listener_with(&format!("serial://{sim_path}?baud=921600"), sim_extra);
    let mut host = Running::start(
        &stream_args(&format!(
            "serial://{host_path}?baud=921600&head=3{host_query}"
        ))
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>(),
    );
    let host = host.finish();
    let sim = sim.interrupt();
    let copied = relay.stop();
    drop((sim_slave, host_slave));
    Some((host, sim, copied))
}

#[test]
fn serial_listener_answers_a_stream_process_through_two_ptys() {
    let Some((host, sim, copied)) = serial_run(&[], "") else {
        return;
    };
    // The relay copies bytes one way and the other; a pty loses nothing.
    let x = check_exchange(&host, &sim, "serial", 190, 0);
    assert!(
        copied.iter().all(|&n| n > 0),
        "relay copied {copied:?} bytes"
    );
    println!("listen serial: {x}; relay bytes bridge->host, host->bridge: {copied:?}");
}

#[test]
fn signed_serial_listener_and_stream_with_one_key_file_exchange_everything() {
    let k = keys();
    let Some((host, sim, _)) = serial_run(
        &["--keyfile", path_str(&k.head)],
        &format!("&keyfile={}", path_str(&k.head)),
    ) else {
        return;
    };
    let x = check_exchange(&host, &sim, "signed serial", 190, 0);
    let h = host.json("signed serial: stream");
    let s = sim.json("signed serial: sim --listen");
    let ctx = format!("host: {h}\nsim: {s}");
    assert_eq!(s["auth_rejected"], 0, "{ctx}");
    let device = &h["sinks"][0]["device"];
    // Every reply verified over serial too (none `unverifiable`).
    assert_eq!(host_auth_total(device), 0, "{ctx}");
    println!("listen serial signed: {x}; auth rejected: head 0, host 0");
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

/// Runs `sim --listen ADDR --keyfile HEAD` against `stream --to ADDR?keyfile=HOST` over UDP
/// on 127.0.0.1; returns both finished processes.
fn signed_udp_run(head_key: &Path, host_key: &Path) -> (Finished, Finished) {
    let port = free_udp_port();
    let listen = format!("udp://127.0.0.1:{port}");
    let sim = start_listener_with(&listen, &["--keyfile", path_str(head_key)]);
    let to = format!("{listen}?head=3&keyfile={}", path_str(host_key));
    let mut host = Running::start(
        &stream_args(&to)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    let host = host.finish();
    (host, sim.interrupt())
}

#[test]
fn signed_udp_listener_and_stream_with_one_key_file_exchange_everything() {
    let k = keys();
    let (host, sim) = signed_udp_run(&k.head, &k.head);
    let x = check_exchange(&host, &sim, "signed udp", 190, 0);
    let h = host.json("signed udp: stream");
    let s = sim.json("signed udp: sim --listen");
    let ctx = format!("host: {h}\nsim: {s}");
    assert_eq!(s["auth_rejected"], 0, "{ctx}");
    let device = &h["sinks"][0]["device"];
    assert_eq!(host_auth_total(device), 0, "{ctx}");
    assert_eq!(device["unauthenticated_acks"], 0, "{ctx}");
    // The head announced that it requires signing (capability bits 6 and 7).
    let caps = device["hello"]["capabilities"].as_u64().unwrap();
    let want = u64::from(capabilities::SIGNING | capabilities::SIGNING_REQUIRED);
    assert_eq!(caps & want, want, "capabilities {caps:#x}; {ctx}");
    println!("listen udp signed: {x}; auth rejected: head 0, host 0");
}

#[test]
fn signed_udp_listener_refuses_a_stream_with_another_key() {
    let k = keys();
    let (host, sim) = signed_udp_run(&k.head, &k.other);
    // The host says so and fails: the head answers each Hello that fails its signature
    // check with its own signed Hello, to that Hello's sender only (PROTOCOL.md §10.4 P5,
    // §13.4: the answer goes to the sender; no reply address moves), and those replies fail
    // the host's check under its other key.
    let h = crate::cli_support::assert_fails_signatures(&host);
    assert_eq!(
        h["sinks"][0]["device_state"]["state"], "fails_signatures",
        "{h}"
    );
    let s = sim.json("wrong key: sim --listen");
    let ctx = format!("host: {h}\nsim: {s}");
    let sent = h["sinks"][0]["sent"].as_u64().unwrap();
    assert!(sent >= 190, "the host sent {sent} frames; {ctx}");
    // Every frame reached the head whole and was refused: nothing applied, the face neutral,
    // and none counted as a frame in (the device core's own counters).
    assert_eq!(s["real_link"]["rejected"], 0, "{ctx}");
    assert_eq!(s["frames_in"], 0, "{ctx}");
    assert_eq!(s["frames_applied"], 0, "{ctx}");
    assert_eq!(s["hellos_answered"], 0, "{ctx}");
    let refused = s["auth_rejected"].as_u64().unwrap();
    assert!(
        refused >= sent,
        "the head refused {refused} of {sent} frames; {ctx}"
    );
    // The host refused what the head sent under its key, and shows it.
    let device = &h["sinks"][0]["device"];
    let host_refused = host_auth_total(device);
    assert!(host_refused > 0, "{ctx}");
    println!(
        "listen udp wrong key: host sent {sent} frames, head applied 0 and refused {refused} \
         messages; the host refused {host_refused} of the head's answers"
    );
}

#[test]
fn sim_listen_refuses_a_key_file_others_can_read_or_a_missing_one() {
    use std::os::unix::fs::PermissionsExt;
    let k = keys();
    std::fs::set_permissions(&k.head, std::fs::Permissions::from_mode(0o644)).unwrap();
    let missing = k.head.with_file_name("missing.key");
    let listen = format!("udp://127.0.0.1:{}", free_udp_port());
    for (file, why) in [(&k.head, "permissions 0644"), (&missing, "No such file")] {
        let out = fapstream(&["sim", "--listen", &listen, "--keyfile", path_str(file)]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{err}");
        assert!(
            err.contains("--keyfile") && err.contains(path_str(file)) && err.contains(why),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// `stream` with a key file that names no device (`PROTOCOL.md` §10.4 P5) against
/// `sim --listen` holding the same key, the head addressed (`?head=3`) or not; the host's
/// key file is a copy of the head's, so each keeps its own replay floor file.
fn undeviced_key_run(head_param: &str) -> (Finished, Finished) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let head = dir.path().join("head.key");
    fapstream::link::keyfile::generate(&head, 9, None).expect("write a key file");
    let host = dir.path().join("host.key");
    std::fs::copy(&head, &host).expect("copy the key file");
    let port = free_udp_port();
    let listen = format!("udp://127.0.0.1:{port}");
    let sim = start_listener_with(&listen, &["--keyfile", path_str(&head)]);
    let to = format!("{listen}?keyfile={}{head_param}", path_str(&host));
    let args = stream_args(&to);
    let host = Running::start(&args.iter().map(String::as_str).collect::<Vec<_>>()).finish();
    (host, sim.interrupt())
}

#[test]
fn a_key_file_without_device_learns_the_identity_from_the_addressed_heads_hello_only() {
    // Addressed: the first Hello (signed for identity 0) is refused and answered with the
    // head's signed Hello, whose identity the host then signs for.
    let (host, sim) = undeviced_key_run("&head=3");
    let h = host.json("addressed, no device: stream");
    let s = sim.json("addressed, no device: sim --listen");
    let ctx = format!("host: {h}\nsim: {s}");
    assert_eq!(h["sinks"][0]["device_state"]["state"], "answered", "{ctx}");
    assert!(s["frames_applied"].as_u64().unwrap() > 100, "{ctx}");
    // Broadcast: a keyed device answers no broadcast Hello, so the host never learns the
    // identity; it fails, saying why and what to give.
    let (host, _sim) = undeviced_key_run("");
    assert!(
        !host.status.success(),
        "a silent keyed head passed: {}",
        host.stderr
    );
    assert!(
        host.stderr
            .contains("the identity to sign for cannot be learnt")
            && host.stderr.contains("head=N")
            && host.stderr.contains("keygen --device"),
        "{}",
        host.stderr
    );
}

#[test]
fn a_keyed_head_refusing_a_broadcast_host_after_a_recent_session_is_explained() {
    // The head's floor, written by the first (addressed) session, stays ahead of the host's
    // clock for 10 minutes (PROTOCOL.md §10.4 P4); a broadcast Hello refused for it is not answered (PROTOCOL.md
    // §10.3 D1), so the second host cannot learn it, and says why.
    let k = keys();
    let host_key = k.head.with_extension("host");
    std::fs::copy(&k.head, &host_key).expect("copy the key file");
    let run = |head_param: &str| {
        let port = free_udp_port();
        let listen = format!("udp://127.0.0.1:{port}");
        let sim = start_listener_with(&listen, &["--keyfile", path_str(&k.head)]);
        let to = format!("{listen}?keyfile={}{head_param}", path_str(&host_key));
        let args = stream_args(&to);
        let host = Running::start(&args.iter().map(String::as_str).collect::<Vec<_>>()).finish();
        (host, sim.interrupt())
    };
    let (first, _) = run("&head=3");
    first.json("the first, addressed session");
    let (second, sim) = run("");
    let s = sim.json("the refusing head");
    assert!(!second.status.success(), "{}", second.stderr);
    assert!(s["auth_rejected"].as_u64().unwrap() > 0, "{s}");
    assert!(
        second.stderr.contains("replay") && second.stderr.contains("head=N"),
        "{}",
        second.stderr
    );
    // Addressed, the host learns the floor from the head's answer and is taken.
    let (third, _) = run("&head=3");
    let h = third.json("the third, addressed session");
    assert_eq!(h["sinks"][0]["device_state"]["state"], "answered", "{h}");
}
