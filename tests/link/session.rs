//! The session's command answers (PROTOCOL.md §5.5 "Host side"): a verified acknowledgement
//! of the pending command ends its retries when the device has decided, one for another
//! command or another session does not, Unauthenticated never does, and WrongSession starts
//! the Hello exchange again. An emergency stop is repeated without a limit until it is
//! carried out (WrongSession and Stale do not end it; Stale re-issues it), and nothing
//! overtakes it: a command given meanwhile waits for the stop's answer.

use std::time::Instant;

use fapstream::link::SessionParams;
use fapstream::link::session::{COMMAND_ATTEMPTS, DeviceEvent, Session};
use fapstream::protocol::message::{AckResult, Body, CommandAck, CommandKind, Header, Message};
use fapstream::sink::HeadCommand;

use super::common::{device_hello, stream};

fn from_device(body: Body) -> Message {
    Message::new(
        Header {
            head_id: 1,
            seq: 0,
            timestamp_us: 0,
            from_device: true,
        },
        body,
    )
}

fn ack(result: AckResult, command_seq: u16, session: u32) -> Message {
    from_device(Body::CommandAck(CommandAck {
        code: 2,
        result,
        mode: 4,
        command_seq,
        session,
        watchdog_timeout_ms: 100,
        stop_id: 1,
    }))
}

/// A session whose Hello the device has answered (adopting its session).
fn greeted() -> Session {
    let mut s = Session::new(SessionParams::default(), &stream(100.0), 0);
    s.connected(Instant::now()).unwrap();
    let mut hello = device_hello(3);
    hello.session = s.session_id();
    s.accept(&from_device(Body::Hello(hello)));
    assert_eq!(s.hello_due(), None);
    s
}

/// A device Hello that has not adopted this session (the device refused ours, or restarted)
/// asks for ours again at once (PROTOCOL.md §10.4 P5).
#[test]
fn a_device_hello_of_another_session_asks_for_ours_again() {
    let mut s = Session::new(SessionParams::default(), &stream(100.0), 0);
    let sent = Instant::now();
    s.connected(sent).unwrap();
    assert!(s.hello_due().is_some_and(|t| t > sent));
    s.accept(&from_device(Body::Hello(device_hello(3))));
    assert!(s.hello_due().is_some_and(|t| t <= Instant::now()));
}

#[test]
fn only_the_pending_commands_own_ack_ends_its_retries() {
    let mut s = greeted();
    let cmd = s
        .command(HeadCommand::Neutral, Instant::now())
        .unwrap()
        .unwrap();
    let id = s.session_id();
    // Another command's number, or another session's: still pending.
    for other in [
        ack(AckResult::Accepted, cmd.seq().wrapping_add(1), id),
        ack(AckResult::Accepted, cmd.seq(), id ^ 1),
    ] {
        match s.accept(&other) {
            DeviceEvent::CommandAck { acked, .. } => assert!(!acked),
            e => panic!("{e:?}"),
        }
        assert!(s.command_due().is_some());
    }
    // Its own, even Stale: the device has decided; repeating cannot change it.
    match s.accept(&ack(AckResult::Stale, cmd.seq(), id)) {
        DeviceEvent::CommandAck { acked, ack } => {
            assert!(acked);
            assert_eq!(ack.result, AckResult::Stale);
        }
        e => panic!("{e:?}"),
    }
    assert_eq!(s.command_due(), None);
    assert_eq!(s.hello_due(), None, "Stale needs no new Hello");
}

#[test]
fn wrong_session_starts_the_hello_exchange_again() {
    let mut s = greeted();
    let cmd = s
        .command(HeadCommand::Resume, Instant::now())
        .unwrap()
        .unwrap();
    let before = Instant::now();
    s.accept(&ack(AckResult::WrongSession, cmd.seq(), s.session_id()));
    assert_eq!(s.command_due(), None);
    let due = s.hello_due().expect("a Hello is due after WrongSession");
    assert!(due <= Instant::now() && due >= before, "due at once");
}

fn stop(s: &mut Session) -> fapstream::link::OutMessage {
    s.command(HeadCommand::EmergencyStop, Instant::now())
        .unwrap()
        .expect("a stop is sent at once")
}

/// Whether an ack of `result` for `seq` in the session's own session ends the repeats.
fn acked(s: &mut Session, result: AckResult, seq: u16) -> bool {
    let m = ack(result, seq, s.session_id());
    match s.accept(&m) {
        DeviceEvent::CommandAck { acked, .. } => acked,
        e => panic!("{e:?}"),
    }
}

#[test]
fn a_stop_is_repeated_without_a_limit_other_commands_ten_times() {
    let mut s = greeted();
    let cmd = stop(&mut s);
    for i in 0..(3 * COMMAND_ATTEMPTS) {
        let m = s
            .command_retry(Instant::now())
            .unwrap_or_else(|()| panic!("the stop was given up after {i} repeats"))
            .expect("still pending");
        assert_eq!(m.seq(), cmd.seq());
    }
    let mut s = greeted();
    s.command(HeadCommand::Neutral, Instant::now()).unwrap();
    for _ in 1..COMMAND_ATTEMPTS {
        assert!(s.command_retry(Instant::now()).unwrap().is_some());
    }
    assert!(s.command_retry(Instant::now()).is_err());
    assert_eq!(s.command_due(), None);
}

