//! `fapstream sim --listen`: a host in this process talks to the bridge in another one over a
//! real UDP socket and a real pseudo-terminal pair.

use std::io::{Read, Write};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serialport::SerialPort;

use fapstream_protocol::message::{
    Body, FapFrame, Header, Hello, Identity, Message, PROTOCOL_VERSION, capabilities, links,
};
use fapstream_protocol::serial::{MAX_FRAME_LEN, SerialReceiver, encode_frame};
use fapstream_protocol::{FapMask, samples, udp};

/// The host's session id.
const SESSION: u32 = 0x1234_5678;

fn host_message(seq: u16, body: Body) -> Message {
    Message::new(
        Header {
            head_id: 3,
            seq,
            timestamp_us: u32::from(seq) * 10_000,
            from_device: false,
        },
        body,
    )
}

fn hello() -> Body {
    Body::Hello(Hello {
        min_version: PROTOCOL_VERSION,
        max_version: PROTOCOL_VERSION,
        channel_count: 0,
        max_rate_hz: 100,
        capabilities: capabilities::FAP_FRAMES | capabilities::TELEMETRY,
        faps_supported: FapMask::low_level(),
        session: SESSION,
        identity: Identity::default(),
        links: links::UDP,
        heartbeat_interval_ms: 0,
        telemetry_interval_ms: 0,
        playout_delay_ms: 0,
        stop_id: 0,
        replay_floor: 0,
    })
}

fn frame(seq: u16) -> Body {
    let k = (f32::from(seq % 100) / 100.0 * std::f32::consts::PI).sin();
    Body::FapFrame(FapFrame {
        key_frame: seq % 100 == 1,
        values: samples::smile(k),
    })
}

