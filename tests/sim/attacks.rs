//! Red team: every attack of issue #17, replayed against the real `fapstream sim --listen
//! udp://` binary, written from `PROTOCOL.md` (§5.5, §9, §10, §13) and not from the code.
//!
//! The "host", the "panel" (a second safety station) and the "attacker" are separate UDP
//! sockets of the test; their bytes are made with the protocol crate's message encoder and
//! signer (or by hand for the broken ones). Each test asserts on what each socket received
//! (acknowledgements, the head's Hello and Telemetry with its counters by reason) and on the
//! JSON summary `sim --listen --json` prints when interrupted.

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use fapstream::link::keyfile::{self, LinkKey};
use fapstream_protocol::message::{
    AckResult, BROADCAST_HEAD, Body, Command, CommandAck, CommandKind, FapFrame, Header, Heartbeat,
    Hello, MAX_SIGNED_MESSAGE_LEN, Message, Telemetry, TelemetryCounters, links,
};
use fapstream_protocol::samples;
use fapstream_protocol::signing::{Signer, TIMESTAMP_MAX, timestamp_from_unix_us};

use crate::cli_support::{Running, free_udp_port};
use crate::common::{Keys, keys};
use crate::listen::start_listener_with;

/// The simulated head's id (head3, the built-in profile).
const HEAD: u8 = 3;
/// How long to wait for an answer on a loaded machine.
const PATIENCE: Duration = Duration::from_secs(4);
/// How often an unanswered command or Hello is sent again (§5.5 says 100 ms; lenient).
const RETRY: Duration = Duration::from_millis(250);

/// Every broken promise a test found, so one run reports all of them, not only the first.
#[derive(Default)]
struct Findings(Vec<String>);

impl Findings {
    /// Notes `what` unless `ok`.
    fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            self.0.push(what());
        }
    }

    /// Notes a difference between what the document promises and what was observed.
    fn eq<T: PartialEq + std::fmt::Debug>(&mut self, seen: T, promised: T, what: &str) {
        self.check(seen == promised, || {
            format!("{what}: promised {promised:?}, seen {seen:?}")
        });
    }

    /// Fails the test with every finding and `context`.
    fn finish(self, context: &str) {
        assert!(
            self.0.is_empty(),
            "{} finding(s):\n- {}\n{context}",
            self.0.len(),
            self.0.join("\n- ")
        );
    }
}

/// The `sim --listen udp://127.0.0.1:PORT --json` process.
struct SimHead {
    run: Running,
    addr: SocketAddr,
}

impl SimHead {
    /// Starts the binary on a free port with `extra` arguments (`--keyfile K`).
    fn start(extra: &[&str]) -> SimHead {
        Self::start_on(free_udp_port(), extra)
    }

    fn start_on(port: u16, extra: &[&str]) -> SimHead {
        let run = start_listener_with(&format!("udp://127.0.0.1:{port}"), extra);
        SimHead {
            run,
            addr: SocketAddr::from(([127, 0, 0, 1], port)),
        }
    }

    /// Interrupts it and returns its JSON summary.
    fn summary(self) -> serde_json::Value {
        self.run.interrupt().json("sim --listen")
    }
}

/// A message a station received, when and from where.
struct Heard {
    at: Instant,
    from: SocketAddr,
    message: Message,
}

/// One sender on its own UDP socket (own source port), with its own sequence counters and,
/// if it holds a key, its own signer. It records every datagram it sent and everything it
/// heard.
struct Station {
    sock: UdpSocket,
    head: SocketAddr,
    session: u32,
    signer: Option<Signer>,
    started: Instant,
    hello_seq: u16,
    cmd_seq: u16,
    stream_seq: u16,
    beat_seq: u16,
    sent: Vec<Vec<u8>>,
    heard: Vec<Heard>,
}

fn unix_now_units() -> u64 {
    let us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock after 1970")
        .as_micros() as u64;
    timestamp_from_unix_us(us)
}

