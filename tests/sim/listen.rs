//! `fapstream sim --listen` answering `fapstream stream` running in another process: both
//! are the real binary, over a real UDP socket and over two pseudo-terminal pairs joined by a
//! relay (a null-modem cable). Both JSON summaries are checked against each other.

use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

use crate::cli_support::{Finished, Running, free_udp_port};

/// How long the host streams.
pub const STREAM_S: u64 = 2;

/// Neutral frames a host session sends when it shuts down, after the clock's frames.
pub const NEUTRAL_FRAMES: u64 = 2;

/// The host's arguments: the built-in face fitted from 3 people, a smile, 100 Hz for 2 s.
pub fn stream_args(to: &str) -> Vec<String> {
    [
        "stream",
        "--to",
        to,
        "--fps",
        "100",
        "--duration",
        "2s",
        "--play",
        "smile",
        "--people",
        "3",
        "--no-realtime",
        "--json",
    ]
    .map(String::from)
    .to_vec()
}

/// Starts `sim --listen LISTEN --json` (no duration: it is interrupted once the host ended)
/// and waits until it listens.
pub fn start_listener(listen: &str) -> Running {
    let sim = Running::start(&["sim", "--listen", listen, "--json"]);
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
    assert!(
        (min_sent..=STREAM_S * 100 + 5).contains(&sent),
        "the host sent {sent} frames; {ctx}"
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

#[test]
fn serial_listener_answers_a_stream_process_through_two_ptys() {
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
        return;
    };
    let relay = Relay::new(&sim_master, &host_master);
    let sim_path = sim_slave.name().expect("pty slave path");
    let host_path = host_slave.name().expect("pty slave path");
    // Fast enough for 100 full frames a second (the host paces at the baud rate).
    let sim = start_listener(&format!("serial://{sim_path}?baud=921600"));
    let mut host = Running::start(
        &stream_args(&format!("serial://{host_path}?baud=921600&head=3"))
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    let host = host.finish();
    let sim = sim.interrupt();
    let copied = relay.stop();
    // The relay copies bytes one way and the other; a pty loses nothing.
    let x = check_exchange(&host, &sim, "serial", 190, 0);
    assert!(
        copied.iter().all(|&n| n > 0),
        "relay copied {copied:?} bytes"
    );
    println!("listen serial: {x}; relay bytes bridge->host, host->bridge: {copied:?}");
    drop((sim_slave, host_slave));
}