fn spawn_bridge(listen: &str, secs: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(["sim", "--listen", listen, "--duration", secs, "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fapstream sim")
}

fn finish(child: Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON summary")
}

/// What the host heard back.
#[derive(Default, Debug)]
struct Heard {
    device_hello: Option<Hello>,
    telemetry: usize,
    heartbeats: usize,
    last_mode: Option<u8>,
}

impl Heard {
    fn take(&mut self, m: Message) {
        assert!(m.header.from_device);
        assert_eq!(m.header.head_id, 3);
        match m.body {
            // The head announces itself once at start-up (no session yet); the answer to
            // this host's Hello carries its session.
            Body::Hello(h) if h.session == SESSION => self.device_hello = Some(h),
            Body::Hello(_) => {}
            Body::Heartbeat(_) => self.heartbeats += 1,
            Body::Telemetry(t) => {
                self.telemetry += 1;
                self.last_mode = Some(t.mode);
            }
            other => panic!("unexpected {other:?}"),
        }
    }
}

#[test]
fn udp_bridge_answers_hello_and_sends_telemetry_to_the_sender() {
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let child = spawn_bridge(&format!("udp://{addr}"), "4s");
    let host = UdpSocket::bind("127.0.0.1:0").unwrap();
    host.set_read_timeout(Some(Duration::from_millis(2)))
        .unwrap();
    let mut heard = Heard::default();
    let mut buf = [0u8; 512];
    let mut seq = 0u16;
    let start = Instant::now();
    // Hello until the head answers (the bridge may still be starting), then 1.5 s of frames.
    let mut frames_from: Option<Instant> = None;
    let mut frames_sent = 0u64;
    while start.elapsed() < Duration::from_secs(3) {
        let body = match frames_from {
            None => hello(),
            Some(t) if t.elapsed() < Duration::from_millis(1500) => {
                frames_sent += 1;
                frame(seq)
            }
            Some(_) => break,
        };
        let mut out = [0u8; 512];
        let n = udp::encode_datagram(&host_message(seq, body), &mut out).unwrap();
        host.send_to(&out[..n], &addr).unwrap();
        seq = seq.wrapping_add(1);
        let until = Instant::now() + Duration::from_millis(10);
        while Instant::now() < until {
            if let Ok((n, _)) = host.recv_from(&mut buf) {
                heard.take(udp::decode_datagram(&buf[..n]).unwrap());
            }
        }
        if heard.device_hello.is_some() && frames_from.is_none() {
            frames_from = Some(Instant::now());
        }
    }
    let hello = heard.device_hello.expect("the head answered Hello");
    assert_eq!(hello.channel_count, 3);
    assert!(
        hello.faps_supported.contains(3),
        "the head's FAPs: {:?}",
        hello.faps_supported
    );
    assert!(heard.telemetry >= 5 && heard.heartbeats >= 5, "{heard:?}");
    assert_eq!(hello.session, SESSION);
    assert_eq!(
        hello.identity.vendor_id,
        fapstream::sim::head::SIM_VENDOR_ID
    );
    assert_eq!(heard.last_mode, Some(1), "following while frames arrive");
    let s = finish(child);
    // Nothing is lost on 127.0.0.1 and the sequence only grows: every frame is applied.
    assert!(frames_sent >= 20, "the host sent only {frames_sent} frames");
    assert_eq!(s["frames_applied"].as_u64().unwrap(), frames_sent, "{s}");
    assert_eq!(s["frames_corrupted_applied"], 0);
    assert_eq!(s["frames_stale_applied"], 0);
    assert!(s["hellos_answered"].as_u64().unwrap() >= 1);
    assert!(
        s["watchdog_trips"].as_u64().unwrap() >= 1,
        "frames stopped before the end: {s}"
    );
    assert_eq!(
        s["real_link"]["peer"],
        host.local_addr().unwrap().to_string()
    );
}

#[test]
fn serial_bridge_on_a_pty_pair() {
    let (mut master, slave) = match serialport::TTYPort::pair() {
        Ok(p) => p,
        Err(e) => {
            println!("SKIPPED: no pseudo-terminal pair ({e})");
            return;
        }
    };
    let path = slave.name().expect("pty slave path");
    let child = spawn_bridge(&format!("serial://{path}?baud=115200"), "3s");
    master.set_timeout(Duration::from_millis(2)).unwrap();
    let mut rx = SerialReceiver::new();
    let mut heard = Heard::default();
    let mut seq = 0u16;
    let start = Instant::now();
    master.write_all(&[0]).unwrap();
    let mut frames_from: Option<Instant> = None;
    let mut buf = [0u8; 256];
    let mut frames_sent = 0u64;
    while start.elapsed() < Duration::from_millis(2500) {
        let body = match frames_from {
            None => hello(),
            Some(t) if t.elapsed() < Duration::from_millis(1000) => {
                frames_sent += 1;
                frame(seq)
            }
            Some(_) => break,
        };
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&host_message(seq, body), &mut out).unwrap();
        master.write_all(&out[..n]).unwrap();
        seq = seq.wrapping_add(1);
        let until = Instant::now() + Duration::from_millis(10);
        while Instant::now() < until {
            if let Ok(n) = master.read(&mut buf) {
                let mut rest = &buf[..n];
                while !rest.is_empty() {
                    let (used, got) = rx.feed(rest);
                    if let Some(r) = got {
                        heard.take(r.expect("clean frames from the bridge"));
                    }
                    rest = &rest[used.max(1)..];
                }
            }
        }
        if heard.device_hello.is_some() && frames_from.is_none() {
            frames_from = Some(Instant::now());
        }
    }
    assert_eq!(heard.device_hello.expect("Hello answered").channel_count, 3);
    assert!(heard.telemetry >= 3, "{heard:?}");
    let s = finish(child);
    assert!(frames_sent >= 20, "the host sent only {frames_sent} frames");
    assert_eq!(s["frames_applied"].as_u64().unwrap(), frames_sent, "{s}");
    assert_eq!(s["frames_corrupted_applied"], 0);
    assert_eq!(s["real_link"]["rejected"], 0);
    drop(slave);
}
