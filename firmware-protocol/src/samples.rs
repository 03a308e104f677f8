//! Reference frames and messages: the frames the size bound and the link budget are stated
//! for (`PROTOCOL.md` §8), a smile ramp for demos, and one message of every type for the
//! test vectors.
//!
//! Value magnitudes assumed for the size bound: every translational FAP within ±1000 FAPU
//! (the real `.fap` files in `shared/data/fap-samples` stay within ±1000 for 93-100 % of
//! values, with a maximum of 3830), every rotational (AU) FAP within ±60000 (0.6 rad).

use heapless::Vec;

use crate::fap_set::{Expression, FapValues, Viseme};
use crate::message::FapFrame;
use crate::message::Header;
use crate::message::{
    AckResult, ChannelTargets, Command, CommandAck, CommandKind, Heartbeat, Hello, Identity,
    Telemetry, TelemetryCounters, capabilities, links,
};
use crate::message::{Body, Message};

/// The host session of the sample messages.
pub const SESSION: u32 = 0x5EED_0001;

/// The device's stop id in the sample messages (a Resume names it, acknowledgements,
/// Telemetry and the device Hello report it).
pub const STOP_ID: u32 = 0x0A17_5700;

/// A host Hello of session [`SESSION`] streaming at `rate_hz`.
pub fn host_hello(rate_hz: u16) -> Hello {
    Hello {
        min_version: 1,
        max_version: 1,
        channel_count: 0,
        max_rate_hz: rate_hz,
        capabilities: capabilities::FAP_FRAMES | capabilities::CHANNEL_TARGETS,
        faps_supported: crate::fap_set::FapMask::all(),
        session: SESSION,
        identity: Identity::default(),
        links: links::SERIAL,
        heartbeat_interval_ms: 100,
        telemetry_interval_ms: 100,
        playout_delay_ms: 0,
        stop_id: 0,
        replay_floor: 0,
    }
}

/// A command message of session [`SESSION`] with command sequence number `seq`.
pub fn command(kind: CommandKind, seq: u16) -> Message {
    Message::new(
        header(seq, false),
        Body::Command(Command::new(kind, SESSION)),
    )
}

/// The FAPs measured in angle units (1e-5 rad): eyeball yaw/pitch, tongue roll, head pitch,
/// yaw and roll.
pub const AU_FAPS: [usize; 8] = [23, 24, 25, 26, 47, 48, 49, 50];
/// Magnitude bound assumed for translational FAPs.
pub const TYPICAL_MAX: i32 = 1000;
/// Magnitude bound assumed for rotational (AU) FAPs.
pub const ROTATION_MAX: i32 = 60_000;

/// The worst frame under the stated assumption: all 66 low-level FAPs, translational ones
/// at ±1000 and rotational ones at ±60000, signs alternating.
pub fn full_frame() -> FapValues {
    let mut v = FapValues::default();
    for fap in 3..=68usize {
        let sign = if fap % 2 == 0 { 1 } else { -1 };
        let mag = if AU_FAPS.contains(&fap) {
            ROTATION_MAX
        } else {
            TYPICAL_MAX
        };
        v.set(fap, sign * mag);
    }
    v
}

/// The FAPs of [`smile`] and their values at full intensity (30 FAPs: lip corners pulled
/// out and up, lips parted, cheeks lifted, lower lids raised, brows up a little, a slight nod).
pub const SMILE: [(usize, i32); 30] = [
    (3, 120),
    (4, -50),
    (5, -100),
    (6, 300),
    (7, 300),
    (8, -60),
    (9, -60),
    (10, -80),
    (11, -80),
    (12, 250),
    (13, 250),
    (19, 60),
    (20, 60),
    (21, 150),
    (22, 150),
    (33, 40),
    (34, 40),
    (41, 200),
    (42, 200),
    (48, -3000),
    (51, -60),
    (52, -110),
    (53, 320),
    (54, 320),
    (55, -70),
    (56, -70),
    (57, -90),
    (58, -90),
    (59, 270),
    (60, 270),
];

/// A typical smile at `intensity` (0 = neutral, 1 = full; clamped), values rounded.
pub fn smile(intensity: f32) -> FapValues {
    let k = intensity.clamp(0.0, 1.0);
    let mut v = FapValues::default();
    for &(fap, full) in &SMILE {
        let x = full as f32 * k;
        // Round half away from zero without libm.
        let r = if x >= 0.0 { x + 0.5 } else { x - 0.5 };
        v.set(fap, r as i32);
    }
    v
}

/// Header used by the sample messages.
pub const fn header(seq: u16, from_device: bool) -> Header {
    Header {
        head_id: 3,
        seq,
        timestamp_us: 123_456_789,
        from_device,
    }
}

/// A FapFrame message.
pub fn fap_message(values: FapValues, key_frame: bool, seq: u16) -> Message {
    Message::new(
        header(seq, false),
        Body::FapFrame(FapFrame { key_frame, values }),
    )
}

