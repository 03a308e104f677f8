//! Findings 1, 2, 5, 6, 7, 9 and 10 of issue #17 over real UDP sockets.

use fapstream_protocol::device::{ApplyOutcome, Handled, Mode};
use fapstream_protocol::message::{AckResult, Body, CommandKind, Heartbeat, Message};
use fapstream_protocol::samples;

use crate::rig::{FIRST_STOP, ID, Rig, command, for_head, frame, hello};

const S: u32 = 0x6000_0000;

/// Finding 1: a Resume sent before a second source's stop never releases that stop, even
/// retried (unsigned: a panel with session 0).
#[test]
fn a_late_resume_never_releases_a_newer_stop_from_another_source() {
    let mut rig = Rig::new();
    let mut host = rig.peer();
    let mut panel = rig.peer();
    host.send(&hello(S));
    rig.pump();
    assert_eq!(host.hello().expect("device hello").stop_id, FIRST_STOP);
    host.send(&command(CommandKind::EmergencyStop, 1, S));
    rig.pump();
    let stop = host.ack().expect("ack").stop_id;
    assert_eq!(stop, FIRST_STOP + 1, "a stop advances stop_id");
    // The host releases its stop, but its Resume is delayed behind the panel's stop.
    let resume = host.bytes(&command(CommandKind::Resume { stop_id: stop }, 2, S));
    panel.send(&command(CommandKind::EmergencyStop, 0, 0));
    rig.pump();
    let panel_ack = panel.ack().expect("the panel's stop is answered");
    assert_eq!(panel_ack.result, AckResult::Accepted);
    assert_eq!(panel_ack.stop_id, stop + 1);
    for _ in 0..3 {
        host.send_bytes(&resume);
        rig.pump();
        let a = host.ack().expect("the resume is answered");
        assert_eq!(
            (a.result, a.mode),
            (AckResult::WrongStop, Mode::EmergencyStop.as_u8())
        );
        assert_eq!(a.stop_id, stop + 1, "the ack names the stop in force");
    }
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);
    assert_eq!(rig.telemetry().counters.wrong_stop, 3);
    // A Resume naming the panel's stop (the operator saw it) releases it.
    host.send(&command(CommandKind::Resume { stop_id: stop + 1 }, 3, S));
    rig.pump();
    assert_eq!(host.ack().expect("ack").result, AckResult::Accepted);
    assert_eq!(rig.device.head().mode(), Mode::Following);
}

/// Finding 1 on a signed link: the second station signs too (another session), the host's
/// Resume is retried re-signed; it still does not release the newer stop.
#[test]
fn a_late_signed_resume_never_releases_a_newer_signed_stop() {
    let mut rig = Rig::keyed();
    let mut host = rig.signed_peer();
    let mut station = rig.signed_peer();
    host.send(&hello(S));
    rig.pump();
    let answer = host.hello().expect("device hello");
    // The Hello carries the replay floor: the host Hello's timestamp (1) was accepted.
    assert_eq!(answer.replay_floor, 1);
    let stop = answer.stop_id;
    host.send(&command(CommandKind::EmergencyStop, 1, S));
    rig.pump();
    let stop = host.ack().map(|a| a.stop_id).unwrap_or(stop);
    station.ts = 1_000;
    station.send(&command(CommandKind::EmergencyStop, 0, 0x0BAD_0000));
    rig.pump();
    assert_eq!(station.ack().expect("answered").result, AckResult::Accepted);
    host.ts = 2_000;
    for seq_retry in 0..3 {
        // Signed afresh for each retry (§10.1 S4).
        host.send(&command(CommandKind::Resume { stop_id: stop }, 2, S));
        rig.pump();
        let a = host.ack().expect("answered");
        assert_eq!(a.result, AckResult::WrongStop, "retry {seq_retry}");
    }
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);
}