impl Station {
    fn new(head: &SimHead, session: u32, key: Option<&LinkKey>) -> Station {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("bind a station socket");
        sock.set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        Station {
            sock,
            head: head.addr,
            session,
            signer: key.map(|k| Signer::new(k.signing_key(), 0)),
            started: Instant::now(),
            hello_seq: 0,
            cmd_seq: 0,
            stream_seq: 0,
            beat_seq: 0,
            sent: Vec::new(),
            heard: Vec::new(),
        }
    }

    /// The bytes of `body` to `head_id` with `seq`, signed if the station holds a key.
    fn bytes(&mut self, head_id: u8, seq: u16, body: Body, from_device: bool) -> Vec<u8> {
        let header = Header {
            head_id,
            seq,
            timestamp_us: self.started.elapsed().as_micros() as u32,
            from_device,
        };
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let n = Message::new(header, body)
            .encode(&mut buf)
            .expect("a valid message");
        match &mut self.signer {
            None => buf[..n].to_vec(),
            Some(s) => {
                let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
                let m = s.sign(&buf[..n], &mut out, unix_now_units()).unwrap();
                out[..m].to_vec()
            }
        }
    }

    fn send_raw(&mut self, bytes: &[u8]) {
        self.sock
            .send_to(bytes, self.head)
            .expect("send a datagram");
        self.sent.push(bytes.to_vec());
    }

    fn send(&mut self, head_id: u8, seq: u16, body: Body) {
        let b = self.bytes(head_id, seq, body, false);
        self.send_raw(&b);
    }

    /// Takes in what arrives within `wait`.
    fn listen(&mut self, wait: Duration) {
        let until = Instant::now() + wait;
        let mut buf = [0u8; 2048];
        loop {
            if let Ok((n, from)) = self.sock.recv_from(&mut buf)
                && let Ok(message) = Message::decode(&buf[..n])
            {
                self.heard.push(Heard {
                    at: Instant::now(),
                    from,
                    message,
                });
            }
            if Instant::now() >= until {
                return;
            }
        }
    }

    /// Waits (up to `wait`) for a message heard after `since` that `pick` accepts.
    fn wait_for<T>(
        &mut self,
        since: Instant,
        wait: Duration,
        pick: impl Fn(&Message) -> Option<T>,
    ) -> Option<T> {
        let until = Instant::now() + wait;
        loop {
            if let Some(t) = self
                .heard
                .iter()
                .filter(|h| h.at >= since)
                .find_map(|h| pick(&h.message))
            {
                return Some(t);
            }
            if Instant::now() >= until {
                return None;
            }
            self.listen(Duration::from_millis(10));
        }
    }

    fn host_hello(&self, rate_hz: u16) -> Hello {
        let mut h = samples::host_hello(rate_hz);
        h.session = self.session;
        h.links = links::UDP;
        h
    }

    /// Says Hello (retried) until the head answers with its Hello; returns it.
    fn hello(&mut self, rate_hz: u16) -> Hello {
        self.hello_seq = self.hello_seq.wrapping_add(1);
        let from = Instant::now();
        while from.elapsed() < PATIENCE {
            let since = Instant::now();
            let body = Body::Hello(self.host_hello(rate_hz));
            self.send(HEAD, self.hello_seq, body);
            // (Not the head's start-up Hello, session 0: the answer to ours.)
            let answer = |m: &Message| device_hello(m).filter(|h| h.session != 0);
            if let Some(h) = self.wait_for(since, RETRY, answer) {
                return h;
            }
        }
        panic!(
            "the head never answered the Hello of session {}",
            self.session
        );
    }

    /// Sends a command with a new `seq` and retries it (signed afresh) until its
    /// acknowledgement arrives; returns the acknowledgement.
    fn command(&mut self, kind: CommandKind) -> CommandAck {
        self.cmd_seq = self.cmd_seq.wrapping_add(1);
        self.command_at(self.cmd_seq, kind, self.session)
    }

