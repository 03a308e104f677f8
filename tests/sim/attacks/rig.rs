//! The red team's rig: the `sim --listen` process, the stations (host, panel, attacker)
//! on their own UDP sockets, and what they heard; shared by every attack.

pub(super) use std::net::{SocketAddr, UdpSocket};
pub(super) use std::path::Path;
pub(super) use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

pub(super) use fapstream::link::keyfile::{self, LinkKey};
pub(super) use fapstream_protocol::message::{
    AckResult, BROADCAST_HEAD, Body, Command, CommandAck, CommandKind, FapFrame, Header, Heartbeat,
    Hello, MAX_SIGNED_MESSAGE_LEN, Message, Telemetry, TelemetryCounters, links,
};
pub(super) use fapstream_protocol::samples;
pub(super) use fapstream_protocol::signing::{Signer, TIMESTAMP_MAX, timestamp_from_unix_us};

pub(super) use crate::cli_support::{Running, free_udp_port};
pub(super) use crate::common::{Keys, keys};
pub(super) use crate::listen::start_listener_with;

/// The simulated head's id (head3, the built-in profile).
pub(super) const HEAD: u8 = 3;
/// How long to wait for an answer on a loaded machine.
pub(super) const PATIENCE: Duration = Duration::from_secs(4);
/// How often an unanswered command or Hello is sent again (§5.5 says 100 ms; lenient).
pub(super) const RETRY: Duration = Duration::from_millis(250);

/// Every broken promise a test found, so one run reports all of them, not only the first.
#[derive(Default)]
pub(super) struct Findings(pub(super) Vec<String>);

impl Findings {
    /// Notes `what` unless `ok`.
    pub(super) fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            self.0.push(what());
        }
    }

    /// Notes a difference between what the document promises and what was observed.
    pub(super) fn eq<T: PartialEq + std::fmt::Debug>(&mut self, seen: T, promised: T, what: &str) {
        self.check(seen == promised, || {
            format!("{what}: promised {promised:?}, seen {seen:?}")
        });
    }

    /// Fails the test with every finding and `context`.
    pub(super) fn finish(self, context: &str) {
        assert!(
            self.0.is_empty(),
            "{} finding(s):\n- {}\n{context}",
            self.0.len(),
            self.0.join("\n- ")
        );
    }
}

/// The `sim --listen udp://127.0.0.1:PORT --json` process.
pub(super) struct SimHead {
    pub(super) run: Running,
    pub(super) addr: SocketAddr,
}

impl SimHead {
    /// Starts the binary on a free port with `extra` arguments (`--keyfile K`).
    pub(super) fn start(extra: &[&str]) -> SimHead {
        Self::start_on(free_udp_port(), extra)
    }

    pub(super) fn start_on(port: u16, extra: &[&str]) -> SimHead {
        let run = start_listener_with(&format!("udp://127.0.0.1:{port}"), extra);
        SimHead {
            run,
            addr: SocketAddr::from(([127, 0, 0, 1], port)),
        }
    }

    /// Interrupts it and returns its JSON summary.
    pub(super) fn summary(self) -> serde_json::Value {
        self.run.interrupt().json("sim --listen")
    }
}

/// A message a station received, when and from where.
pub(super) struct Heard {
    pub(super) at: Instant,
    pub(super) from: SocketAddr,
    pub(super) message: Message,
}

/// One sender on its own UDP socket (own source port), with its own sequence counters and,
/// if it holds a key, its own signer. It records every datagram it sent and everything it
/// heard.
pub(super) struct Station {
    pub(super) sock: UdpSocket,
    pub(super) head: SocketAddr,
    pub(super) session: u32,
    pub(super) signer: Option<Signer>,
    pub(super) started: Instant,
    pub(super) hello_seq: u16,
    pub(super) cmd_seq: u16,
    pub(super) stream_seq: u16,
    pub(super) beat_seq: u16,
    pub(super) sent: Vec<Vec<u8>>,
    pub(super) heard: Vec<Heard>,
}