/// Finding 2: a delayed Hello of an older session is refused (answered with the adopted
/// session, counted) and clears nothing; its Resume is WrongSession.
#[test]
fn a_stale_hello_cannot_re_adopt_an_older_session() {
    let mut rig = Rig::new();
    let mut host = rig.peer();
    host.send(&hello(S));
    rig.pump();
    host.hello().expect("hello");
    host.send(&command(CommandKind::EmergencyStop, 5, S));
    rig.pump();
    let stop = host.ack().expect("ack").stop_id;
    // The previous run's Hello and Resume, delayed in the network, from the same address.
    host.send(&hello(S - 10));
    rig.pump();
    assert!(matches!(
        rig.last(),
        Handled::HelloRefused { reply: Some(_) }
    ));
    let answer = host.hello().expect("a refused Hello is answered");
    assert_eq!(answer.session, S, "the answer carries the adopted session");
    assert_eq!(rig.device.session(), S);
    assert_eq!(rig.device.last_command_seq(), Some(5), "history untouched");
    host.send(&command(CommandKind::Resume { stop_id: stop }, 0, S - 10));
    rig.pump();
    assert_eq!(host.ack().expect("ack").result, AckResult::WrongSession);
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);
    let c = rig.telemetry().counters;
    assert_eq!((c.stale_hellos, c.wrong_session), (1, 1));
    // The host that restarted picks adopted + 1 and is adopted.
    host.send(&hello(answer.session + 1));
    rig.pump();
    assert!(matches!(
        rig.last(),
        Handled::Hello {
            new_session: true,
            ..
        }
    ));
}

/// Finding 2, blind: two broadcast datagrams (a Hello and a Resume) from someone who knows
/// nothing do not release a stop: the Resume cannot name the stop.
#[test]
fn a_blind_hello_and_resume_do_not_release_a_stop() {
    let mut rig = Rig::new();
    let mut host = rig.peer();
    let mut blind = rig.peer();
    host.send(&hello(S));
    host.send(&command(CommandKind::EmergencyStop, 1, S));
    rig.pump();
    for session in [S + 1, S.wrapping_add(0x8000_0000), 1] {
        let h = for_head(hello(session), 255);
        blind.send(&h);
        for guess in [0, 1, FIRST_STOP] {
            let r = for_head(
                command(CommandKind::Resume { stop_id: guess }, 0, session),
                255,
            );
            blind.send(&r);
        }
    }
    rig.pump();
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);
}

/// Finding 5: the reply address moves only on a message of the current session from the
/// session's source; nothing an attacker sends steals the device's own messages.
#[test]
fn replies_cannot_be_stolen() {
    for keyed in [false, true] {
        let mut rig = if keyed { Rig::keyed() } else { Rig::new() };
        let mut host = if keyed { rig.signed_peer() } else { rig.peer() };
        let mut thief = rig.peer();
        host.send(&hello(S));
        rig.pump();
        host.hello().expect("hello");
        let host_addr = host.socket.local_addr().expect("addr");
        assert_eq!(rig.reply_to, Some(host_addr));
        // Another head's traffic, a device's Telemetry, frames and commands of the session
        // (unsigned on the keyed device), an older Hello, a heartbeat.
        let telemetry = Message::new(samples::header(1, true), {
            let t = rig.telemetry();
            Body::Telemetry(t)
        });
        let crafted = [
            for_head(frame(7, 100), ID + 1),
            telemetry,
            frame(100, 100),
            command(CommandKind::SetWatchdogTimeout { ms: 60_000 }, 9, S),
            hello(S - 1),
            Message::new(
                samples::header(3, false),
                Body::Heartbeat(Heartbeat {
                    state: 0,
                    uptime_ms: 1,
                }),
            ),
        ];
        for m in &crafted {
            thief.send(m);
        }
        rig.pump();
        assert_eq!(rig.reply_to, Some(host_addr), "keyed {keyed}");
        let t = rig.telemetry();
        rig.send_own(Body::Telemetry(t));
        // The thief got answers to its own messages at most, never the device's own.
        while let Some(m) = thief.recv() {
            assert!(
                !matches!(m.body, Body::Telemetry(_)),
                "keyed {keyed}: {m:?}"
            );
        }
        let mut got = false;
        while let Some(m) = host.recv() {
            got |= matches!(m.body, Body::Telemetry(_));
        }
        assert!(got, "keyed {keyed}: the host gets the device's Telemetry");
    }
}

