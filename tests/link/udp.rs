//! UDP on 127.0.0.1: every datagram decoded by an independent receiver socket, replies
//! yielded to the sink's device info, ICMP port-unreachable counted and not fatal.

use std::net::UdpSocket;
use std::time::Duration;

use fapstream::protocol::message::{
    AckResult, Body, CommandAck, CommandKind, Header, Message, Telemetry, TelemetryCounters,
};
use fapstream::protocol::udp;
use fapstream::sink::HeadCommand;

use super::common::{device_hello, fap_frame, pace, pace_one_by_one, stream, values, wait_for};

fn device_header(seq: u16) -> Header {
    Header {
        head_id: 3,
        seq,
        timestamp_us: 1,
        from_device: true,
    }
}

#[test]
fn frames_arrive_in_order_and_replies_come_back() {
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let port = rx.local_addr().unwrap().port();
    let s = stream(200.0);
    let (tx, frames) = crossbeam_channel::bounded(16);
    let handle = fapstream::registry::sinks()
        .spawn(
            &format!("udp://127.0.0.1:{port}?head=3&hb=0"),
            frames,
            s.clone(),
        )
        .unwrap();
    assert!(handle.supports_commands());

    let mut buf = [0u8; 512];
    // The Hello comes first.
    let (n, from) = rx.recv_from(&mut buf).unwrap();
    let hello = udp::decode_datagram(&buf[..n]).unwrap();
    assert!(matches!(hello.body, Body::Hello(_)), "{hello:?}");
    assert_eq!(hello.header.head_id, 3);
    assert!(!hello.header.from_device);

    // The device answers with its Hello and a Telemetry.
    let reply = Message::new(device_header(0), Body::Hello(device_hello(6)));
    let mut out = [0u8; 512];
    let n = udp::encode_datagram(&reply, &mut out).unwrap();
    rx.send_to(&out[..n], from).unwrap();
    let telemetry = Message::new(
        device_header(1),
        Body::Telemetry(Telemetry {
            mode: 1,
            last_applied_seq: Some(4),
            stop_id: 1,
            counters: TelemetryCounters {
                frames_received: 5,
                frames_applied: 5,
                ..Default::default()
            },
            channel_count: 0,
            first_channel: 0,
            positions: Default::default(),
        }),
    );
    let n = udp::encode_datagram(&telemetry, &mut out).unwrap();
    rx.send_to(&out[..n], from).unwrap();
    // A corrupted datagram is counted as rejected, never applied.
    out[5] ^= 0xFF;
    rx.send_to(&out[..n], from).unwrap();

    let frames_sent = 40;
    pace_one_by_one(&tx, 0..frames_sent, Duration::from_millis(2), &s, &handle);
    let mut got = Vec::new();
    while got.len() < frames_sent as usize {
        let (n, _) = rx.recv_from(&mut buf).unwrap();
        let m = udp::decode_datagram(&buf[..n]).expect("every datagram decodes");
        if let Some(f) = fap_frame(&m) {
            // The stream's own sequence space counts up from 0 (PROTOCOL.md §2).
            assert_eq!(
                m.header.seq as usize,
                got.len(),
                "stream sequence numbers count up"
            );
            got.push((f.key_frame, f.values));
        }
    }
    assert!(got[0].0, "the first frame is a key frame");
    for (i, (_, v)) in got.iter().enumerate() {
        assert_eq!(*v, values(i as u64), "frame {i}");
    }

    assert!(wait_for(Duration::from_secs(5), || {
        handle
            .device()
            .is_some_and(|d| d.hello.is_some() && d.telemetry.is_some() && d.rejected == 1)
    }));
    let d = handle.device().unwrap();
    assert_eq!(d.hello.unwrap().channel_count, 6);
    assert_eq!(d.telemetry.unwrap().counters.frames_applied, 5);

    handle.command(HeadCommand::EmergencyStop).unwrap();
    let (n, _) = rx.recv_from(&mut buf).unwrap();
    let m = udp::decode_datagram(&buf[..n]).unwrap();
    let Body::Command(command) = m.body else {
        panic!("{m:?}")
    };
    assert_eq!(command.kind, CommandKind::EmergencyStop);
    // Acknowledge it (otherwise it is repeated every 100 ms).
    let ack = Message::new(
        device_header(2),
        Body::CommandAck(CommandAck {
            code: 2,
            result: AckResult::Accepted,
            mode: 4,
            command_seq: m.header.seq,
            session: command.session,
            watchdog_timeout_ms: 500,
            stop_id: 1,
        }),
    );
    let n = udp::encode_datagram(&ack, &mut out).unwrap();
    rx.send_to(&out[..n], from).unwrap();
    assert!(wait_for(Duration::from_secs(5), || handle
        .device()
        .is_some_and(|d| d.last_ack.is_some_and(|a| a.mode == 4))));

    let stats = handle.shutdown();
    assert_eq!(stats.frames_in, frames_sent);
    assert_eq!(stats.sent, frames_sent);
    assert_eq!(stats.dropped_at_sender, 0);
    assert!(!stats.running);
    // Shutdown sends the head to neutral: key frames with every driven FAP at 0.
    let m = loop {
        let (n, _) = rx.recv_from(&mut buf).unwrap();
        let m = udp::decode_datagram(&buf[..n]).unwrap();
        if fap_frame(&m).is_some() {
            break m;
        }
    };
    let f = fap_frame(&m).expect("a neutral frame after shutdown");
    assert!(f.key_frame);
    assert_eq!(f.values.mask, values(0).mask);
    assert!(f.values.mask.iter().all(|fap| f.values.get(fap) == Some(0)));
}