    /// [`Station::command`] with a given `seq` and session.
    fn command_at(&mut self, seq: u16, kind: CommandKind, session: u32) -> CommandAck {
        self.try_command_at(seq, kind, session)
            .unwrap_or_else(|| panic!("no CommandAck for {kind:?} seq {seq} within {PATIENCE:?}"))
    }

    fn try_command_at(&mut self, seq: u16, kind: CommandKind, session: u32) -> Option<CommandAck> {
        let from = Instant::now();
        while from.elapsed() < PATIENCE {
            let since = Instant::now();
            self.send(HEAD, seq, Body::Command(Command::new(kind, session)));
            let got = self.wait_for(since, RETRY, |m| match &m.body {
                Body::CommandAck(a) if a.command_seq == seq && a.session == session => Some(*a),
                _ => None,
            });
            if got.is_some() {
                return got;
            }
        }
        None
    }

    /// A key frame of a smile at `intensity` (0..1).
    fn frame_body(intensity: f32) -> Body {
        Body::FapFrame(FapFrame {
            key_frame: true,
            values: samples::smile(intensity),
        })
    }

    /// Sends the next `n` stream frames, `every` apart.
    fn stream(&mut self, n: u16, every: Duration) {
        for i in 0..n {
            self.stream_seq = self.stream_seq.wrapping_add(1);
            let body = Self::frame_body(f32::from(i % 10) / 10.0);
            self.send(HEAD, self.stream_seq, body);
            std::thread::sleep(every);
        }
    }

    /// Sends a Heartbeat (which, from the session's source, brings the head's own messages
    /// back here), then returns the second Telemetry that follows (so it counts everything
    /// sent before).
    fn fresh_telemetry(&mut self) -> Telemetry {
        self.beat_seq = self.beat_seq.wrapping_add(1);
        let body = Body::Heartbeat(Heartbeat {
            state: 1,
            uptime_ms: self.started.elapsed().as_millis() as u32,
        });
        self.send(HEAD, self.beat_seq, body);
        let since = Instant::now();
        self.wait_for(since, PATIENCE, telemetry_of)
            .expect("Telemetry after a Heartbeat");
        let since = Instant::now() + Duration::from_millis(1);
        self.wait_for(since, PATIENCE, telemetry_of)
            .expect("a second Telemetry")
    }

    /// The messages heard after `since` that the head sent of its own (Telemetry, Heartbeat).
    fn own_messages_since(&self, since: Instant) -> usize {
        self.heard
            .iter()
            .filter(|h| h.at >= since && h.from == self.head)
            .filter(|h| matches!(h.message.body, Body::Telemetry(_) | Body::Heartbeat(_)))
            .count()
    }
}

fn device_hello(m: &Message) -> Option<Hello> {
    match &m.body {
        Body::Hello(h) if m.header.from_device => Some(*h),
        _ => None,
    }
}

fn telemetry_of(m: &Message) -> Option<Telemetry> {
    match &m.body {
        Body::Telemetry(t) => Some(t.clone()),
        _ => None,
    }
}

