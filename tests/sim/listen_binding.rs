//! The sender binding behind `sim --listen` (`PROTOCOL.md` §13.4), over a real UDP socket
//! to the library's [`Listener`], probed as an attacker would from other ports: nothing but a
//! message of the adopted session from its source moves the head's reply address (the real
//! host keeps its Telemetry), a bad-CRC datagram reaches the head's `crc_errors`, and a host
//! restarted on a new port with a newer session is adopted and gets the replies.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use fapstream::head::HeadOptions;
use fapstream::link::listen::ListenAddress;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::listen::{ListenConfig, Listener};
use fapstream_protocol::message::{Body, Header, Hello, Message, Telemetry, links};
use fapstream_protocol::samples;

use crate::cli_support::free_udp_port;
use crate::common::head;

/// The head the tests talk to (head3: id 3, Telemetry at 10 Hz).
const HEAD_ID: u8 = 3;

/// A listener running on a thread of its own until [`Bench::finish`].
struct Bench {
    at: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Listener>,
}

impl Bench {
    fn start() -> Bench {
        let port = free_udp_port();
        let shown = format!("udp://127.0.0.1:{port}");
        let mut listener = Listener::open(ListenConfig {
            address: ListenAddress::parse(&shown).unwrap(),
            shown,
            profile: head("head3.toml"),
            spec: LinkSpec::default(),
            seed: 7,
            options: HeadOptions::default(),
        })
        .expect("open the listener");
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            listener
                .run(&flag, None, |_, _| {})
                .expect("the listener runs");
            listener
        });
        Bench {
            at: SocketAddr::from(([127, 0, 0, 1], port)),
            stop,
            thread,
        }
    }

    fn finish(self) -> Listener {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().expect("the listener thread")
    }
}

/// One host (or attacker) socket on a port of its own.
struct Host {
    socket: UdpSocket,
    to: SocketAddr,
    seq: u16,
}

impl Host {
    fn new(to: SocketAddr) -> Host {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        Host { socket, to, seq: 0 }
    }

    fn header(&mut self) -> Header {
        self.seq = self.seq.wrapping_add(1);
        Header {
            head_id: HEAD_ID,
            seq: self.seq,
            timestamp_us: u32::from(self.seq) * 10_000,
            from_device: false,
        }
    }

    fn send_raw(&self, bytes: &[u8]) {
        self.socket.send_to(bytes, self.to).unwrap();
    }

    fn send(&self, m: &Message) {
        self.send_raw(&encode(m));
    }

    /// A host Hello of `session` streaming at 100 Hz.
    fn hello(&mut self, session: u32) {
        let hello = Hello {
            session,
            links: links::UDP,
            ..samples::host_hello(100)
        };
        let m = Message::new(self.header(), Body::Hello(hello));
        self.send(&m);
    }

    /// A smile frame.
    fn frame(&mut self) {
        let values = samples::smile(0.5);
        let mut m = samples::fap_message(values, true, 0);
        m.header = self.header();
        self.send(&m);
    }

    /// Everything that arrives within `window` (decoded; what does not decode fails).
    fn collect(&self, window: Duration) -> Vec<Message> {
        let until = Instant::now() + window;
        let mut buf = [0u8; 2048];
        let mut got = Vec::new();
        while Instant::now() < until {
            if let Ok((n, from)) = self.socket.recv_from(&mut buf) {
                assert_eq!(from, self.to);
                let m = fapstream_protocol::udp::decode_datagram(&buf[..n])
                    .expect("the head sends whole messages");
                got.push(m);
            }
        }
        got
    }
}

fn encode(m: &Message) -> Vec<u8> {
    let mut buf = vec![0u8; 2048];
    let n = m.encode(&mut buf).unwrap();
    buf.truncate(n);
    buf
}

fn telemetry(messages: &[Message]) -> Vec<&Telemetry> {
    messages
        .iter()
        .filter_map(|m| match &m.body {
            Body::Telemetry(t) => Some(t),
            _ => None,
        })
        .collect()
}

fn device_hellos(messages: &[Message]) -> Vec<&Hello> {
    messages
        .iter()
        .filter_map(|m| match &m.body {
            Body::Hello(h) if m.header.from_device => Some(h),
            _ => None,
        })
        .collect()
}

/// A sample message of the kind `pick` chooses, for head 3.
fn sample(pick: impl Fn(&Body) -> bool) -> Message {
    let mut m = samples::messages()
        .into_iter()
        .map(|(_, m)| m)
        .find(|m| pick(&m.body))
        .expect("a sample of that kind");
    m.header.head_id = HEAD_ID;
    m
}

