//! Real `fapstream` processes on 127.0.0.1 with explicit Zenoh endpoints: a host driving a
//! simulated head peer to peer, a gateway to a head on a pseudo-terminal, control queries,
//! several heads on one session and a wildcard key.

use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::Value;
use serialport::{SerialPort, TTYPort};

use crate::cli_support::{assert_nothing_rejected, fapstream, relay_until_idle};
use crate::common::{
    MIN_FRAMES, NEUTRAL_FRAMES, assert_refused, drive_head, endpoint, host, n, start, start_sim,
    stream_args,
};

/// Checks that the head applied every frame the host sent, in order, and answered it.
pub fn check_head(h: &Value, sink: usize, s: &Value, what: &str) -> u64 {
    let ctx = format!("{what}:\nhost: {h:#}\nsim: {s:#}");
    let sink = &h["sinks"][sink];
    let sent = n(sink, "/sent");
    assert!(sent >= MIN_FRAMES, "the host sent {sent} frames; {ctx}");
    assert_eq!(n(sink, "/dropped_at_sender"), 0, "{ctx}");
    // Loopback TCP loses nothing: every frame arrived, each newer than the last.
    assert_eq!(n(s, "/frames_in"), sent + NEUTRAL_FRAMES, "{ctx}");
    assert_eq!(n(s, "/frames_applied"), sent + NEUTRAL_FRAMES, "{ctx}");
    assert_eq!(n(s, "/frames_stale_applied"), 0, "{ctx}");
    assert_eq!(n(s, "/frames_corrupted_detected"), 0, "{ctx}");
    assert_eq!(n(s, "/real_link/rejected"), 0, "{ctx}");
    assert!(n(s, "/hellos_answered") >= 1, "{ctx}");
    // The host heard the head's Hello (head3: 3 channels) and its Telemetry.
    let device = &sink["device"];
    assert_eq!(device["hello"]["channels"], 3, "{ctx}");
    assert!(n(device, "/telemetry/frames_applied") > 0, "{ctx}");
    sent
}

#[test]
fn a_stream_drives_a_simulated_head_in_another_process_peer_to_peer() {
    let e = endpoint();
    let sim = start_sim(&format!("zenoh://fapstream/head1/frames?listen={e}"));
    let host = host(&stream_args(
        &[&format!("zenoh://fapstream/head1/frames?connect={e}")],
        2,
        &[],
    ));
    let sim = sim.interrupt();
    let h = host.json("stream --to zenoh://");
    let s = sim.json("sim --listen zenoh://");
    let sent = check_head(&h, 0, &s, "peer to peer");
    println!("zenoh peer to peer: host sent {sent} frames, the head applied them all");
}

/// Copies bytes between two pty masters both ways until stopped: the two slaves are then
/// the ends of a null-modem cable.
struct NullModem {
    stop: Arc<AtomicBool>,
    pumps: Vec<JoinHandle<()>>,
}

impl NullModem {
    fn join(a: &TTYPort, b: &TTYPort) -> NullModem {
        let stop = Arc::new(AtomicBool::new(false));
        let mut pumps = Vec::new();
        for (from, to) in [(a, b), (b, a)] {
            let mut from = from.try_clone_native().expect("clone a pty master");
            let mut to = to.try_clone_native().expect("clone a pty master");
            from.set_timeout(Duration::from_millis(5)).unwrap();
            let stop = stop.clone();
            pumps.push(std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while !stop.load(Ordering::Relaxed) {
                    if let Ok(k) = from.read(&mut buf) {
                        to.write_all(&buf[..k]).expect("null modem write");
                    }
                }
            }));
        }
        NullModem { stop, pumps }
    }
}

impl Drop for NullModem {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for p in self.pumps.drain(..) {
            let _ = p.join();
        }
    }
}

#[test]
fn a_gateway_relays_the_bus_to_a_head_on_a_pseudo_terminal() {
    let pair = || TTYPort::pair().map_err(|e| println!("SKIPPED: no pseudo-terminal pair ({e})"));
    let (Ok((relay_master, relay_slave)), Ok((sim_master, sim_slave))) = (pair(), pair()) else {
        return;
    };
    let _cable = NullModem::join(&relay_master, &sim_master);
    let relay_pty = relay_slave.name().expect("pty path");
    let sim_pty = sim_slave.name().expect("pty path");
    let sim = start_sim(&format!("serial://{sim_pty}?baud=921600"));
    let e = endpoint();
    let mut relay = relay_until_idle(
        &format!("zenoh://fapstream/head3/frames?listen={e}&head=3"),
        &[&format!("serial://{relay_pty}?baud=921600&head=3")],
        "1s",
        &[],
    );
    let host = host(&stream_args(
        &[&format!(
            "zenoh://fapstream/head3/frames?connect={e}&head=3"
        )],
        2,
        &[],
    ));
    let r = relay.finish().json("relay --from zenoh://");
    let s = sim.interrupt().json("sim --listen serial://");
    let h = host.json("stream --to zenoh://");
    let ctx = format!("host: {h:#}\nrelay: {r:#}\nsim: {s:#}");
    // The gateway answered as a head (no channels of its own) and took every frame, in
    // order: none stale, none duplicated, none missing.
    let sink = &h["sinks"][0];
    assert_eq!(n(sink, "/device/hello/channels"), 0, "{ctx}");
    let sent = n(sink, "/sent");
    assert!(sent >= MIN_FRAMES, "{ctx}");
    let src = &r["source"];
    assert_eq!(n(src, "/frames"), sent + NEUTRAL_FRAMES, "{ctx}");
    assert_nothing_rejected(src, &ctx);
    // The head behind the pty: the relay's Hello answered with its 3 channels, and the
    // relay's frames applied (its own clock paces them: about as many as it relayed).
    let out = &r["sinks"][0];
    assert_eq!(out["device"]["hello"]["channels"], 3, "{ctx}");
    let applied = n(&s, "/frames_applied");
    assert!(applied >= MIN_FRAMES, "the head applied {applied}; {ctx}");
    assert_eq!(n(&s, "/frames_corrupted_detected"), 0, "{ctx}");
    println!(
        "zenoh gateway: host sent {sent}, the gateway took {}, the pty head applied {applied}",
        n(src, "/frames")
    );
}