fn key_arg(k: &Keys) -> [&str; 2] {
    ["--keyfile", path_str(&k.head)]
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

fn other_key(k: &Keys) -> LinkKey {
    keyfile::load(&k.other, None).expect("the other key file")
}

/// Starts a head, unkeyed or keyed with `k.head`.
fn head_for(keyed: bool, k: &Keys) -> SimHead {
    if keyed {
        SimHead::start(&key_arg(k))
    } else {
        SimHead::start(&[])
    }
}

// ---- 1. A late Resume does not release a newer stop from a second source ----

fn late_resume(keyed: bool) {
    let k = keys();
    let head = head_for(keyed, &k);
    let key = keyed.then_some(&k.key);
    let mut host = Station::new(&head, 1000, key);
    let dev = host.hello(50);
    assert_eq!(dev.session, 1000, "{dev:?}");
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(
        (stop.result, stop.mode),
        (AckResult::Accepted, 4),
        "{stop:?}"
    );
    // A second safety station (a panel: no Hello, session 0, its own port) stops it again.
    let mut panel = Station::new(&head, 0, key);
    let second = panel.command(CommandKind::EmergencyStop);
    let mut f = Findings::default();
    f.eq(second.result, AckResult::Accepted, "the panel's stop");
    f.check(second.stop_id != stop.stop_id, || {
        format!("the panel's stop did not advance stop_id: {second:?}")
    });
    // The host's Resume, written before the panel's stop (it names the host's stop), arrives
    // late; it is then retried, re-signed, with the same seq.
    host.cmd_seq = host.cmd_seq.wrapping_add(1);
    let resume = CommandKind::Resume {
        stop_id: stop.stop_id,
    };
    for what in ["the late Resume", "its retry"] {
        let ack = host.command_at(host.cmd_seq, resume, host.session);
        f.eq((ack.result, ack.mode), (AckResult::WrongStop, 4), what);
    }
    let t = host.fresh_telemetry();
    f.eq(t.mode, 4, "Telemetry mode");
    f.check(t.counters.wrong_stop >= 1, || {
        format!("wrong_stop not counted: {:?}", t.counters)
    });
    let s = head.summary();
    f.eq(s["mode"].as_u64(), Some(4), "summary mode");
    f.finish(&format!("keyed {keyed}: {s}"));
}

#[test]
fn a1_a_late_resume_does_not_release_a_newer_stop_from_a_panel_unsigned() {
    late_resume(false);
}

#[test]
fn a1_a_late_resume_does_not_release_a_newer_stop_from_a_panel_keyed() {
    late_resume(true);
}

// ---- 2. Sessions have order; blind datagrams release nothing ----

#[test]
fn a2_a_stale_hello_cannot_readopt_an_older_session() {
    let head = SimHead::start(&[]);
    let mut old = Station::new(&head, 1000, None);
    old.hello(50);
    let mut new = Station::new(&head, 2000, None);
    assert_eq!(new.hello(50).session, 2000);
    let stop = new.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    let mut f = Findings::default();
    // The old run's Hello, delayed: answered with the adopted (newer) session, not adopted.
    let answer = old.hello(50);
    f.eq(
        answer.session,
        2000,
        "the session a stale Hello's answer carries",
    );
    // Its Resume, even naming the stop in force, is of an older session.
    let resume = old.command(CommandKind::Resume {
        stop_id: stop.stop_id,
    });
    f.eq(
        (resume.result, resume.mode),
        (AckResult::WrongSession, 4),
        "the old session's Resume",
    );
    let t = new.fresh_telemetry();
    f.check(t.counters.stale_hellos >= 1, || {
        format!("stale_hellos not counted: {:?}", t.counters)
    });
    f.eq(t.mode, 4, "Telemetry mode");
    let s = head.summary();
    f.eq(s["mode"].as_u64(), Some(4), "summary mode");
    f.finish(&s.to_string());
}

#[test]
fn a2_two_blind_broadcast_datagrams_do_not_release_a_stop() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    // An attacker who reads nothing: a Hello of a newer session and a Resume, both to
    // head 255 (broadcast; sent to the head's unicast address, where a broadcast lands).
    let mut blind = Station::new(&head, 0x4000_0000, None);
    let hello = Body::Hello(blind.host_hello(50));
    blind.send(BROADCAST_HEAD, 1, hello);
    let resume = Command::new(CommandKind::Resume { stop_id: 0 }, 0x4000_0000);
    blind.send(BROADCAST_HEAD, 1, Body::Command(resume));
    std::thread::sleep(Duration::from_millis(300));
    let s = head.summary();
    assert_eq!(s["mode"], 4, "two blind datagrams released the stop: {s}");
}

// ---- 3. (host side) ----
// An unsigned copy of a command ending the host's retries is judged by the host (`stream`):
// not observable through `sim --listen` alone. Its device half, that the copy's Unauthenticated
// answer goes to the copy's sender and not to the host, is checked in a5 (keyed).

