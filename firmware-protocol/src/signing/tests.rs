extern crate std;
use std::format;

use super::*;
use crate::message::{
    Body, Command, CommandKind, Header, Heartbeat, MAX_SIGNED_MESSAGE_LEN, Message, MessageType,
};
use proptest::prelude::*;

const SECRET: [u8; KEY_LEN] = [0x42; KEY_LEN];

fn encoded(body: Body, seq: u16) -> ([u8; MAX_SIGNED_MESSAGE_LEN], usize) {
    let m = Message::new(
        Header {
            head_id: 3,
            seq,
            timestamp_us: 123_456_789,
            from_device: false,
        },
        body,
    );
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("encode");
    (buf, n)
}

fn resume(seq: u16) -> ([u8; MAX_SIGNED_MESSAGE_LEN], usize) {
    encoded(
        Body::Command(Command::new(CommandKind::Resume { stop_id: 1 }, 1)),
        seq,
    )
}

fn signed_resume(key: &SigningKey, seq: u16, ts: u64) -> ([u8; MAX_SIGNED_MESSAGE_LEN], usize) {
    let (mut buf, n) = resume(seq);
    let total = sign_in_place(&mut buf, n, key, ts).expect("sign");
    (buf, total)
}

fn verifier(policy: SigningPolicy) -> Verifier<2> {
    let mut v = Verifier::new(policy);
    v.add_key(SigningKey::new(1, &SECRET), 0).expect("room");
    v
}

#[test]
fn hmac_matches_rfc_4231_with_a_zero_padded_key() {
    // RFC 4231 test case 2 ("Jefe"), whose 4-byte key HMAC zero-pads like ours.
    let mut secret = [0u8; KEY_LEN];
    secret[..4].copy_from_slice(b"Jefe");
    let key = SigningKey::new(0, &secret);
    let text = b"what do ya want for nothing?";
    let full = key.mac.clone().chain_update(text).finalize().into_bytes();
    assert_eq!(full[..6], [0x5b, 0xdc, 0xc1, 0x46, 0xbf, 0x60]);
    // The tag is that HMAC over the identity (8 bytes LE) and then the message (S3).
    for identity in [0u64, 0x5a17_0000_0000_0001] {
        let bound = key.bound(identity);
        let want = key
            .mac
            .clone()
            .chain_update(identity.to_le_bytes())
            .chain_update(text)
            .finalize()
            .into_bytes();
        assert_eq!(bound.tag(text)[..], want[..6]);
    }
    assert_ne!(key.tag(text), key.bound(1).tag(text));
}

#[test]
fn layout_of_a_signed_message() {
    let key = SigningKey::new(7, &SECRET);
    let (plain, n) = resume(8);
    let (signed, total) = signed_resume(&key, 8, 0x0102_0304_0506);
    assert_eq!(total, n + SIGNATURE_LEN);
    assert_eq!(signed[2], plain[2] | SIGNED);
    assert_eq!(signed[3..n - 4], plain[3..n - 4]);
    let crc = crc32c(&signed[..n - 4]);
    assert_eq!(signed[n - 4..n], crc.to_le_bytes());
    assert_eq!(signed[n], 7);
    assert_eq!(signed[n + 1..n + 7], [6, 5, 4, 3, 2, 1]);
    assert_eq!(signed[n + 7..total], key.tag(&signed[..n + 7]));
    let (message, sig) = split(&signed[..total]).expect("split");
    assert_eq!(message, &signed[..n]);
    assert_eq!(
        sig,
        Some(Signature {
            key_id: 7,
            timestamp: 0x0102_0304_0506,
            tag: key.tag(&signed[..n + 7]),
        })
    );
}

#[test]
fn sign_and_sign_in_place_agree() {
    let key = SigningKey::new(1, &SECRET);
    let (plain, n) = resume(1);
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let a = sign(&plain[..n], &key, 99, &mut out).expect("sign");
    let (b, bn) = signed_resume(&key, 1, 99);
    assert_eq!(out[..a], b[..bn]);
}

#[test]
fn sign_rejects_bad_input() {
    let key = SigningKey::new(1, &SECRET);
    let (plain, n) = resume(1);
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    assert_eq!(
        sign(&plain[..n], &key, 0, &mut out),
        Err(Error::InvalidField("signature.timestamp"))
    );
    assert_eq!(
        sign(&plain[..n], &key, TIMESTAMP_MAX + 1, &mut out),
        Err(Error::InvalidField("signature.timestamp"))
    );
    assert_eq!(
        sign(&plain[..n], &key, 1, &mut out[..n + SIGNATURE_LEN - 1]),
        Err(Error::BufferTooSmall)
    );
    assert_eq!(
        sign(&plain[..n - 1], &key, 1, &mut out),
        Err(Error::Truncated)
    );
    let (signed, total) = signed_resume(&key, 1, 5);
    assert_eq!(
        sign_in_place(&mut signed.clone(), total - SIGNATURE_LEN, &key, 6),
        Err(Error::UnsupportedFlags(SIGNED))
    );
    let mut small = plain;
    assert_eq!(
        sign_in_place(&mut small[..n + 3], n, &key, 6),
        Err(Error::BufferTooSmall)
    );
    assert_eq!(small, plain, "unchanged on error");
}