#[test]
fn an_unauthenticated_answer_ends_no_retry() {
    for command in [HeadCommand::EmergencyStop, HeadCommand::Neutral] {
        let mut s = greeted();
        let cmd = s.command(command, Instant::now()).unwrap().unwrap();
        assert!(!acked(&mut s, AckResult::Unauthenticated, cmd.seq()));
        assert!(s.command_due().is_some(), "{command:?}");
        // The repeat keeps the number; an answer that it was carried out ends it.
        let m = s.command_retry(Instant::now()).unwrap().unwrap();
        assert_eq!(m.seq(), cmd.seq());
        assert!(acked(&mut s, AckResult::Accepted, cmd.seq()));
        assert_eq!(s.command_due(), None, "{command:?}");
    }
}

#[test]
fn a_stop_refused_for_its_session_keeps_repeating_while_the_hello_goes_again() {
    let mut s = greeted();
    let cmd = stop(&mut s);
    assert!(!acked(&mut s, AckResult::WrongSession, cmd.seq()));
    assert!(s.command_due().is_some());
    assert!(s.hello_due().is_some());
    assert_eq!(
        s.command_retry(Instant::now()).unwrap().unwrap().seq(),
        cmd.seq()
    );
}

#[test]
fn a_stale_stop_is_issued_again_under_a_newer_number() {
    let mut s = greeted();
    let cmd = stop(&mut s);
    assert!(!acked(&mut s, AckResult::Stale, cmd.seq()));
    assert!(s.command_due().unwrap() <= Instant::now());
    let again = s.command_retry(Instant::now()).unwrap().unwrap();
    assert_eq!(again.seq(), cmd.seq().wrapping_add(1));
    // The old number's answers no longer end it; the new one's does.
    assert!(!acked(&mut s, AckResult::Accepted, cmd.seq()));
    assert!(acked(&mut s, AckResult::Accepted, again.seq()));
    assert_eq!(s.command_due(), None);
}

#[test]
fn a_command_given_during_an_unanswered_stop_waits_for_its_answer() {
    let mut s = greeted();
    let cmd = stop(&mut s);
    assert!(
        s.command(HeadCommand::Resume, Instant::now())
            .unwrap()
            .is_none(),
        "a resume does not overtake the stop"
    );
    // Meanwhile the stop is what repeats.
    assert_eq!(
        s.command_retry(Instant::now()).unwrap().unwrap().seq(),
        cmd.seq()
    );
    assert!(acked(&mut s, AckResult::Accepted, cmd.seq()));
    // Then the resume goes, due at once, under the next number.
    assert!(s.command_due().unwrap() <= Instant::now());
    let resume = s.command_retry(Instant::now()).unwrap().unwrap();
    assert_eq!(resume.seq(), cmd.seq().wrapping_add(1));
    assert!(s.command_due().is_some(), "the resume is repeated in turn");
}

#[test]
fn a_hello_refused_as_older_takes_the_next_session_and_says_hello_again() {
    let mut s = Session::new(SessionParams::default(), &stream(100.0), 0);
    s.connected(Instant::now()).unwrap();
    let cmd = stop(&mut s);
    // The device keeps a newer session than ours: its Hello carries that one.
    let mut kept = device_hello(3);
    kept.session = s.session_id().wrapping_add(1000);
    s.accept(&from_device(Body::Hello(kept)));
    assert_eq!(s.session_id(), kept.session.wrapping_add(1));
    assert!(
        s.hello_due().unwrap() <= Instant::now(),
        "Hello again at once"
    );
    // The stop goes again under the new session.
    let again = s.command_retry(Instant::now()).unwrap().unwrap();
    assert_ne!(again.seq(), cmd.seq());
    assert!(!acked(&mut s, AckResult::Accepted, cmd.seq()));
    assert!(acked(&mut s, AckResult::Accepted, again.seq()));
    // Once the device answers with ours, another session's Hello changes nothing.
    let mut ours = device_hello(3);
    ours.session = s.session_id();
    s.accept(&from_device(Body::Hello(ours)));
    let id = s.session_id();
    s.accept(&from_device(Body::Hello(kept)));
    assert_eq!(s.session_id(), id);
}

#[test]
fn resume_names_the_stop_the_device_last_reported() {
    let mut s = greeted();
    let stop = stop(&mut s);
    let mut a = ack(AckResult::Accepted, stop.seq(), s.session_id());
    if let Body::CommandAck(ack) = &mut a.body {
        ack.stop_id = 0x0BAD_5707;
    }
    s.accept(&a);
    let resume = s
        .command(HeadCommand::Resume, Instant::now())
        .unwrap()
        .expect("nothing pending: sent at once");
    let m = Message::decode(resume.as_bytes()).expect("decodes");
    let Body::Command(c) = m.body else {
        panic!("a command: {m:?}");
    };
    assert_eq!(
        c.kind,
        CommandKind::Resume {
            stop_id: 0x0BAD_5707
        }
    );
}

#[test]
fn a_hello_refused_as_older_takes_the_adopted_session_plus_one() {
    let mut s = Session::new(SessionParams::default(), &stream(100.0), 0);
    s.connected(Instant::now()).unwrap();
    let ours = s.session_id();
    let mut newer = device_hello(3);
    newer.session = ours.wrapping_add(1000);
    let before = Instant::now();
    s.accept(&from_device(Body::Hello(newer)));
    assert_eq!(s.session_id(), ours.wrapping_add(1001));
    let due = s.hello_due().expect("a Hello is due");
    assert!(due <= Instant::now() && due >= before, "due at once");
    // An adopted session older than ours (our Hello not yet taken) changes nothing.
    let mut older = device_hello(3);
    older.session = s.session_id().wrapping_sub(5);
    s.accept(&from_device(Body::Hello(older)));
    assert_eq!(s.session_id(), ours.wrapping_add(1001));
}
