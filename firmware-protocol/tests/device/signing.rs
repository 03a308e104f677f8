//! Signed operation end to end (`PROTOCOL.md` §10): a device with a key takes signed
//! commands and frames, rejects and counts unsigned, wrongly signed and replayed ones, and
//! answers an unauthenticated command with `Unauthenticated`.

use fapstream_protocol::device::{ApplyOutcome, Handled, Mode};
use fapstream_protocol::message::{AckResult, CommandKind, MAX_SIGNED_MESSAGE_LEN, Message};
use fapstream_protocol::samples;
use fapstream_protocol::signing::{SigningKey, sign};

use super::{device, frame, hello};

const SECRET: [u8; 32] = [0x5A; 32];

fn bytes(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("encodes");
    buf[..n].to_vec()
}

fn signed(m: &Message, key: &SigningKey, ts: u64) -> Vec<u8> {
    let plain = bytes(m);
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = sign(&plain, key, ts, &mut out).expect("signs");
    out[..n].to_vec()
}

#[test]
fn a_keyed_device_takes_only_signed_commands_and_frames() {
    let key = SigningKey::new(1, &SECRET);
    let mut d = device();
    d.add_key(SigningKey::new(1, &SECRET), 0)
        .expect("room for a key");
    assert!(d.requires_signing());
    let h = d.receive(&signed(&hello(samples::SESSION), &key, 10), 0);
    assert!(
        matches!(
            h,
            Ok(Handled::Hello {
                new_session: true,
                ..
            })
        ),
        "{h:?}"
    );
    // Signed frame and command: accepted.
    let f = d.receive(&signed(&frame(Some(300), false, 1), &key, 11), 1_000);
    assert_eq!(f, Ok(Handled::Frame(ApplyOutcome::Applied)));
    let stop = samples::command(CommandKind::EmergencyStop, 1);
    let Ok(Handled::Command { ack, .. }) = d.receive(&signed(&stop, &key, 12), 2_000) else {
        panic!("acknowledged");
    };
    assert_eq!(ack.result, AckResult::Accepted);
    // An unsigned Resume (anyone on the link) is refused, answered and counted.
    let resume = samples::command(
        CommandKind::Resume {
            stop_id: d.stop_id(),
        },
        2,
    );
    let Ok(Handled::Command { ack, .. }) = d.receive(&bytes(&resume), 3_000) else {
        panic!("acknowledged");
    };
    assert_eq!(ack.result, AckResult::Unauthenticated);
    assert_eq!(d.head().mode(), Mode::EmergencyStop);
    // So is the same Resume decoded elsewhere and handed in without its signature.
    assert!(matches!(
        d.handle(&resume, 3_500),
        Handled::Command { ack, .. } if ack.result == AckResult::Unauthenticated
    ));
    // A wrong key, and a replay of the signed stop's timestamp, are rejected too.
    let other = SigningKey::new(1, &[0x11; 32]);
    let r = d.receive(&signed(&resume, &other, 13), 4_000);
    assert!(
        matches!(r, Ok(Handled::Command { ack, .. }) if ack.result == AckResult::Unauthenticated)
    );
    let r = d.receive(&signed(&resume, &key, 12), 5_000);
    assert!(
        matches!(r, Ok(Handled::Command { ack, .. }) if ack.result == AckResult::Unauthenticated)
    );
    assert_eq!(d.head().mode(), Mode::EmergencyStop);
    // Unsigned frames neither.
    let f = d.receive(&bytes(&frame(Some(1), false, 2)), 6_000);
    assert!(matches!(f, Ok(Handled::Unauthenticated(_))), "{f:?}");
    assert_eq!(d.telemetry().counters.auth_rejected, 5);
    assert!(
        d.hello().capabilities & fapstream_protocol::message::capabilities::SIGNING_REQUIRED != 0
    );
    // A properly signed Resume releases the stop.
    let Ok(Handled::Command { ack, .. }) = d.receive(&signed(&resume, &key, 14), 7_000) else {
        panic!("acknowledged");
    };
    assert_eq!(
        (ack.result, ack.mode),
        (AckResult::Accepted, Mode::Following.as_u8())
    );
}

#[test]
fn without_a_key_unsigned_operation_is_the_default() {
    let mut d = device();
    assert!(!d.requires_signing());
    let f = d.receive(&bytes(&frame(Some(300), false, 1)), 1_000);
    assert_eq!(f, Ok(Handled::Frame(ApplyOutcome::Applied)));
    // A corrupted message is a link error, counted as a drop.
    let mut b = bytes(&frame(Some(300), false, 2));
    b[14] ^= 1;
    assert_eq!(d.receive(&b, 2_000), Err(fapstream_protocol::Error::BadCrc));
    assert_eq!(d.telemetry().counters.link_dropped, 1);
}