#[test]
fn round_trip_and_replay() {
    let key = SigningKey::new(1, &SECRET);
    let mut v = verifier(SigningPolicy::REQUIRED);
    let (f, n) = signed_resume(&key, 1, 1000);
    let ok = v.verify(&f[..n]).expect("accepted");
    assert_eq!(ok.message.len(), n - SIGNATURE_LEN);
    assert_eq!(ok.signature.map(|s| s.timestamp), Some(1000));
    assert_eq!(v.last_timestamp(1), Some(1000));
    assert_eq!(v.verify(&f[..n]), Err(AuthError::Replayed), "replay");
    let (older, on) = signed_resume(&key, 2, 999);
    assert_eq!(v.verify(&older[..on]), Err(AuthError::Replayed), "older");
    let (same, sn) = signed_resume(&key, 3, 1000);
    assert_eq!(v.verify(&same[..sn]), Err(AuthError::Replayed), "equal");
    let (newer, nn) = signed_resume(&key, 4, 1001);
    assert!(v.verify(&newer[..nn]).is_ok());
    let c = v.counters();
    assert_eq!((c.accepted_signed, c.replayed, c.rejected()), (2, 3, 3));
}

#[test]
fn unknown_key_and_wrong_key() {
    let mut v = verifier(SigningPolicy::REQUIRED);
    let (f, n) = signed_resume(&SigningKey::new(9, &SECRET), 1, 10);
    assert_eq!(v.verify(&f[..n]), Err(AuthError::UnknownKey(9)));
    let (g, m) = signed_resume(&SigningKey::new(1, &[7; KEY_LEN]), 1, 10);
    assert_eq!(v.verify(&g[..m]), Err(AuthError::BadTag));
    let c = v.counters();
    assert_eq!((c.unknown_key, c.bad_tag, c.accepted_signed), (1, 1, 0));
    assert_eq!(
        v.last_timestamp(1),
        Some(0),
        "a rejected frame moves nothing"
    );
}

#[test]
fn unsigned_per_policy() {
    let (plain, n) = resume(1);
    let mut required = verifier(SigningPolicy::REQUIRED);
    assert_eq!(required.verify(&plain[..n]), Err(AuthError::Unsigned));
    assert_eq!(required.counters().unsigned_rejected, 1);
    let mut optional = verifier(SigningPolicy::OPTIONAL);
    let ok = optional.verify(&plain[..n]).expect("accepted");
    assert_eq!(
        ok,
        Verified {
            message: &plain[..n],
            signature: None
        }
    );
    assert_eq!(optional.counters().accepted_unsigned, 1);
    // Commands only: a Heartbeat may be unsigned, a Command may not.
    let mut commands = verifier(SigningPolicy::OPTIONAL.require(MessageType::Command as u8));
    assert_eq!(commands.verify(&plain[..n]), Err(AuthError::Unsigned));
    let (hb, hn) = encoded(
        Body::Heartbeat(Heartbeat {
            state: 1,
            uptime_ms: 5,
        }),
        2,
    );
    assert!(commands.verify(&hb[..hn]).is_ok());
    let p = SigningPolicy::REQUIRED.allow_unsigned(0x01);
    assert!(!p.requires(0x01) && p.requires(0x20) && p.requires(0xFF));
}

#[test]
fn crc_and_length_errors_are_not_counted_as_auth_failures() {
    let key = SigningKey::new(1, &SECRET);
    let mut v = verifier(SigningPolicy::REQUIRED);
    let (mut f, n) = signed_resume(&key, 1, 10);
    assert_eq!(
        v.verify(&f[..n - 1]),
        Err(AuthError::Message(Error::Truncated))
    );
    assert_eq!(
        v.verify(&f[..n + 1]),
        Err(AuthError::Message(Error::BadLength))
    );
    f[12] ^= 1;
    assert_eq!(v.verify(&f[..n]), Err(AuthError::Message(Error::BadCrc)));
    assert_eq!(v.counters(), AuthCounters::default());
}

#[test]
fn floors_rotation_and_table() {
    let old = SigningKey::new(1, &SECRET);
    let new = SigningKey::new(2, &[9; KEY_LEN]);
    let mut v: Verifier<2> = Verifier::new(SigningPolicy::REQUIRED);
    v.add_key(old.clone(), 500).expect("room");
    let (f, n) = signed_resume(&old, 1, 500);
    assert_eq!(v.verify(&f[..n]), Err(AuthError::Replayed), "at the floor");
    v.add_key(new.clone(), 0).expect("room");
    assert_eq!(v.add_key(SigningKey::new(3, &SECRET), 0), Err(KeyTableFull));
    let (g, m) = signed_resume(&new, 2, 600);
    assert!(v.verify(&g[..m]).is_ok());
    assert_eq!(v.high_water(), 600);
    // Replacing key 2's secret keeps its replay window.
    v.add_key(SigningKey::new(2, &SECRET), 0).expect("replace");
    assert_eq!(v.last_timestamp(2), Some(600));
    assert!(v.remove_key(1));
    assert!(!v.remove_key(1));
    assert_eq!(v.key_count(), 1);
    let (h, hn) = signed_resume(&old, 3, 700);
    assert_eq!(v.verify(&h[..hn]), Err(AuthError::UnknownKey(1)));
}