/// Named sample messages, one or more of every type, used for the test vectors.
/// Long (about 180 lines): a table, one entry per named message, each built in place so the
/// vectors read as the messages they encode.
pub fn messages() -> [(&'static str, Message); 16] {
    let mut hl = FapValues::default();
    hl.mask.set(1, true);
    hl.viseme = Viseme {
        select1: 4,
        select2: 11,
        blend: 42,
        def: false,
    };
    hl.mask.set(2, true);
    hl.expression = Expression {
        select1: 1,
        intensity1: 63,
        select2: 6,
        intensity2: 20,
        init_face: false,
        def: true,
    };
    hl.set(3, 0);
    hl.set(48, -1);
    let device_hello = Hello {
        min_version: 1,
        max_version: 1,
        channel_count: 12,
        max_rate_hz: 100,
        capabilities: capabilities::FAP_FRAMES
            | capabilities::CHANNEL_TARGETS
            | capabilities::TELEMETRY
            | capabilities::CAN_FD,
        faps_supported: smile(1.0).mask,
        session: SESSION,
        identity: Identity {
            vendor_id: 0x0F5A,
            model_id: 0x0102,
            firmware: [1, 4, 2],
            unique_id: 0x0123_4567_89AB_CDEF,
        },
        links: links::SERIAL | links::CAN,
        heartbeat_interval_ms: 100,
        telemetry_interval_ms: 200,
        playout_delay_ms: 0,
        stop_id: STOP_ID,
        replay_floor: 0x0000_1234_5678_9ABC,
    };
    let mut targets = Vec::new();
    let mut positions = Vec::new();
    for i in 0..4u8 {
        let _ = targets.push(1500.0 + 125.5 * f32::from(i));
        let _ = positions.push(1490.25 - 10.0 * f32::from(i));
    }
    let telemetry = Telemetry {
        mode: 1,
        last_applied_seq: Some(65_535),
        stop_id: STOP_ID,
        counters: TelemetryCounters {
            frames_received: 1000,
            frames_applied: 990,
            stale_dropped: 3,
            duplicates_dropped: 2,
            out_of_order: 4,
            frames_missed: 5,
            crc_errors: 7,
            watchdog_trips: 1,
            ignored_estop: 5,
            ignored_parked: 0,
            link_dropped: 9,
            auth_rejected: 0,
            foreign_source: 11,
            stale_hellos: 1,
            wrong_session: 2,
            stale_commands: 3,
            wrong_stop: 4,
            not_permitted: 1,
        },
        channel_count: 12,
        first_channel: 0,
        positions,
    };
    [
        (
            "hello_host",
            Message::new(header(0, false), Body::Hello(host_hello(60))),
        ),
        (
            "hello_device",
            Message::new(header(0, true), Body::Hello(device_hello)),
        ),
        (
            "heartbeat",
            Message::new(
                header(7, false),
                Body::Heartbeat(Heartbeat {
                    state: 1,
                    uptime_ms: 3_600_000,
                }),
            ),
        ),
        ("fap_frame_full", fap_message(full_frame(), true, 65_535)),
        ("fap_frame_smile", fap_message(smile(1.0), false, 1)),
        ("fap_frame_high_level", fap_message(hl, true, 2)),
        (
            "fap_frame_empty",
            fap_message(FapValues::default(), false, 3),
        ),
        (
            "channel_targets",
            Message::new(
                header(4, false),
                Body::ChannelTargets(ChannelTargets {
                    first_channel: 2,
                    targets,
                }),
            ),
        ),
        ("command_go_neutral", command(CommandKind::GoNeutral, 0)),
        (
            "command_emergency_stop",
            command(CommandKind::EmergencyStop, 1),
        ),
        (
            "command_resume",
            command(CommandKind::Resume { stop_id: STOP_ID }, 2),
        ),
        (
            "command_set_watchdog",
            command(CommandKind::SetWatchdogTimeout { ms: 250 }, 3),
        ),
        (
            "command_ack_accepted",
            Message::new(
                header(1, true),
                Body::CommandAck(CommandAck {
                    code: 2,
                    result: AckResult::Accepted,
                    mode: 4,
                    command_seq: 1,
                    session: SESSION,
                    watchdog_timeout_ms: 120,
                    stop_id: STOP_ID + 1,
                }),
            ),
        ),
        (
            "command_ack_stale",
            Message::new(
                header(2, true),
                Body::CommandAck(CommandAck {
                    code: 3,
                    result: AckResult::Stale,
                    mode: 4,
                    command_seq: 65_535,
                    session: SESSION,
                    watchdog_timeout_ms: 250,
                    stop_id: STOP_ID,
                }),
            ),
        ),
        (
            "command_ack_wrong_stop",
            Message::new(
                header(3, true),
                Body::CommandAck(CommandAck {
                    code: 3,
                    result: AckResult::WrongStop,
                    mode: 4,
                    command_seq: 2,
                    session: SESSION,
                    watchdog_timeout_ms: 120,
                    stop_id: STOP_ID + 1,
                }),
            ),
        ),
        (
            "telemetry",
            Message::new(header(40_000, true), Body::Telemetry(telemetry)),
        ),
    ]
}