/// Finding 6: one forged frame from another port (no Hello, seq = last + 32767) is ignored
/// and counted; the real stream goes on.
#[test]
fn a_forged_frame_from_another_source_does_not_lock_the_stream_out() {
    let mut rig = Rig::new();
    let mut host = rig.peer();
    let mut forger = rig.peer();
    host.send(&hello(S));
    rig.pump();
    for seq in 1..=5 {
        host.send(&frame(seq, 100 * i32::from(seq)));
    }
    rig.pump();
    forger.send(&frame(5 + 32_767, 9_999));
    rig.pump();
    assert_eq!(rig.last(), &Handled::Foreign);
    for seq in 6..=10 {
        host.send(&frame(seq, 100 * i32::from(seq)));
    }
    rig.pump();
    assert_eq!(rig.last(), &Handled::Frame(ApplyOutcome::Applied));
    assert_eq!(rig.device.head().held_fap(3), Some(1000));
    let c = rig.telemetry().counters;
    assert_eq!(
        (c.frames_applied, c.stale_dropped, c.foreign_source),
        (10, 0, 1)
    );
    assert_eq!(
        c.frames_received, 10,
        "the forged frame never reached the head"
    );
}

/// Finding 7: after a Resume from go to neutral, a frame older than the last one applied
/// is not applied (counted stale).
#[test]
fn after_a_park_and_resume_no_older_frame_is_applied() {
    let mut rig = Rig::new();
    let mut host = rig.peer();
    host.send(&hello(S));
    for seq in 1..=10 {
        host.send(&frame(seq, 10 * i32::from(seq)));
    }
    host.send(&command(CommandKind::GoNeutral, 1, S));
    rig.pump();
    let stop = host.ack().expect("ack").stop_id;
    assert_eq!(stop, FIRST_STOP + 1, "go to neutral is a stop");
    host.send(&command(CommandKind::Resume { stop_id: stop }, 2, S));
    rig.pump();
    assert_eq!(host.ack().expect("ack").result, AckResult::Accepted);
    host.send(&frame(4, 4_000));
    rig.pump();
    assert_eq!(rig.last(), &Handled::Frame(ApplyOutcome::Stale));
    assert_eq!(rig.device.head().mode(), Mode::Idle);
    host.send(&frame(11, 110));
    rig.pump();
    assert_eq!(rig.last(), &Handled::Frame(ApplyOutcome::Applied));
    assert_eq!(rig.telemetry().counters.stale_dropped, 1);
}

/// Finding 9: a watchdog timeout set in one session does not persist into the next.
#[test]
fn a_new_session_resets_the_watchdog_timeout_and_rate() {
    let mut rig = Rig::new();
    let mut host = rig.peer();
    host.send(&hello(S));
    host.send(&command(
        CommandKind::SetWatchdogTimeout { ms: 60_000 },
        1,
        S,
    ));
    rig.pump();
    assert_eq!(host.ack().expect("ack").watchdog_timeout_ms, 60_000);
    let mut h = hello(S + 1);
    if let Body::Hello(hello) = &mut h.body {
        hello.max_rate_hz = 0;
    }
    host.send(&h);
    rig.pump();
    // Back to the rule with the default 40 ms period: 120 ms.
    assert_eq!(rig.device.head().status().watchdog_timeout_ms, 120);
    host.send(&command(CommandKind::GoNeutral, 0, S + 1));
    rig.pump();
    assert_eq!(host.ack().expect("ack").watchdog_timeout_ms, 120);
}

/// Finding 10: a bad-CRC datagram reaches `crc_errors`; frames for other heads and frames
/// that fail authentication do not count in `frames_received`; every rejection once.
#[test]
fn counters_tell_the_truth() {
    let mut rig = Rig::keyed();
    let mut host = rig.signed_peer();
    let mut other = rig.peer();
    host.send(&hello(S));
    host.send(&frame(1, 100));
    rig.pump();
    let mut bad = host.bytes(&frame(2, 200));
    bad[14] ^= 0x40;
    other.send_bytes(&bad);
    other.send(&frame(3, 300));
    other.send(&for_head(frame(4, 400), ID + 1));
    rig.pump();
    host.send(&Message::new(
        samples::header(1, false),
        Body::Heartbeat(Heartbeat {
            state: 1,
            uptime_ms: 5,
        }),
    ));
    rig.pump();
    let c = rig.telemetry().counters;
    assert_eq!(c.crc_errors, 1);
    assert_eq!(c.link_dropped, 1);
    assert_eq!(c.auth_rejected, 1, "the unsigned frame");
    assert_eq!(c.frames_received, 1);
    assert_eq!(c.frames_applied, 1);
    assert_eq!(c.foreign_source, 0, "rejected once, as unauthenticated");
}
