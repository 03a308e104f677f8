//! The in-process loopback link: a peer attached through the hub sees every message; its
//! replies reach the sink's device info; with nothing attached, frames are counted and
//! dropped.

use std::time::Duration;

use fapstream::link::loopback::LoopbackHub;
use fapstream::protocol::message::{Body, CommandKind, Header, Message};
use fapstream::protocol::time_sync::TimeSyncRequest;
use fapstream::sink::HeadCommand;

use super::common::{fap_frame, pace_one_by_one, stream, values, wait_for};

#[test]
fn an_attached_peer_sees_every_frame_and_answers() {
    let hub = LoopbackHub::new();
    let peer = hub.attach("sim").unwrap();
    assert!(hub.attach("sim").is_err(), "one peer per endpoint");
    let s = stream(500.0);
    let (tx, frames) = crossbeam_channel::bounded(8);
    let handle = fapstream::registry::sinks_with_loopback(hub.clone())
        .spawn("loopback://sim?hb=0", frames, s.clone())
        .unwrap();
    assert!(wait_for(Duration::from_secs(2), || peer.host_connected()));
    let hello = peer
        .recv_message_timeout(Duration::from_secs(2))
        .unwrap()
        .unwrap();
    assert!(matches!(hello.body, Body::Hello(_)));

    pace_one_by_one(&tx, 0..30, Duration::from_millis(1), &s, &handle);
    let mut got = Vec::new();
    while got.len() < 30 {
        let m = peer
            .recv_message_timeout(Duration::from_secs(2))
            .expect("frame")
            .expect("decodes");
        if let Some(f) = fap_frame(&m) {
            got.push(f.values);
        }
    }
    assert_eq!(got, (0..30).map(values).collect::<Vec<_>>());

    let telemetry = Message::new(
        Header {
            head_id: 1,
            seq: 9,
            timestamp_us: 0,
            from_device: true,
        },
        super::common::telemetry(4),
    );
    assert!(peer.send_message(&telemetry).unwrap());
    assert!(peer.send(&[1, 2, 3]), "garbage is delivered and rejected");
    assert!(wait_for(Duration::from_secs(2), || handle
        .device()
        .is_some_and(|d| d
            .telemetry
            .as_ref()
            .is_some_and(|t| t.mode == 4)
            && d.rejected == 1)));

    // The device asks for the host's clock (NTP-style, PROTOCOL.md §11): the host answers.
    let request = Message::new(
        Header {
            head_id: 1,
            seq: 0,
            timestamp_us: 0,
            from_device: true,
        },
        Body::TimeSyncRequest(TimeSyncRequest {
            device_send_us: 123_456_789,
        }),
    );
    assert!(peer.send_message(&request).unwrap());
    let reply = loop {
        let m = peer
            .recv_message_timeout(Duration::from_secs(2))
            .expect("a time-sync reply")
            .unwrap();
        if let Body::TimeSyncReply(r) = m.body {
            break r;
        }
    };
    assert_eq!(reply.device_send_us, 123_456_789);
    assert!(reply.host_send_us >= reply.host_receive_us);

    handle.command(HeadCommand::Resume).unwrap();
    let m = peer
        .recv_message_timeout(Duration::from_secs(2))
        .unwrap()
        .unwrap();
    assert!(
        matches!(m.body, Body::Command(c) if matches!(c.kind, CommandKind::Resume { .. })),
        "{m:?}"
    );
    let stats = handle.shutdown();
    assert_eq!((stats.frames_in, stats.sent), (30, 30));
    assert!(!peer.host_connected());
}

#[test]
fn with_nothing_attached_frames_are_counted_and_dropped() {
    let s = stream(500.0);
    let (tx, frames) = crossbeam_channel::bounded(8);
    let handle = fapstream::registry::sinks()
        .spawn("loopback", frames, s.clone())
        .unwrap();
    pace_one_by_one(&tx, 0..20, Duration::from_millis(1), &s, &handle);
    assert!(wait_for(Duration::from_secs(2), || handle
        .stats()
        .frames_in
        == 20));
    let stats = handle.shutdown();
    assert_eq!(stats.sent, 0);
    assert_eq!(stats.dropped_at_sender, 20);
    assert_eq!(
        stats.errors, 0,
        "an empty loopback is not an error: {stats:?}"
    );
}
