//! Safe commands (`PROTOCOL.md` §5.5, §5.6, §9): every command is acknowledged with a result;
//! commands are ordered per host session, so a stale or repeated command never undoes a newer
//! one (an old Resume never releases a newer emergency stop); the emergency stop is carried
//! out whatever its order, session or the mode; a restarted host is never locked out.

use fapstream_protocol::device::{ApplyOutcome, Handled, Mode};
use fapstream_protocol::message::{
    AckResult, Body, Command, CommandAck, CommandKind, Message, seq_newer,
};
use fapstream_protocol::samples;
use proptest::prelude::*;

use super::{device, frame, hello};

fn ack(h: Handled) -> CommandAck {
    match h {
        Handled::Command {
            ack, answer: true, ..
        } => ack,
        other => panic!("not an acknowledged command: {other:?}"),
    }
}

fn command(kind: CommandKind, seq: u16, session: u32) -> Message {
    Message::new(
        samples::header(seq, false),
        Body::Command(Command::new(kind, session)),
    )
}

const S: u32 = samples::SESSION;

#[test]
fn every_command_is_acknowledged_with_its_result() {
    let mut d = device();
    d.handle(&hello(S), 0);
    let a = ack(d.handle(&command(CommandKind::GoNeutral, 10, S), 1_000));
    assert_eq!(
        (a.result, a.mode, a.command_seq, a.code),
        (AckResult::Accepted, 3, 10, 1)
    );
    // The same command again (its first acknowledgement lost): not carried out twice.
    let a = ack(d.handle(&command(CommandKind::GoNeutral, 10, S), 2_000));
    assert_eq!(a.result, AckResult::Duplicate);
    assert!(a.result.is_done());
    // An older one is stale and never carried out.
    let a = ack(d.handle(
        &command(
            CommandKind::Resume {
                stop_id: d.stop_id(),
            },
            9,
            S,
        ),
        3_000,
    ));
    assert_eq!((a.result, a.mode), (AckResult::Stale, Mode::Parked.as_u8()));
    // Another session's command is refused.
    let a = ack(d.handle(
        &command(
            CommandKind::Resume {
                stop_id: d.stop_id(),
            },
            11,
            S + 1,
        ),
        4_000,
    ));
    assert_eq!(a.result, AckResult::WrongSession);
    let a = ack(d.handle(
        &command(
            CommandKind::Resume {
                stop_id: d.stop_id(),
            },
            11,
            S,
        ),
        5_000,
    ));
    assert_eq!(
        (a.result, a.mode),
        (AckResult::Accepted, Mode::Idle.as_u8())
    );
}

#[test]
fn go_to_neutral_during_an_emergency_stop_is_not_permitted() {
    let mut d = device();
    d.handle(&hello(S), 0);
    ack(d.handle(&command(CommandKind::EmergencyStop, 1, S), 1_000));
    let a = ack(d.handle(&command(CommandKind::GoNeutral, 2, S), 2_000));
    assert_eq!((a.result, a.mode), (AckResult::NotPermitted, 4));
    assert_eq!(d.head().mode(), Mode::EmergencyStop);
}

#[test]
fn an_old_resume_never_releases_a_newer_emergency_stop() {
    let mut d = device();
    d.handle(&hello(S), 0);
    d.handle(&frame(Some(300), false, 1), 1_000);
    // The host sent Resume (5), then E-stop (6); Resume arrives late, and again as a retry.
    ack(d.handle(&command(CommandKind::EmergencyStop, 6, S), 2_000));
    for t in [3_000, 4_000] {
        let a = ack(d.handle(
            &command(
                CommandKind::Resume {
                    stop_id: d.stop_id(),
                },
                5,
                S,
            ),
            t,
        ));
        assert_eq!(a.result, AckResult::Stale);
        assert_eq!(d.head().mode(), Mode::EmergencyStop);
    }
    // A Resume of an earlier session (a host that restarted) neither.
    let a = ack(d.handle(
        &command(
            CommandKind::Resume {
                stop_id: d.stop_id(),
            },
            7,
            S - 1,
        ),
        5_000,
    ));
    assert_eq!(a.result, AckResult::WrongSession);
    // A new host session does not release it either.
    assert!(matches!(
        d.handle(&hello(S + 7), 6_000),
        Handled::Hello {
            new_session: true,
            ..
        }
    ));
    assert_eq!(d.head().mode(), Mode::EmergencyStop);
    assert_eq!(
        d.handle(&frame(Some(1), false, 1), 7_000),
        Handled::Frame(ApplyOutcome::EmergencyStopped)
    );
    // Only a Resume of the adopted session does.
    let a = ack(d.handle(
        &command(
            CommandKind::Resume {
                stop_id: d.stop_id(),
            },
            0,
            S + 7,
        ),
        8_000,
    ));
    assert_eq!(
        (a.result, a.mode),
        (AckResult::Accepted, Mode::Following.as_u8())
    );
}

