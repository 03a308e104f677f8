//! The messages drive the device core: Command maps onto DeviceCommand, FapFrames are
//! applied with their sequence numbers (key frames send absent FAPs to neutral), and
//! Telemetry carries the head's counters and positions back.

use fapstream_protocol::device::{self, Handled};
use fapstream_protocol::device::{
    ApplyOutcome, ChannelConfig, DeviceCommand, FapTerms, Head, HeadConfig, Mode, SlewLimits,
    TravelRange,
};
use fapstream_protocol::message::{Body, Command, MAX_MESSAGE_LEN, Message, TelemetryCounters};
use fapstream_protocol::{FapValues, samples};

fn head() -> Head<4> {
    let range = TravelRange {
        min: 1000.0,
        neutral: 1500.0,
        max: 2000.0,
    };
    let limits = SlewLimits {
        max_velocity: 1.0e6,
        max_acceleration: 1.0e9,
    };
    let channels = [
        ChannelConfig::new(FapTerms::one(3), range, limits),
        ChannelConfig::new(FapTerms::one(48), range, limits).with_gain(0.01),
    ];
    Head::new(&channels, HeadConfig::default()).expect("valid calibration")
}

fn frame(fap3: Option<i32>, key_frame: bool, seq: u16) -> Message {
    let mut v = FapValues::default();
    if let Some(x) = fap3 {
        v.set(3, x);
    }
    v.set(48, 100);
    samples::fap_message(v, key_frame, seq)
}

fn cmd(c: Command, seq: u16) -> Message {
    Message::new(samples::header(seq, false), Body::Command(c))
}

#[test]
fn commands_map_both_ways() {
    for c in [
        Command::GoNeutral,
        Command::EmergencyStop,
        Command::Resume,
        Command::SetWatchdogTimeout { ms: 250 },
    ] {
        let d: DeviceCommand = c.into();
        assert_eq!(Command::from(d), c);
    }
}

#[test]
fn frames_commands_and_telemetry() {
    let mut h = head();
    let id = samples::header(0, false).head_id;
    assert_eq!(
        device::handle(&mut h, id, &frame(Some(200), false, 10), 1_000),
        Handled::Frame(ApplyOutcome::Applied)
    );
    assert_eq!(
        device::handle(&mut h, id, &frame(Some(300), false, 9), 2_000),
        Handled::Frame(ApplyOutcome::Stale)
    );
    // Another head's frame is ignored.
    assert_eq!(
        device::handle(&mut h, id + 1, &frame(Some(1), false, 11), 2_500),
        Handled::Ignored
    );
    assert_eq!(h.held_fap(3), Some(200));
    // A non-key frame without FAP 3 holds it; a key frame without it sends it to neutral.
    device::handle(&mut h, id, &frame(None, false, 11), 3_000);
    assert_eq!(h.held_fap(3), Some(200));
    device::handle(&mut h, id, &frame(None, true, 12), 4_000);
    assert_eq!(h.held_fap(3), Some(0));
    assert_eq!(
        device::handle(&mut h, id, &cmd(Command::EmergencyStop, 13), 5_000),
        Handled::Command(Mode::EmergencyStop)
    );
    assert_eq!(
        device::handle(&mut h, id, &frame(Some(5), false, 14), 6_000),
        Handled::Frame(ApplyOutcome::EmergencyStopped)
    );
    h.tick(10_000);
    let t = device::telemetry_message(&h, samples::header(77, false));
    assert!(t.header.from_device);
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = t.encode(&mut buf).expect("telemetry encodes");
    let back = Message::decode(&buf[..n]).expect("telemetry decodes");
    let Body::Telemetry(tm) = back.body else {
        panic!("not telemetry: {back:?}");
    };
    assert_eq!(tm.mode, Mode::EmergencyStop.as_u8());
    assert_eq!(tm.last_applied_seq, Some(12));
    assert_eq!(tm.counters, TelemetryCounters::from(h.counters()));
    assert_eq!(tm.counters.frames_received, 5);
    assert_eq!(tm.counters.stale_dropped, 1);
    assert_eq!(tm.counters.ignored_estop, 1);
    let positions: Vec<f32> = h.positions().collect();
    assert_eq!(tm.positions.as_slice(), positions.as_slice());
    let hello = device::device_hello(&h, 100);
    assert_eq!(hello.channel_count, 2);
    assert!(hello.faps_supported.contains(3) && hello.faps_supported.contains(48));
    assert_eq!(hello.faps_supported.count(), 2);
}

#[test]
fn channel_targets_and_heartbeats_reach_the_head() {
    let mut h = head();
    let id = samples::header(0, false).head_id;
    let mut targets = heapless::Vec::new();
    targets.push(1800.0).expect("capacity");
    targets.push(5000.0).expect("capacity");
    let msg = Message::new(
        samples::header(20, false),
        Body::ChannelTargets(fapstream_protocol::message::ChannelTargets {
            first_channel: 0,
            targets,
        }),
    );
    assert_eq!(
        device::handle(&mut h, id, &msg, 1_000),
        Handled::Targets(ApplyOutcome::Applied)
    );
    // Targets are clamped to each channel's travel.
    assert_eq!(h.channel(0).map(|c| c.target()), Some(1800.0));
    assert_eq!(h.channel(1).map(|c| c.target()), Some(2000.0));
    // A heartbeat with the next sequence number is noted, so the next frame is no gap.
    let hb = Message::new(
        samples::header(21, false),
        Body::Heartbeat(fapstream_protocol::message::Heartbeat {
            state: 1,
            uptime_ms: 5,
        }),
    );
    assert_eq!(device::handle(&mut h, id, &hb, 2_000), Handled::Heartbeat);
    device::handle(&mut h, id, &frame(Some(10), false, 22), 3_000);
    assert_eq!(h.counters().frames_missed, 0);
}

/// Issue #10: a Command between two frames took a sequence number the head never noted, so
/// a SetWatchdogTimeout between frames counted as a missed frame.
#[test]
fn a_command_between_frames_is_not_a_missed_frame() {
    let mut h = head();
    let id = samples::header(0, false).head_id;
    device::handle(&mut h, id, &frame(Some(10), false, 1), 1_000);
    let set = cmd(Command::SetWatchdogTimeout { ms: 500 }, 2);
    assert_eq!(
        device::handle(&mut h, id, &set, 2_000),
        Handled::Command(Mode::Following)
    );
    device::handle(&mut h, id, &frame(Some(20), false, 3), 3_000);
    let c = h.counters();
    assert_eq!(c.frames_applied, 2);
    assert_eq!(c.frames_missed, 0, "{c:?}");
    assert_eq!(c.out_of_order, 0, "{c:?}");
}