/// The host says Hello with `session` and hears the head's Hello and Telemetry.
fn adopt(host: &mut Host, session: u32) {
    host.hello(session);
    let heard = host.collect(Duration::from_millis(400));
    assert!(
        device_hellos(&heard).iter().any(|h| h.session == session),
        "no Hello adopting session {session}: {heard:?}"
    );
    assert!(!telemetry(&heard).is_empty(), "no Telemetry: {heard:?}");
}

#[test]
fn an_attackers_datagrams_do_not_move_the_reply_address() {
    let bench = Bench::start();
    let mut host = Host::new(bench.at);
    adopt(&mut host, 1000);
    let mut attacker = Host::new(bench.at);
    // An unsigned Hello of an older session, a frame and a Heartbeat from another port, a
    // device's Telemetry, and a datagram with a bad CRC.
    attacker.hello(999);
    attacker.frame();
    attacker.send(&sample(|b| matches!(b, Body::Heartbeat(_))));
    let mut device_telemetry = sample(|b| matches!(b, Body::Telemetry(_)));
    device_telemetry.header.from_device = true;
    attacker.send(&device_telemetry);
    let mut bad = encode(&samples::fap_message(samples::smile(1.0), true, 9));
    let mid = bad.len() / 2;
    bad[mid] ^= 0x10;
    attacker.send_raw(&bad);

    let heard = host.collect(Duration::from_millis(700));
    let stolen = attacker.collect(Duration::from_millis(50));
    assert!(
        telemetry(&stolen).is_empty(),
        "the attacker got the host's Telemetry: {stolen:?}"
    );
    // The refused Hello is answered, to its sender, with the adopted session.
    let answers = device_hellos(&stolen);
    assert_eq!(answers.len(), 1, "{stolen:?}");
    assert_eq!(answers[0].session, 1000);
    let reports = telemetry(&heard);
    assert!(reports.len() >= 3, "the host lost its Telemetry: {heard:?}");
    let last = reports.last().unwrap();
    assert_eq!(last.counters.stale_hellos, 1, "{last:?}");
    assert_eq!(
        last.counters.foreign_source, 2,
        "frame and Heartbeat: {last:?}"
    );
    assert_eq!(last.counters.crc_errors, 1, "{last:?}");

    let listener = bench.finish();
    let summary = listener.summary();
    assert_eq!(
        summary.real_link.peer,
        Some(host.socket.local_addr().unwrap().to_string())
    );
    assert_eq!(summary.sim.frames_applied, 0);
}

#[test]
fn a_bad_crc_datagram_reaches_the_heads_crc_errors() {
    let bench = Bench::start();
    let mut host = Host::new(bench.at);
    adopt(&mut host, 77);
    let good = encode(&samples::fap_message(samples::smile(0.2), true, 5));
    for i in 0..3 {
        let mut bad = good.clone();
        bad[12 + i] ^= 0x01;
        host.send_raw(&bad);
    }
    let heard = host.collect(Duration::from_millis(400));
    let last = *telemetry(&heard)
        .last()
        .expect("Telemetry after the bad datagrams");
    assert_eq!(last.counters.crc_errors, 3, "{last:?}");
    assert_eq!(last.counters.link_dropped, 3, "{last:?}");
    let listener = bench.finish();
    let summary = listener.summary();
    assert_eq!(summary.real_link.rejected, 3);
    assert_eq!(summary.sim.rejections.crc, 3);
    assert_eq!(listener.sim().head().core().counters().crc_errors, 3);
}

#[test]
fn a_host_restarted_on_a_new_port_with_a_newer_session_is_adopted() {
    let bench = Bench::start();
    let mut old = Host::new(bench.at);
    adopt(&mut old, 5000);
    for _ in 0..3 {
        old.frame();
    }
    // The host restarts on another port with a newer session; the old process (or a
    // replay of it) keeps streaming from the old port.
    let mut new = Host::new(bench.at);
    adopt(&mut new, 5001);
    let _ = old.collect(Duration::from_millis(30));
    for _ in 0..10 {
        old.frame();
        std::thread::sleep(Duration::from_millis(20));
    }
    new.seq = 100;
    new.frame();
    let heard = new.collect(Duration::from_millis(500));
    let stale = old.collect(Duration::from_millis(50));
    assert!(
        stale.is_empty(),
        "the old port still gets the head's messages: {stale:?}"
    );
    let reports = telemetry(&heard);
    assert!(
        reports.len() >= 2,
        "the new host lost its Telemetry: {heard:?}"
    );
    let last = reports.last().unwrap();
    assert_eq!(last.counters.foreign_source, 10, "{last:?}");
    assert_eq!(
        last.counters.frames_applied, 4,
        "3 old-session frames and 1: {last:?}"
    );
    let listener = bench.finish();
    assert_eq!(
        listener.summary().real_link.peer,
        Some(new.socket.local_addr().unwrap().to_string())
    );
}