#[test]
fn emergency_stop_is_carried_out_whatever_its_order_or_session() {
    for (seq, session) in [(1u16, S), (0, S), (3, S + 99), (3, 0)] {
        let mut d = device();
        d.handle(&hello(S), 0);
        ack(d.handle(
            &command(CommandKind::SetWatchdogTimeout { ms: 300 }, 2, S),
            500,
        ));
        let a = ack(d.handle(&command(CommandKind::EmergencyStop, seq, session), 1_000));
        assert_eq!(a.result, AckResult::Accepted, "seq {seq} session {session}");
        assert_eq!(d.head().mode(), Mode::EmergencyStop);
    }
}

#[test]
fn a_restarted_host_is_not_locked_out_by_its_old_numbers() {
    let mut d = device();
    d.handle(&hello(S), 0);
    d.handle(&frame(Some(300), false, 30_000), 1_000);
    ack(d.handle(
        &command(CommandKind::SetWatchdogTimeout { ms: 1000 }, 30_000, S),
        1_500,
    ));
    // The host restarts with a new session and numbers from 0 again.
    d.handle(&hello(S + 1), 2_000);
    assert_eq!(
        d.handle(&frame(Some(10), false, 0), 3_000),
        Handled::Frame(ApplyOutcome::Applied)
    );
    let a = ack(d.handle(&command(CommandKind::GoNeutral, 0, S + 1), 4_000));
    assert_eq!(a.result, AckResult::Accepted);
    // The Hello's retry (same session) clears nothing.
    d.handle(&frame(Some(10), false, 1), 5_000);
    assert!(matches!(
        d.handle(&hello(S + 1), 6_000),
        Handled::Hello {
            new_session: false,
            reply: Some(_)
        }
    ));
    let a = ack(d.handle(
        &command(
            CommandKind::Resume {
                stop_id: d.stop_id(),
            },
            0,
            S + 1,
        ),
        7_000,
    ));
    assert_eq!(a.result, AckResult::Duplicate);
}

#[test]
fn without_a_hello_commands_of_session_zero_are_taken() {
    let mut d = device();
    let a = ack(d.handle(&command(CommandKind::GoNeutral, 0, 0), 1_000));
    assert_eq!(a.result, AckResult::Accepted);
    let a = ack(d.handle(
        &command(
            CommandKind::Resume {
                stop_id: d.stop_id(),
            },
            1,
            S,
        ),
        2_000,
    ));
    assert_eq!(a.result, AckResult::WrongSession);
}

fn kind() -> impl Strategy<Value = CommandKind> {
    prop_oneof![
        Just(CommandKind::GoNeutral),
        Just(CommandKind::EmergencyStop),
        Just(CommandKind::Resume { stop_id: 0 }),
        (0u32..2000).prop_map(|ms| CommandKind::SetWatchdogTimeout { ms }),
    ]
}

