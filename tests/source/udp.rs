//! The `udp://` source on a real socket, driven by hand-made host messages.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use fapstream::link::keyfile;
use fapstream::registry::sources as registry;
use fapstream::source::{Opened, SourceStatus};
use fapstream_protocol::message::{Body, FapFrame, Header, Hello, Identity, Message};
use fapstream_protocol::signing::Signer;
use fapstream_protocol::{FapMask, FapValues};

use crate::cli_support::free_udp_port;

/// A host's socket connected to a source on 127.0.0.1.
pub(crate) struct Host {
    socket: UdpSocket,
    pub(crate) signer: Option<Signer>,
}

impl Host {
    pub(crate) fn to(port: u16) -> Host {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.connect(("127.0.0.1", port)).unwrap();
        socket
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        Host {
            socket,
            signer: None,
        }
    }

    pub(crate) fn bytes(&mut self, head_id: u8, seq: u16, body: Body) -> Vec<u8> {
        let m = Message::new(
            Header {
                head_id,
                seq,
                timestamp_us: u32::from(seq) * 10_000,
                from_device: false,
            },
            body,
        );
        let mut buf = [0u8; fapstream_protocol::message::MAX_SIGNED_MESSAGE_LEN];
        let mut n = m.encode(&mut buf).unwrap();
        if let Some(s) = self.signer.as_mut() {
            n = s.sign_in_place(&mut buf, n, 0).unwrap();
        }
        buf[..n].to_vec()
    }

    pub(crate) fn send(&mut self, bytes: &[u8]) {
        self.socket.send(bytes).unwrap();
    }

    pub(crate) fn hello(&mut self, session: u32) {
        let b = self.bytes(
            255,
            0,
            Body::Hello(Hello {
                min_version: 1,
                max_version: 1,
                channel_count: 0,
                max_rate_hz: 100,
                capabilities: 0,
                faps_supported: FapMask::all(),
                session,
                identity: Identity::default(),
                links: 0,
                heartbeat_interval_ms: 0,
                telemetry_interval_ms: 0,
                playout_delay_ms: 0,
                stop_id: 0,
                replay_floor: 0,
            }),
        );
        self.send(&b);
    }

    /// The source's answer to a Hello (skipping heartbeats and telemetry).
    pub(crate) fn hello_reply(&self) -> Option<Hello> {
        let mut buf = [0u8; 1500];
        let until = Instant::now() + Duration::from_secs(5);
        while Instant::now() < until {
            let n = self.socket.recv(&mut buf).ok()?;
            if let Ok(Message {
                body: Body::Hello(h),
                ..
            }) = Message::decode(&buf[..n])
            {
                return Some(h);
            }
        }
        None
    }

    pub(crate) fn frame(&mut self, head_id: u8, seq: u16, fap3: i32) -> Vec<u8> {
        let mut values = FapValues::default();
        values.set(3, fap3);
        values.set(5, -fap3);
        self.bytes(
            head_id,
            seq,
            Body::FapFrame(FapFrame {
                key_frame: seq == 1,
                values,
            }),
        )
    }
}

