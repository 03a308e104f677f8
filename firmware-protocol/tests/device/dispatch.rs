//! Decoded messages drive the device core: FapFrames are applied with their sequence numbers
//! (key frames send absent FAPs to neutral), ChannelTargets set positions, Telemetry carries
//! the counters and positions back in pages, the device numbers what it sends per type.

use fapstream_protocol::device::{ApplyOutcome, DeviceCommand, Handled, Mode};
use fapstream_protocol::message::{
    Body, ChannelTargets, CommandKind, Heartbeat, MAX_MESSAGE_LEN, Message, MessageType,
};
use fapstream_protocol::samples;

use super::{ID, device, device_with, frame, hello};

#[test]
fn command_kinds_map_to_device_commands() {
    for (c, d) in [
        (CommandKind::GoNeutral, DeviceCommand::GoNeutral),
        (CommandKind::EmergencyStop, DeviceCommand::EmergencyStop),
        (CommandKind::Resume { stop_id: 7 }, DeviceCommand::Resume),
        (
            CommandKind::SetWatchdogTimeout { ms: 250 },
            DeviceCommand::SetWatchdogTimeout { ms: 250 },
        ),
    ] {
        assert_eq!(DeviceCommand::from(c), d);
    }
}

#[test]
fn frames_commands_and_telemetry() {
    let mut d = device();
    assert_eq!(
        d.handle(&frame(Some(200), false, 10), 1_000),
        Handled::Frame(ApplyOutcome::Applied)
    );
    assert_eq!(
        d.handle(&frame(Some(300), false, 9), 2_000),
        Handled::Frame(ApplyOutcome::Stale)
    );
    // Another head's frame is ignored.
    let mut other = frame(Some(1), false, 11);
    other.header.head_id = ID + 1;
    assert_eq!(d.handle(&other, 2_500), Handled::Ignored);
    assert_eq!(d.head().held_fap(3), Some(200));
    // A non-key frame without FAP 3 holds it; a key frame without it sends it to neutral.
    d.handle(&frame(None, false, 11), 3_000);
    assert_eq!(d.head().held_fap(3), Some(200));
    d.handle(&frame(None, true, 12), 4_000);
    assert_eq!(d.head().held_fap(3), Some(0));
    let stop = samples::command(CommandKind::EmergencyStop, 0);
    let Handled::Command {
        ack, answer: true, ..
    } = d.handle(&stop, 5_000)
    else {
        panic!("a command is acknowledged");
    };
    assert_eq!(ack.mode, Mode::EmergencyStop.as_u8());
    assert_eq!(
        d.handle(&frame(Some(5), false, 14), 6_000),
        Handled::Frame(ApplyOutcome::EmergencyStopped)
    );
    d.head_mut().tick(10_000);
    let body = Body::Telemetry(d.telemetry());
    let t = d.message(body, 10_000);
    assert!(t.header.from_device);
    assert_eq!(t.header.head_id, ID);
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = t.encode(&mut buf).expect("telemetry encodes");
    let back = Message::decode(&buf[..n]).expect("telemetry decodes");
    let Body::Telemetry(tm) = back.body else {
        panic!("not telemetry: {back:?}");
    };
    assert_eq!(tm.mode, Mode::EmergencyStop.as_u8());
    assert_eq!(tm.last_applied_seq, Some(12));
    assert_eq!(tm.counters, d.head().counters());
    assert_eq!(tm.counters.frames_received, 5);
    assert_eq!(tm.counters.stale_dropped, 1);
    assert_eq!(tm.counters.ignored_estop, 1);
    let positions: Vec<f32> = d.head().positions().collect();
    assert_eq!(tm.positions.as_slice(), positions.as_slice());
    let hello = d.hello();
    assert_eq!(hello.channel_count, 2);
    assert!(hello.faps_supported.contains(3) && hello.faps_supported.contains(48));
    assert_eq!(hello.faps_supported.count(), 2);
}