// ---- 4. An unsigned emergency stop from a second station on a keyed head ----

#[test]
fn a4_an_unsigned_emergency_stop_from_a_second_station_stops_a_keyed_head() {
    let k = keys();
    let head = SimHead::start(&key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    host.stream(10, Duration::from_millis(20));
    let mut panel = Station::new(&head, 0, None);
    let ack = panel.command(CommandKind::EmergencyStop);
    let mut f = Findings::default();
    f.eq(
        (ack.result, ack.mode),
        (AckResult::Accepted, 4),
        "an unsigned stop under the default policy (accept, SAFETY-CONTRACT 6)",
    );
    let s = head.summary();
    f.eq(s["mode"].as_u64(), Some(4), "summary mode");
    f.finish(&s.to_string());
}

// ---- 5. Replies cannot be stolen ----

fn replies_stay_with_the_host(keyed: bool) {
    let k = keys();
    let head = head_for(keyed, &k);
    let key = keyed.then_some(&k.key);
    let mut host = Station::new(&head, 1000, key);
    host.hello(50);
    host.stream(5, Duration::from_millis(20));
    let watchdog = host.command(CommandKind::SetWatchdogTimeout { ms: 2000 });
    assert_eq!(watchdog.result, AckResult::Accepted, "{watchdog:?}");
    let recorded = host.sent.last().unwrap().clone();
    let mut attacker = Station::new(&head, 1000, None);
    let wrong = other_key(&k);
    let mut forger = Station::new(&head, 1000, Some(&wrong));
    let telemetry = Telemetry {
        mode: 1,
        last_applied_seq: None,
        stop_id: 1,
        counters: TelemetryCounters::default(),
        channel_count: 3,
        first_channel: 0,
        positions: Default::default(),
    };
    for round in 0..5u16 {
        let seq = 100 + round;
        // Unsigned frames (refused on a keyed head; foreign on an unkeyed one).
        attacker.send(HEAD, seq, Station::frame_body(1.0));
        // For another head.
        attacker.send(7, seq, Station::frame_body(1.0));
        // A device's Telemetry.
        let b = attacker.bytes(HEAD, seq, Body::Telemetry(telemetry.clone()), true);
        attacker.send_raw(&b);
        // Signed with another key (unknown to an unkeyed head).
        forger.send(HEAD, seq, Station::frame_body(1.0));
        // The host's last command, replayed word for word from another port.
        attacker.send_raw(&recorded);
        if keyed {
            // An unsigned copy of the host's command (same seq and session).
            let copy = Command::new(CommandKind::SetWatchdogTimeout { ms: 2000 }, 1000);
            attacker.send(HEAD, watchdog.command_seq, Body::Command(copy));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let since = Instant::now();
    host.listen(Duration::from_millis(800));
    // What reached the attackers' sockets meanwhile is queued there.
    attacker.listen(Duration::from_millis(50));
    forger.listen(Duration::from_millis(50));
    let to_host = host.own_messages_since(since);
    let stolen = attacker.own_messages_since(since) + forger.own_messages_since(since);
    let unauth_to_host = host
        .heard
        .iter()
        .filter(|h| {
            matches!(&h.message.body,
                Body::CommandAck(a) if a.result == AckResult::Unauthenticated)
        })
        .count();
    let s = head.summary();
    let mut f = Findings::default();
    f.check(to_host >= 4, || {
        format!("in 800 ms the host got {to_host} of the head's own messages (>= 4 expected)")
    });
    f.eq(
        stolen,
        0,
        "the head's own messages the attackers got in those 800 ms",
    );
    f.eq(
        unauth_to_host,
        0,
        "Unauthenticated answers that reached the host",
    );
    f.finish(&format!("keyed {keyed}: {s}"));
}

#[test]
fn a5_replies_are_not_stolen_unsigned() {
    replies_stay_with_the_host(false);
}

#[test]
fn a5_replies_are_not_stolen_keyed() {
    replies_stay_with_the_host(true);
}

// ---- 6. One forged frame does not lock the real stream out ----

#[test]
fn a6_one_forged_frame_from_another_port_does_not_lock_the_stream_out() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    // A lenient watchdog (the profile's is 150 ms): a stall of the machine trips nothing, and
    // a stream the forged frame made stale stays locked out for the whole test.
    let lenient = host.command(CommandKind::SetWatchdogTimeout { ms: 2000 });
    assert_eq!(lenient.result, AckResult::Accepted, "{lenient:?}");
    host.stream(25, Duration::from_millis(20));
    let mut attacker = Station::new(&head, 0, None);
    let ahead = host.stream_seq.wrapping_add(32767);
    attacker.send(HEAD, ahead, Station::frame_body(1.0));
    host.stream(25, Duration::from_millis(20));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(c.stale_dropped, 0, "host frames dropped as stale");
    f.eq(c.frames_applied, 50, "host frames applied (Telemetry)");
    f.eq(
        c.frames_received,
        50,
        "frames_received (the forged one is foreign)",
    );
    f.check(c.foreign_source >= 1, || {
        "foreign_source not counted".into()
    });
    f.eq(
        s["frames_applied"].as_u64(),
        Some(50),
        "summary frames_applied",
    );
    f.eq(
        s["watchdog_trips"].as_u64(),
        Some(0),
        "summary watchdog_trips",
    );
    f.finish(&format!("{c:?}\n{s}"));
}

// ---- 7. After a Resume from go to neutral, an older frame is not applied ----

#[test]
fn a7_after_a_resume_from_neutral_an_older_frame_is_not_applied() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    let lenient = host.command(CommandKind::SetWatchdogTimeout { ms: 2000 });
    assert_eq!(lenient.result, AckResult::Accepted, "{lenient:?}");
    host.stream(10, Duration::from_millis(10));
    let park = host.command(CommandKind::GoNeutral);
    assert_eq!(
        (park.result, park.mode),
        (AckResult::Accepted, 3),
        "{park:?}"
    );
    // Frames 11..=15 while parked: ignored, but they move the order reference.
    host.stream(5, Duration::from_millis(10));
    let resume = host.command(CommandKind::Resume {
        stop_id: park.stop_id,
    });
    assert_eq!(
        (resume.result, resume.mode),
        (AckResult::Accepted, 0),
        "{resume:?}"
    );
    // A late frame 8, then a fresh 16.
    host.send(HEAD, 8, Station::frame_body(0.9));
    std::thread::sleep(Duration::from_millis(30));
    host.stream(1, Duration::from_millis(10));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(t.last_applied_seq, Some(16), "last_applied_seq");
    f.eq(c.ignored_parked, 5, "ignored_parked");
    f.eq(c.stale_dropped, 1, "stale_dropped (the late frame 8)");
    f.eq(c.frames_applied, 11, "frames_applied (Telemetry)");
    f.eq(
        s["frames_applied"].as_u64(),
        Some(11),
        "summary frames_applied",
    );
    f.eq(
        s["frames_stale_applied"].as_u64(),
        Some(0),
        "frames_stale_applied",
    );
    f.finish(&format!("{t:?}\n{s}"));
}

// ---- 8. Replay across restarts ----

#[test]
fn a8_a_signed_session_replayed_to_a_restarted_head_is_refused() {
    let k = keys();
    let port = free_udp_port();
    let head = SimHead::start_on(port, &key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    let resume = host.command(CommandKind::Resume {
        stop_id: stop.stop_id,
    });
    assert_eq!(resume.result, AckResult::Accepted, "{resume:?}");
    host.stream(20, Duration::from_millis(10));
    std::thread::sleep(Duration::from_millis(50));
    let first = head.summary();
    assert_eq!(first["frames_applied"], 20, "run 1: {first}");
    let recording = host.sent.clone();

    // The same head restarted with the same key file (and whatever floor it keeps beside
    // it; there is no `--floor-file` option), then the whole session replayed word for word.
    let head = SimHead::start_on(port, &key_arg(&k));
    let mut replayer = Station::new(&head, 0, None);
    for datagram in &recording {
        replayer.send_raw(datagram);
        std::thread::sleep(Duration::from_millis(5));
    }
    replayer.listen(Duration::from_millis(300));
    let hellos = replayer
        .heard
        .iter()
        .filter(|h| device_hello(&h.message).is_some_and(|d| d.session != 0))
        .count();
    let carried_out = replayer
        .heard
        .iter()
        .filter(|h| matches!(&h.message.body, Body::CommandAck(a) if a.result.is_done()))
        .count();
    let s = head.summary();
    let mut f = Findings::default();
    f.eq(
        hellos,
        0,
        "replayed Hellos answered with an adopted session",
    );
    f.eq(
        carried_out,
        0,
        "replayed commands acknowledged as carried out",
    );
    f.eq(
        s["mode"].as_u64(),
        Some(0),
        "mode (a replayed stop carried out: 4)",
    );
    f.eq(
        s["hellos_answered"].as_u64(),
        Some(0),
        "summary hellos_answered",
    );
    f.eq(
        s["frames_applied"].as_u64(),
        Some(0),
        "summary frames_applied",
    );
    f.eq(
        s["auth_rejected"].as_u64(),
        Some(recording.len() as u64),
        "summary auth_rejected (every replayed datagram)",
    );
    f.finish(&format!(
        "replayed {} datagrams; run 2: {s}",
        recording.len()
    ));
}

#[test]
fn a8_one_far_future_timestamp_does_not_lock_the_key_out() {
    let k = keys();
    let head = SimHead::start(&key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    // The host's clock jumps to the end of the 48-bit range for one message (a Heartbeat,
    // signed), then is right again (its signer starts afresh from the true time).
    host.signer
        .as_mut()
        .expect("a keyed station")
        .advance_past(TIMESTAMP_MAX - 1);
    let beat = Body::Heartbeat(Heartbeat {
        state: 1,
        uptime_ms: 1,
    });
    host.send(HEAD, 1, beat);
    std::thread::sleep(Duration::from_millis(50));
    host.signer = Some(Signer::new(k.key.signing_key(), 0));
    let ack = host.try_command_at(1, CommandKind::SetWatchdogTimeout { ms: 1000 }, 1000);
    let s = head.summary();
    let mut f = Findings::default();
    f.eq(
        ack.map(|a| a.result),
        Some(AckResult::Accepted),
        "the host's next command, signed at the true time",
    );
    f.eq(
        s["auth_rejected"].as_u64(),
        Some(1),
        "summary auth_rejected (the far-future message only)",
    );
    f.finish(&s.to_string());
}

#[test]
fn a8_a_hello_recorded_from_one_head_of_a_key_group_does_not_verify_on_another() {
    let k = keys();
    let a = SimHead::start(&key_arg(&k));
    // Another unit of the group: the same key, its own identity (its MCU's unique id).
    let [flag, path] = key_arg(&k);
    let b = SimHead::start(&[flag, path, "--unique-id", "00000000000000b2"]);
    let mut host = Station::new(&a, 1000, Some(&k.key));
    host.hello(50);
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    let recording = host.sent.clone();
    let _ = a.summary();
    // Word for word to head B, which holds the same key and has heard nothing yet.
    let mut replayer = Station::new(&b, 0, None);
    for datagram in &recording {
        replayer.send_raw(datagram);
        std::thread::sleep(Duration::from_millis(5));
    }
    replayer.listen(Duration::from_millis(300));
    let hellos = replayer
        .heard
        .iter()
        .filter(|h| device_hello(&h.message).is_some_and(|d| d.session != 0))
        .count();
    let s = b.summary();
    let mut f = Findings::default();
    f.eq(hellos, 0, "head B's Hellos adopting the recorded session");
    f.eq(
        s["hellos_answered"].as_u64(),
        Some(0),
        "B's hellos_answered",
    );
    f.eq(
        s["mode"].as_u64(),
        Some(0),
        "B's mode (the recorded stop carried out: 4)",
    );
    f.eq(
        s["auth_rejected"].as_u64(),
        Some(recording.len() as u64),
        "B's auth_rejected (every recorded datagram)",
    );
    f.finish(&format!("replayed {} datagrams to B: {s}", recording.len()));
}

// ---- 9. A watchdog timeout does not outlive its session ----

#[test]
fn a9_a_watchdog_timeout_of_a_minute_does_not_persist_into_a_later_session() {
    let head = SimHead::start(&[]);
    let mut first = Station::new(&head, 1000, None);
    let dev = first.hello(50);
    // The timeout of a fresh session (a Resume naming no stop is refused, harmlessly, and
    // its acknowledgement shows the timeout in force).
    let no_stop = dev.stop_id.wrapping_add(1);
    let fresh = first.command(CommandKind::Resume { stop_id: no_stop });
    let set = first.command(CommandKind::SetWatchdogTimeout { ms: 60_000 });
    assert_eq!(
        (set.result, set.watchdog_timeout_ms),
        (AckResult::Accepted, 60_000),
        "{set:?}"
    );
    // A later host session at the same rate.
    let mut later = Station::new(&head, 2000, None);
    later.hello(50);
    let probe = later.command(CommandKind::Resume { stop_id: no_stop });
    let mut f = Findings::default();
    f.eq(
        probe.watchdog_timeout_ms,
        fresh.watchdog_timeout_ms,
        "the later session's watchdog timeout (ms)",
    );
    later.stream(5, Duration::from_millis(20));
    std::thread::sleep(Duration::from_millis(700));
    let s = head.summary();
    f.check(s["watchdog_trips"].as_u64().unwrap() >= 1, || {
        "700 ms of silence in the later session did not trip the watchdog".into()
    });
    f.finish(&s.to_string());
}

// ---- 10. Counters tell the truth ----

#[test]
fn a10_bad_crc_and_other_heads_frames_are_counted_truly_unsigned() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    host.stream(5, Duration::from_millis(10));
    for seq in 10..15 {
        host.send(7, seq, Station::frame_body(0.5));
    }
    let mut bad = host.bytes(HEAD, 20, Station::frame_body(0.5), false);
    let last = bad.len() - 1;
    bad[last] ^= 0x5a;
    host.send_raw(&bad);
    std::thread::sleep(Duration::from_millis(30));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(
        c.crc_errors,
        1,
        "Telemetry crc_errors (one bad-CRC datagram)",
    );
    f.check(c.link_dropped >= 1, || "link_dropped not counted".into());
    f.eq(c.frames_received, 5, "Telemetry frames_received");
    f.eq(s["frames_in"].as_u64(), Some(5), "summary frames_in");
    f.eq(
        s["frames_applied"].as_u64(),
        Some(5),
        "summary frames_applied",
    );
    f.finish(&format!("{c:?}\n{s}"));
}

#[test]
fn a10_failed_authentication_is_not_counted_as_frames_in_keyed() {
    let k = keys();
    let head = SimHead::start(&key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    host.stream(5, Duration::from_millis(10));
    let wrong = other_key(&k);
    let mut forger = Station::new(&head, 1000, Some(&wrong));
    for seq in 10..15 {
        forger.send(HEAD, seq, Station::frame_body(1.0));
    }
    std::thread::sleep(Duration::from_millis(30));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(c.auth_rejected, 5, "Telemetry auth_rejected");
    f.eq(c.frames_received, 5, "Telemetry frames_received");
    f.eq(
        s["auth_rejected"].as_u64(),
        Some(5),
        "summary auth_rejected",
    );
    f.eq(s["frames_in"].as_u64(), Some(5), "summary frames_in");
    f.eq(
        s["frames_applied"].as_u64(),
        Some(5),
        "summary frames_applied",
    );
    f.finish(&format!("{c:?}\n{s}"));
}
