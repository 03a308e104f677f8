//! Sender binding on CAN: the source is the node id of the frame's identifier (§7.1).

use fapstream_protocol::device::{ApplyOutcome, Handled, Mode, Source};
use fapstream_protocol::message::{AckResult, CommandKind, MAX_SIGNED_MESSAGE_LEN, Message};

use crate::rig::{FIRST_STOP, Rig, command, frame, hello};

const S: u32 = 0x7000_0001;

fn bytes(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("encodes");
    buf[..n].to_vec()
}

#[test]
fn another_can_node_reaches_only_the_emergency_stop() {
    let mut d = Rig::new().device;
    let host = Source::CanNode(1);
    let node = Source::CanNode(9);
    let r = |d: &mut fapstream_protocol::device::Device<4>, m: &Message, s, t| {
        d.receive_from(&bytes(m), s, t).expect("well formed")
    };
    r(&mut d, &hello(S), host, 1_000);
    assert_eq!(d.session_source(), Some(host));
    assert_eq!(
        r(&mut d, &frame(1, 100), host, 2_000),
        Handled::Frame(ApplyOutcome::Applied)
    );
    assert_eq!(r(&mut d, &frame(30_000, 9), node, 3_000), Handled::Foreign);
    let Handled::Command {
        ack, from_session, ..
    } = r(
        &mut d,
        &command(CommandKind::SetWatchdogTimeout { ms: 60_000 }, 1, S),
        node,
        4_000,
    )
    else {
        panic!("answered");
    };
    assert_eq!((ack.result, from_session), (AckResult::WrongSession, false));
    let Handled::Command {
        ack, from_session, ..
    } = r(
        &mut d,
        &command(CommandKind::EmergencyStop, 1, S),
        node,
        5_000,
    )
    else {
        panic!("answered");
    };
    assert_eq!(
        (ack.result, ack.stop_id, from_session),
        (AckResult::Accepted, FIRST_STOP + 1, false)
    );
    assert_eq!(d.head().mode(), Mode::EmergencyStop);
    // The node cannot release what it stopped, even naming it; the host can.
    let resume = command(
        CommandKind::Resume {
            stop_id: FIRST_STOP + 1,
        },
        2,
        S,
    );
    let Handled::Command { ack, .. } = r(&mut d, &resume, node, 6_000) else {
        panic!("answered");
    };
    assert_eq!(ack.result, AckResult::WrongSession);
    let Handled::Command { ack, .. } = r(&mut d, &resume, host, 7_000) else {
        panic!("answered");
    };
    assert_eq!(ack.result, AckResult::Accepted);
    assert_eq!(d.counters().foreign_source, 3);
    assert_eq!(d.head().counters().frames_received, 1);
}