#[test]
fn signer_timestamps_strictly_increase() {
    let mut s = Signer::new(SigningKey::new(1, &SECRET), 100);
    let mut v = verifier(SigningPolicy::REQUIRED);
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let mut last = 0;
    for (seq, now) in [(1u16, 50u64), (2, 50), (3, 200), (4, 200), (5, 150)] {
        let (plain, n) = resume(seq);
        let len = s.sign(&plain[..n], &mut out, now).expect("sign");
        let ts = split(&out[..len])
            .expect("split")
            .1
            .expect("signed")
            .timestamp;
        assert!(ts > last && ts >= now.min(ts));
        last = ts;
        assert!(v.verify(&out[..len]).is_ok(), "seq {seq}");
    }
    assert_eq!(s.last_timestamp(), 202);
    s.advance_past(10_000);
    assert_eq!(s.next_timestamp(0), Ok(10_001));
    let at_max = Signer::new(SigningKey::new(1, &SECRET), TIMESTAMP_MAX);
    assert_eq!(
        at_max.next_timestamp(0),
        Err(Error::InvalidField("signature.timestamp"))
    );
}

#[test]
fn unix_time_conversion() {
    assert_eq!(timestamp_from_unix_us(0), 0);
    assert_eq!(timestamp_from_unix_us(EPOCH_UNIX_SECONDS * 1_000_000), 0);
    assert_eq!(
        timestamp_from_unix_us(EPOCH_UNIX_SECONDS * 1_000_000 + 1_000_000),
        100_000
    );
    assert_eq!(timestamp_from_unix_us(u64::MAX), TIMESTAMP_MAX);
}

#[test]
fn debug_hides_the_secret() {
    let s = format!("{:?}", SigningKey::new(5, &SECRET));
    assert!(s.contains("id: 5") && !s.contains("66"), "{s}");
}

#[test]
fn split_rejects_every_short_or_long_frame() {
    let key = SigningKey::new(1, &SECRET);
    let (f, n) = signed_resume(&key, 1, 10);
    for len in 0..n {
        assert!(split(&f[..len]).is_err(), "{len}");
    }
    assert!(split(&f[..n]).is_ok());
    assert_eq!(split(&f[..n + 1]), Err(Error::BadLength));
}

fn full_frame_message() -> ([u8; MAX_SIGNED_MESSAGE_LEN], usize) {
    let m = crate::samples::fap_message(crate::samples::full_frame(), true, 4242);
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("encode");
    (buf, n)
}

proptest! {
    #[test]
    fn any_single_bit_flip_is_rejected(bit in 0usize..(135 + SIGNATURE_LEN) * 8) {
        let key = SigningKey::new(1, &SECRET);
        let (mut buf, n) = full_frame_message();
        let total = sign_in_place(&mut buf, n, &key, 77).expect("sign");
        prop_assume!(bit < total * 8);
        let mut v = verifier(SigningPolicy::REQUIRED);
        buf[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(v.verify(&buf[..total]).is_err());
        prop_assert_eq!(v.counters().accepted_signed, 0);
    }

    #[test]
    fn round_trip_any_key_and_timestamp(
        secret in any::<[u8; KEY_LEN]>(),
        id in any::<u8>(),
        ts in 1..=TIMESTAMP_MAX,
        seq in any::<u16>(),
    ) {
        let key = SigningKey::new(id, &secret);
        let mut v: Verifier<1> = Verifier::new(SigningPolicy::REQUIRED);
        v.add_key(key.clone(), 0).expect("room");
        let (f, n) = signed_resume(&key, seq, ts);
        let ok = v.verify(&f[..n]).expect("accepted");
        prop_assert_eq!(ok.signature.map(|s| (s.key_id, s.timestamp)), Some((id, ts)));
        prop_assert_eq!(v.verify(&f[..n]), Err(AuthError::Replayed));
    }

    #[test]
    fn verifier_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..340)) {
        let mut v = verifier(SigningPolicy::OPTIONAL);
        let _ = v.verify(&bytes);
        let _ = split(&bytes);
    }

    #[test]
    fn no_replayed_or_reordered_timestamp_is_ever_accepted(
        stamps in proptest::collection::vec(1u64..50, 1..40),
    ) {
        let key = SigningKey::new(1, &SECRET);
        let mut v = verifier(SigningPolicy::REQUIRED);
        let mut best = 0;
        for (i, ts) in stamps.iter().enumerate() {
            let (f, n) = signed_resume(&key, i as u16, *ts);
            let accepted = v.verify(&f[..n]).is_ok();
            prop_assert_eq!(accepted, *ts > best);
            best = best.max(*ts);
        }
    }
}