#[test]
fn channel_targets_reach_the_head() {
    let mut d = device();
    let mut targets = heapless::Vec::new();
    targets.push(1800.0).expect("capacity");
    targets.push(5000.0).expect("capacity");
    let msg = Message::new(
        samples::header(20, false),
        Body::ChannelTargets(ChannelTargets {
            first_channel: 0,
            targets,
        }),
    );
    assert_eq!(
        d.handle(&msg, 1_000),
        Handled::Targets(ApplyOutcome::Applied)
    );
    // Targets are clamped to each channel's travel.
    assert_eq!(d.head().channel(0).map(|c| c.target()), Some(1800.0));
    assert_eq!(d.head().channel(1).map(|c| c.target()), Some(2000.0));
    // FapFrame and ChannelTargets share the stream sequence space.
    assert_eq!(
        d.handle(&frame(Some(10), false, 20), 2_000),
        Handled::Frame(ApplyOutcome::Duplicate)
    );
    d.handle(&frame(Some(10), false, 21), 3_000);
    assert_eq!(d.head().counters().frames_missed, 0);
}

/// Issue #10 / #11: Heartbeats and Commands between frames have sequence spaces of their
/// own, so they are never counted as missed frames (a SetWatchdogTimeout between two
/// frames counted as one before).
#[test]
fn commands_and_heartbeats_between_frames_are_not_missed_frames() {
    let mut d = device();
    d.handle(&hello(samples::SESSION), 0);
    d.handle(&frame(Some(10), false, 1), 1_000);
    let set = samples::command(CommandKind::SetWatchdogTimeout { ms: 500 }, 1);
    let Handled::Command { ack, .. } = d.handle(&set, 2_000) else {
        panic!("acknowledged");
    };
    assert!(ack.result.is_done(), "{ack:?}");
    assert_eq!(ack.watchdog_timeout_ms, 500);
    let hb = Message::new(
        samples::header(2, false),
        Body::Heartbeat(Heartbeat {
            state: 1,
            uptime_ms: 5,
        }),
    );
    assert_eq!(d.handle(&hb, 2_500), Handled::Heartbeat(None));
    d.handle(&frame(Some(20), false, 2), 3_000);
    let c = d.head().counters();
    assert_eq!(c.frames_applied, 2);
    assert_eq!(c.frames_missed, 0, "{c:?}");
    assert_eq!(c.out_of_order, 0, "{c:?}");
    // A real gap in the stream space is counted.
    d.handle(&frame(Some(20), false, 5), 4_000);
    assert_eq!(d.head().counters().frames_missed, 2);
}

#[test]
fn telemetry_pages_cover_more_than_32_channels() {
    let mut d = device_with(40);
    let a = d.telemetry();
    let b = d.telemetry();
    let c = d.telemetry();
    assert_eq!(
        (a.channel_count, a.first_channel, a.positions.len()),
        (40, 0, 32)
    );
    assert_eq!(
        (b.channel_count, b.first_channel, b.positions.len()),
        (40, 32, 8)
    );
    assert_eq!((c.first_channel, c.positions.len()), (0, 32));
    for page in [a, b] {
        let m = Message::new(samples::header(0, true), Body::Telemetry(page));
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        let n = m.encode(&mut buf).expect("encodes");
        assert_eq!(Message::decode(&buf[..n]), Ok(m));
    }
}

#[test]
fn device_messages_are_numbered_per_type_and_poll_announces_then_beats() {
    let mut d = device();
    let first = d.poll(0).expect("the start-up Hello");
    assert_eq!(first.body.msg_type(), MessageType::Hello);
    let mut types = Vec::new();
    while let Some(m) = d.poll(0) {
        types.push((m.body.msg_type(), m.header.seq));
    }
    assert_eq!(
        types,
        [(MessageType::Heartbeat, 0), (MessageType::Telemetry, 0)]
    );
    assert!(d.poll(50_000).is_none(), "nothing due before 100 ms");
    let due: Vec<_> = std::iter::from_fn(|| d.poll(100_000))
        .map(|m| (m.body.msg_type(), m.header.seq))
        .collect();
    assert_eq!(
        due,
        [(MessageType::Heartbeat, 1), (MessageType::Telemetry, 1)]
    );
    // The link layer's drops reach Telemetry.
    d.note_link_error(&fapstream_protocol::Error::BadCrc);
    d.note_link_error(&fapstream_protocol::Error::Cobs);
    let t = d.telemetry();
    assert_eq!(t.counters.link_dropped, 2);
    assert_eq!(t.counters.crc_errors, 1);
}