/// Waits until `done` holds for the source's status (at most 5 s) and returns it.
fn wait_for(opened: &Opened, done: impl Fn(&SourceStatus) -> bool) -> SourceStatus {
    let until = Instant::now() + Duration::from_secs(5);
    loop {
        let s = opened.handle.status();
        if done(&s) || Instant::now() > until {
            return s;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A UDP source on a free port, handing frames over on arrival (`delay_ms=0`), and a host
/// that has said Hello to it (session 0x0102_0304).
fn opened_with_host() -> (Opened, Host, u16) {
    let port = free_udp_port();
    let opened = registry()
        .open(&format!("udp://127.0.0.1:{port}?delay_ms=0"))
        .unwrap();
    let mut host = Host::to(port);
    host.hello(0x0102_0304);
    (opened, host, port)
}

#[test]
fn garbage_datagrams_are_counted_and_dropped_and_good_frames_still_pass() {
    let (mut opened, mut host, _) = opened_with_host();
    let reply = host
        .hello_reply()
        .expect("the source answers the host's Hello");
    assert_eq!((reply.channel_count, reply.session), (0, 0x0102_0304));
    assert_eq!(reply.faps_supported, FapMask::all());

    let good = host.frame(255, 1, 100);
    let mut bad_crc = good.clone();
    *bad_crc.last_mut().unwrap() ^= 0x40;
    let mut trailing = good.clone();
    trailing.push(0);
    let noise: Vec<u8> = (0..97u32).map(|i| (i * 131 + 7) as u8).collect();
    let garbage: Vec<Vec<u8>> = vec![
        Vec::new(),
        vec![0x00],
        noise,
        bad_crc,
        good[..good.len() / 2].to_vec(),
        trailing,
        vec![0x55; 2000],
    ];
    for g in &garbage {
        host.send(g);
    }
    for seq in 1..=10u16 {
        let f = host.frame(255, seq, 100 + i32::from(seq));
        host.send(&f);
    }
    let other_head = host.frame(7, 11, 999);
    host.send(&other_head);
    let again = host.frame(255, 10, 110);
    host.send(&again);
    let s = wait_for(&opened, |s| s.received >= 1 + garbage.len() as u64 + 12);
    let r = s.rejected;
    assert_eq!(r.malformed, garbage.len() as u64, "{s:?}");
    assert_eq!((s.frames, r.ignored, r.duplicate), (10, 1, 1), "{s:?}");
    assert_eq!((r.stale, r.unauthenticated, r.stopped), (0, 0, 0), "{s:?}");
    assert_eq!(s.decoded, 1 + 12, "{s:?}");
    assert!(
        s.sender.as_deref().unwrap().starts_with("127.0.0.1:"),
        "{s:?}"
    );
    // Without a jitter buffer every accepted frame is handed over on arrival; the clock
    // sees the newest, with the FAPs of every frame held.
    assert_eq!(s.handed_over, 10);
    let mut out = FapValues::default();
    assert!(opened.feed.frame(0, &mut out));
    assert_eq!((out.get(3), out.get(5)), (Some(110), Some(-110)));
    let s = opened.handle.stop();
    assert!(!s.running);
    assert!(
        !opened.feed.frame(1, &mut out),
        "the feed ends with the source"
    );
}

#[test]
fn a_keyed_source_relays_only_signed_frames() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("relay.key");
    let key = keyfile::generate(&path, 3, None).unwrap();
    let port = free_udp_port();
    let opened = registry()
        .open(&format!(
            "udp://127.0.0.1:{port}?delay_ms=0&keyfile={}",
            path.display()
        ))
        .unwrap();
    let mut host = Host::to(port);
    // Unsigned: the Hello and every frame are refused and counted.
    host.hello(7);
    for seq in 1..=5u16 {
        let f = host.frame(255, seq, 50);
        host.send(&f);
    }
    let s = wait_for(&opened, |s| s.received >= 6);
    assert_eq!((s.frames, s.rejected.unauthenticated), (0, 6), "{s:?}");
    assert_eq!(s.handed_over, 0);
    // Signed with the key: accepted.
    host.signer = Some(Signer::new(key.signing_key(), 0));
    host.hello(8);
    assert!(host.hello_reply().is_some());
    for seq in 1..=5u16 {
        let f = host.frame(255, seq, 60);
        host.send(&f);
    }
    let s = wait_for(&opened, |s| s.frames >= 5);
    assert_eq!((s.frames, s.rejected.unauthenticated), (5, 6), "{s:?}");
}

#[test]
fn bad_addresses_are_refused_with_the_reason() {
    let r = registry();
    let err = |a: &str| r.create(a).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(err("udp://127.0.0.1:9?delay=5").contains("unknown parameter `delay`"));
    assert!(err("udp://127.0.0.1:9?delay_ms=5000").contains("0..=2000"));
    assert!(err("udp://nowhere").contains("HOST:PORT"));
    assert!(err("udp://127.0.0.1:9?head=255").contains("broadcast"));
    assert!(err("file://x.txt").contains(".fap or .fba"));
    assert!(err("mqtt://a/b").contains("unknown scheme `mqtt`"));
    let missing = r
        .open("file:///nonexistent/x.fap")
        .err()
        .unwrap()
        .to_string();
    assert!(missing.contains("/nonexistent/x.fap"), "{missing}");
}

/// Issue #17 findings 5 and 6 at a relay's UDP source: frames and Hellos from a socket that
/// is not the session's are ignored and counted, never relayed, and the source's own
/// messages keep going to the session's host.
#[test]
fn another_senders_frames_and_hellos_are_not_relayed() {
    let (mut opened, mut host, port) = opened_with_host();
    host.hello_reply()
        .expect("the source answers the host's Hello");
    for seq in 1..=5u16 {
        let f = host.frame(255, seq, 100 + i32::from(seq));
        host.send(&f);
    }
    let mut attacker = Host::to(port);
    // A frame far ahead in the stream (it would make the host's frames stale), and a Hello of
    // an older session (it must not re-adopt or rebind).
    let forged = attacker.frame(255, 5 + 32_000, 9_999);
    attacker.send(&forged);
    attacker.hello(0x0102_0000);
    for seq in 6..=10u16 {
        let f = host.frame(255, seq, 100 + i32::from(seq));
        host.send(&f);
    }
    let s = wait_for(&opened, |s| s.received >= 1 + 5 + 2 + 5);
    let r = s.rejected;
    assert_eq!(s.frames, 10, "every host frame relayed: {s:?}");
    assert_eq!(r.stale, 0, "the forged frame locked nothing out: {s:?}");
    assert_eq!(r.ignored, 2, "the forged frame and the stale Hello: {s:?}");
    let mut out = FapValues::default();
    assert!(opened.feed.frame(0, &mut out));
    assert_eq!(
        out.get(3),
        Some(110),
        "the newest host frame, not the forged one"
    );
    opened.handle.stop();
}