#[test]
fn nothing_listening_is_counted_not_fatal() {
    // A port that was just free: nothing listens there, so the kernel answers with ICMP
    // port-unreachable, which the connected socket reports as ECONNREFUSED.
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let s = stream(200.0);
    let (tx, frames) = crossbeam_channel::bounded(16);
    let handle = fapstream::registry::sinks()
        .spawn(&format!("udp://127.0.0.1:{port}?hb=0"), frames, s.clone())
        .unwrap();
    pace(&tx, 0..30, Duration::from_millis(2), &s);
    assert!(wait_for(Duration::from_secs(5), || handle
        .stats()
        .frames_in
        == 30));
    let stats = handle.stats();
    assert!(stats.running);
    assert!(stats.errors > 0, "{stats:?}");
    assert!(
        stats
            .last_error
            .as_deref()
            .unwrap_or("")
            .contains("unreachable"),
        "{stats:?}"
    );
    assert_eq!(stats.reconnects, 0);
    let stats = handle.shutdown();
    assert_eq!(stats.frames_in, 30);
    assert_eq!(stats.sent + stats.dropped_at_sender, 30, "{stats:?}");
}

#[test]
fn unresolvable_host_is_a_clear_error() {
    let (_tx, frames) = crossbeam_channel::bounded(1);
    let err = fapstream::registry::sinks()
        .spawn("udp://no-such-host.invalid:9000", frames, stream(50.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("no-such-host.invalid"), "{err}");
}

/// A device that announces a playout delay (`PROTOCOL.md` §11.2): frames keep their intended
/// time as their timestamp (never the time they leave), and a frame that leaves later than
/// the delay after it is counted (the device will show it late or drop it); the verdict
/// shows the delay in force.
#[test]
fn frames_later_than_the_devices_playout_delay_are_counted() {
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let port = rx.local_addr().unwrap().port();
    let s = stream(100.0);
    let (tx, frames) = crossbeam_channel::bounded(16);
    let handle = fapstream::registry::sinks()
        .spawn(
            &format!("udp://127.0.0.1:{port}?head=3&hb=0&tm=0"),
            frames,
            s.clone(),
        )
        .unwrap();
    let mut buf = [0u8; 512];
    let (n, host) = rx.recv_from(&mut buf).unwrap();
    let Body::Hello(ours) = udp::decode_datagram(&buf[..n]).unwrap().body else {
        panic!("no Hello first")
    };
    let mut hello = device_hello(3);
    hello.session = ours.session;
    hello.playout_delay_ms = 20;
    let mut out = [0u8; 512];
    let n = udp::encode_datagram(
        &Message::new(device_header(0), Body::Hello(hello)),
        &mut out,
    )
    .unwrap();
    rx.send_to(&out[..n], host).unwrap();
    assert!(wait_for(Duration::from_secs(5), || handle
        .device()
        .is_some_and(|d| d.hello.is_some())));
    std::thread::sleep(Duration::from_millis(300));
    // Frame 0 was meant for the stream's start, 300 ms ago: late. A frame meant for a second
    // from now: on time.
    let ahead = (s.origin.elapsed().as_secs_f64() * 100.0) as u64 + 100;
    tx.send(super::common::frame(0, &s)).unwrap();
    tx.send(super::common::frame(ahead, &s)).unwrap();
    let mut stamps = Vec::new();
    while stamps.len() < 2 {
        let (n, _) = rx.recv_from(&mut buf).unwrap();
        let m = udp::decode_datagram(&buf[..n]).unwrap();
        if fap_frame(&m).is_some() {
            stamps.push(m.header.timestamp_us);
        }
    }
    assert_eq!(
        stamps,
        [0, (ahead * 10_000) as u32],
        "intended times, not send times"
    );
    let stats = handle.stats();
    let d = stats.device.clone().unwrap();
    let ev = d.link.unwrap();
    assert_eq!(ev.late_for_playout, 1, "{ev:?}");
    assert!(ev.max_send_lag_us >= 300_000, "{ev:?}");
    match stats.device_state {
        Some(fapstream::sink::DeviceState::Answered {
            playout_delay_ms, ..
        }) => assert_eq!(playout_delay_ms, 20),
        other => panic!("{other:?}"),
    }
    handle.shutdown();
}
