//! The session's command answers (PROTOCOL.md §5.5 "Host side"): an acknowledgement of the
//! pending command ends its retries whatever the result, one for another command or another
//! session does not, and WrongSession starts the Hello exchange again.

use std::time::Instant;

use fapstream::link::SessionParams;
use fapstream::link::session::{DeviceEvent, Session};
use fapstream::protocol::message::{AckResult, Body, CommandAck, Header, Message};
use fapstream::sink::DeviceCommand;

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
        .command(DeviceCommand::EmergencyStop, Instant::now())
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
    let cmd = s.command(DeviceCommand::Resume, Instant::now()).unwrap();
    let before = Instant::now();
    s.accept(&ack(AckResult::WrongSession, cmd.seq(), s.session_id()));
    assert_eq!(s.command_due(), None);
    let due = s.hello_due().expect("a Hello is due after WrongSession");
    assert!(due <= Instant::now() && due >= before, "due at once");
}