proptest! {
    /// The host sends numbered commands; the network reorders, repeats and delays them, and
    /// adds commands of an earlier session. Whatever arrives in whatever order: a command
    /// other than the emergency stop is carried out only if it is newer than every command
    /// carried out before it in the session, never twice, never from another session; an
    /// emergency stop is always carried out; and a Resume is accepted only if it is newer
    /// than the last emergency stop that was newer than everything before it.
    #[test]
    fn no_stale_or_repeated_command_is_ever_carried_out(
        base in any::<u16>(),
        sent in prop::collection::vec(kind(), 1..24),
        order in prop::collection::vec((any::<prop::sample::Index>(), any::<bool>()), 1..60),
    ) {
        let mut d = device();
        d.handle(&hello(S), 0);
        let mut last_done: Option<u16> = None;
        let mut newest_stop: Option<u16> = None;
        for (step, (pick, old_session)) in order.iter().enumerate() {
            let i = pick.index(sent.len());
            let seq = base.wrapping_add(i as u16);
            // A Resume names the stop in force when it arrives (the best a sender can do).
            let k = match sent[i] {
                CommandKind::Resume { .. } => CommandKind::Resume { stop_id: d.stop_id() },
                k => k,
            };
            let session = if *old_session && step % 3 == 0 { S - 1 } else { S };
            let mode_before = d.head().mode();
            let a = ack(d.handle(&command(k, seq, session), 1_000 * step as u64 + 1_000));
            prop_assert_eq!(a.command_seq, seq);
            let newer = last_done.is_none_or(|l| seq_newer(seq, l));
            if k == CommandKind::EmergencyStop {
                prop_assert_eq!(a.result, AckResult::Accepted);
                prop_assert_eq!(d.head().mode(), Mode::EmergencyStop);
                if session == S && newer {
                    last_done = Some(seq);
                    newest_stop = Some(seq);
                }
                continue;
            }
            if session != S {
                prop_assert_eq!(a.result, AckResult::WrongSession);
                prop_assert_eq!(d.head().mode(), mode_before);
                continue;
            }
            if !newer {
                prop_assert!(matches!(
                    a.result,
                    AckResult::Stale | AckResult::Duplicate | AckResult::NotPermitted
                ));
                prop_assert_eq!(d.head().mode(), mode_before, "a stale command changed the mode");
                continue;
            }
            last_done = Some(seq);
            if matches!(k, CommandKind::Resume { .. }) && mode_before == Mode::EmergencyStop {
                // (A stale or other-session stop stops too, but records no order; a newer
                // Resume releases it, which is what the host, who sent both, meant.)
                if let Some(stop) = newest_stop {
                    prop_assert!(seq_newer(seq, stop), "resume {} released stop {}", seq, stop);
                }
            }
            if k == CommandKind::GoNeutral && mode_before == Mode::EmergencyStop {
                prop_assert_eq!(a.result, AckResult::NotPermitted);
            } else {
                prop_assert_eq!(a.result, AckResult::Accepted);
            }
        }
    }
}

#[test]
fn a_refused_command_s_retry_gets_its_refusal_again_not_duplicate() {
    let mut d = device();
    d.handle(&hello(S), 0);
    ack(d.handle(&command(CommandKind::EmergencyStop, 1, S), 1_000));
    let a = ack(d.handle(&command(CommandKind::GoNeutral, 2, S), 2_000));
    assert_eq!(a.result, AckResult::NotPermitted);
    // Its retry (the first answer lost) is refused again: Duplicate would say "carried out".
    let a = ack(d.handle(&command(CommandKind::GoNeutral, 2, S), 3_000));
    assert_eq!(a.result, AckResult::NotPermitted);
    let wrong = CommandKind::Resume {
        stop_id: d.stop_id().wrapping_sub(1),
    };
    let a = ack(d.handle(&command(wrong, 3, S), 4_000));
    assert_eq!((a.result, a.stop_id), (AckResult::WrongStop, d.stop_id()));
    let a = ack(d.handle(&command(wrong, 3, S), 5_000));
    assert_eq!(a.result, AckResult::WrongStop);
    assert_eq!(d.head().mode(), Mode::EmergencyStop);
    let c = d.counters();
    assert_eq!((c.not_permitted, c.wrong_stop), (2, 2));
}