pub(super) fn unix_now_units() -> u64 {
    let us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock after 1970")
        .as_micros() as u64;
    timestamp_from_unix_us(us)
}

impl Station {
    pub(super) fn new(head: &SimHead, session: u32, key: Option<&LinkKey>) -> Station {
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
    pub(super) fn bytes(
        &mut self,
        head_id: u8,
        seq: u16,
        body: Body,
        from_device: bool,
    ) -> Vec<u8> {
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

    pub(super) fn send_raw(&mut self, bytes: &[u8]) {
        self.sock
            .send_to(bytes, self.head)
            .expect("send a datagram");
        self.sent.push(bytes.to_vec());
    }

    pub(super) fn send(&mut self, head_id: u8, seq: u16, body: Body) {
        let b = self.bytes(head_id, seq, body, false);
        self.send_raw(&b);
    }

    /// Takes in what arrives within `wait`.
    pub(super) fn listen(&mut self, wait: Duration) {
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
    pub(super) fn wait_for<T>(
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

    pub(super) fn host_hello(&self, rate_hz: u16) -> Hello {
        let mut h = samples::host_hello(rate_hz);
        h.session = self.session;
        h.links = links::UDP;
        h
    }

    /// Says Hello (retried) until the head answers with its Hello; returns it.
    pub(super) fn hello(&mut self, rate_hz: u16) -> Hello {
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
    pub(super) fn command(&mut self, kind: CommandKind) -> CommandAck {
        self.cmd_seq = self.cmd_seq.wrapping_add(1);
        self.command_at(self.cmd_seq, kind, self.session)
    }

    /// [`Station::command`] with a given `seq` and session.
    pub(super) fn command_at(&mut self, seq: u16, kind: CommandKind, session: u32) -> CommandAck {
        self.try_command_at(seq, kind, session)
            .unwrap_or_else(|| panic!("no CommandAck for {kind:?} seq {seq} within {PATIENCE:?}"))
    }

    pub(super) fn try_command_at(
        &mut self,
        seq: u16,
        kind: CommandKind,
        session: u32,
    ) -> Option<CommandAck> {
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
    pub(super) fn frame_body(intensity: f32) -> Body {
        Body::FapFrame(FapFrame {
            key_frame: true,
            values: samples::smile(intensity),
        })
    }

    /// Sends the next `n` stream frames, `every` apart.
    pub(super) fn stream(&mut self, n: u16, every: Duration) {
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
    pub(super) fn fresh_telemetry(&mut self) -> Telemetry {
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
    pub(super) fn own_messages_since(&self, since: Instant) -> usize {
        self.heard
            .iter()
            .filter(|h| h.at >= since && h.from == self.head)
            .filter(|h| matches!(h.message.body, Body::Telemetry(_) | Body::Heartbeat(_)))
            .count()
    }
}

pub(super) fn device_hello(m: &Message) -> Option<Hello> {
    match &m.body {
        Body::Hello(h) if m.header.from_device => Some(*h),
        _ => None,
    }
}

pub(super) fn telemetry_of(m: &Message) -> Option<Telemetry> {
    match &m.body {
        Body::Telemetry(t) => Some(t.clone()),
        _ => None,
    }
}

pub(super) fn key_arg(k: &Keys) -> [&str; 2] {
    ["--keyfile", path_str(&k.head)]
}

pub(super) fn path_str(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

pub(super) fn other_key(k: &Keys) -> LinkKey {
    keyfile::load(&k.other, None).expect("the other key file")
}

/// Starts a head, unkeyed or keyed with `k.head`.
pub(super) fn head_for(keyed: bool, k: &Keys) -> SimHead {
    if keyed {
        SimHead::start(&key_arg(k))
    } else {
        SimHead::start(&[])
    }
}