#[test]
fn control_commands_are_answered_as_zenoh_queries() {
    let e = endpoint();
    let sim = start_sim(&format!("zenoh://fapstream/head1/frames?listen={e}"));
    let to = format!("zenoh://fapstream/head1/frames?connect={e}");
    let stream = start(
        &stream_args(&[&to], 60, &["--control-zenoh", &to]),
        "control: answering Zenoh queries on fapstream/head1/control",
    );
    let control = |what: &str| {
        let out = fapstream(&["control", what, "--control", &to, "--json"]);
        let reply: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
            panic!(
                "control {what}: {e}: {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
        (out.status.success(), reply)
    };
    let (ok, status) = control("status");
    assert!(ok, "{status:#}");
    assert_eq!(status["ok"], true, "{status:#}");
    assert_eq!(status["cmd"], "status", "{status:#}");
    assert!(status["status"]["sinks"].is_array(), "{status:#}");
    // An emergency stop goes to the head and its acknowledgement comes back.
    let (ok, estop) = control("estop");
    assert!(ok, "{estop:#}");
    assert_eq!(estop["sinks"][0]["device"], "answered", "{estop:#}");
    let (ok, stop) = control("stop");
    assert!(ok, "{stop:#}");
    let mut stream = stream;
    let h = stream.finish();
    let s = sim.interrupt().json("sim");
    assert!(h.status.code().is_some(), "{}", h.stderr);
    // The head latched the stop (mode 4: emergency stop).
    assert_eq!(n(&s, "/mode"), 4, "{s:#}");
}

#[test]
fn several_heads_share_one_session_and_a_wildcard_drives_them_all() {
    let (a, b) = (endpoint(), endpoint());
    let head1 = start_sim(&format!("zenoh://fapstream/head1/frames?listen={a}"));
    let head2 = start_sim(&format!("zenoh://fapstream/head2/frames?listen={b}"));
    let connect = format!("connect={a},{b}");
    // Two heads, two keys, one session (the same bus parameters).
    let host2 = host(&stream_args(
        &[
            &format!("zenoh://fapstream/head1/frames?{connect}"),
            &format!("zenoh://fapstream/head2/frames?{connect}"),
        ],
        2,
        &[],
    ));
    let h = host2.json("stream to two heads");
    let s1 = head1.interrupt().json("head1");
    let s2 = head2.interrupt().json("head2");
    check_head(&h, 0, &s1, "head1");
    check_head(&h, 1, &s2, "head2");

    // One key for every head: both apply the frames (the host hears two heads answer).
    let head1 = start_sim(&format!("zenoh://fapstream/head1/frames?listen={a}"));
    let head2 = start_sim(&format!("zenoh://fapstream/head2/frames?listen={b}"));
    let all = host(&stream_args(
        &[&format!("zenoh://fapstream/*/frames?{connect}")],
        2,
        &["--one-way"],
    ));
    let s1 = head1.interrupt().json("head1 (wildcard)");
    let s2 = head2.interrupt().json("head2 (wildcard)");
    let ctx = format!("host: {}\nhead1: {s1:#}\nhead2: {s2:#}", all.stdout);
    for s in [&s1, &s2] {
        assert!(n(s, "/frames_applied") >= MIN_FRAMES, "{ctx}");
        assert_eq!(n(s, "/frames_stale_applied"), 0, "{ctx}");
    }
}

#[test]
fn a_head_with_a_password_dictionary_takes_only_hosts_that_give_the_password() {
    let e = endpoint();
    let listen = format!(
        "zenoh://fapstream/head1/frames?config=examples/zenoh/head-usrpwd.json5&listen={e}"
    );
    let to = |password: &str| format!("zenoh://lab:{password}@fapstream/head1/frames?connect={e}");
    let (good, s) = drive_head(&listen, &to("change-me"));
    let h = good.json("stream with the password");
    check_head(&h, 0, &s, "user/password");
    // Refused at the transport: the head hears nothing, and the host says its head was
    // silent (a failed run).
    let (bad, s) = drive_head(&listen, &to("wrong"));
    assert_refused(&bad, &s, "a wrong password");
}
