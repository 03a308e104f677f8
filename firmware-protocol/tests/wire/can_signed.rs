//! Signed messages over CAN (`PROTOCOL.md` §7, §10): the segmenter takes a message with its
//! 13-byte signature trailer, the reassembler gives back exactly those bytes, and they still
//! verify; the segmenter refuses a frame whose lengths do not add up, signed or not.

use fapstream_protocol::Error;
use fapstream_protocol::can::{CanFrame, CanKind, Reassembler, Segmenter, default_priority};
use fapstream_protocol::message::{MAX_SIGNED_MESSAGE_LEN, Message, SIGNATURE_LEN};
use fapstream_protocol::samples;
use fapstream_protocol::signing::{
    AuthError, SigningKey, SigningPolicy, Verifier, sign, timestamp_from_unix_us,
};

const SECRET: [u8; 32] = [0xC4; 32];
/// 2026-12-01 00:00:00 UTC in signature units.
const T0: u64 = timestamp_from_unix_us(1_796_083_200 * 1_000_000);

fn key() -> SigningKey {
    SigningKey::new(7, &SECRET)
}

fn signed(m: &Message, ts: u64) -> Vec<u8> {
    let mut plain = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut plain).expect("sample encodes");
    let mut out = vec![0u8; n + SIGNATURE_LEN];
    let total = sign(&plain[..n], &key(), ts, &mut out).expect("signs");
    out.truncate(total);
    out
}

fn verifier() -> Verifier<2> {
    let mut v = Verifier::new(SigningPolicy::REQUIRED);
    v.add_key(key(), 0).expect("room for one key");
    v
}

/// Pushes `frames` into a fresh reassembler; the bytes of the one message they complete.
fn reassemble(kind: CanKind, frames: &[CanFrame]) -> Result<Vec<u8>, Error> {
    let mut rx = Reassembler::<4>::new(kind);
    let mut done = None;
    for (i, f) in frames.iter().enumerate() {
        if let Some(r) = rx.push(f, i as u64) {
            assert!(done.is_none(), "{kind:?}: two results from one transfer");
            done = Some(r.map(|_| rx.last_message_bytes().to_vec()));
        }
    }
    done.expect("the last frame ends the transfer")
}

fn frames(bytes: &[u8], priority: u8, kind: CanKind) -> Vec<CanFrame> {
    Segmenter::new(bytes, priority, 5, kind)
        .expect("a signed message segments")
        .collect()
}

/// Every sample message and the largest FAP frame, signed, crosses classic and FD CAN byte
/// for byte and verifies at the far end.
#[test]
fn every_signed_sample_crosses_can_and_verifies() {
    let mut all = samples::messages().to_vec();
    all.push((
        "fap_frame_largest",
        samples::fap_message(samples::full_frame(), true, 9),
    ));
    for kind in [CanKind::Classic, CanKind::Fd] {
        let mut v = verifier();
        for (i, (name, m)) in all.iter().enumerate() {
            let bytes = signed(m, T0 + i as u64);
            let fs = frames(&bytes, default_priority(&m.body), kind);
            let seg = Segmenter::new(&bytes, 0, 0, kind).expect("segments");
            assert_eq!(seg.frame_count(), fs.len(), "{kind:?} {name}");
            assert_eq!(fs.len(), kind.frame_count(bytes.len()), "{kind:?} {name}");
            let got = reassemble(kind, &fs).unwrap_or_else(|e| panic!("{kind:?} {name}: {e:?}"));
            assert_eq!(got, bytes, "{kind:?} {name}");
            let ok = v
                .verify(&got)
                .unwrap_or_else(|e| panic!("{kind:?} {name}: {e:?}"));
            assert_eq!(ok.signature.map(|s| s.key_id), Some(7), "{kind:?} {name}");
            assert_eq!(Message::decode(&got).as_ref(), Ok(m), "{kind:?} {name}");
        }
        assert_eq!(v.counters().accepted_signed, all.len() as u32, "{kind:?}");
    }
}

/// The largest signed message is the longest transfer the protocol has; it fits.
#[test]
fn the_largest_signed_message_fits_a_transfer() {
    let mut values = fapstream_protocol::FapValues::default();
    for fap in 3..=68 {
        values.set(fap, i32::MIN);
    }
    values.mask.set(1, true);
    values.mask.set(2, true);
    let bytes = signed(&samples::fap_message(values, true, 3), T0);
    assert_eq!(bytes.len(), MAX_SIGNED_MESSAGE_LEN);
    for kind in [CanKind::Classic, CanKind::Fd] {
        let got = reassemble(kind, &frames(&bytes, 3, kind)).expect("reassembles");
        assert_eq!(got, bytes, "{kind:?}");
        verifier().verify(&got).expect("verifies");
    }
}

/// The CAN framing checks the CRC, which does not cover the tag: a tag altered on the bus
/// still reassembles, and only the verifier catches it.
#[test]
fn a_tag_altered_on_the_bus_reassembles_and_fails_verification() {
    let m = samples::command(
        fapstream_protocol::message::CommandKind::Resume {
            stop_id: samples::STOP_ID,
        },
        4,
    );
    let bytes = signed(&m, T0);
    for kind in [CanKind::Classic, CanKind::Fd] {
        let mut fs = frames(&bytes, 0, kind);
        // The last tag byte: which frame carries it, and where.
        let at = bytes.len() - 1;
        let per = kind.payload_per_frame();
        fs[at / per].data_mut()[at % per] ^= 0x01;
        let got = reassemble(kind, &fs).expect("the CRC still holds");
        assert_eq!(got.len(), bytes.len(), "{kind:?}");
        assert_eq!(got[..at], bytes[..at], "{kind:?}");
        assert_eq!(got[at], bytes[at] ^ 0x01, "{kind:?}");
        assert_eq!(verifier().verify(&got).err(), Some(AuthError::BadTag));
    }
}

/// The segmenter takes a message or a message plus exactly one trailer, nothing else.
#[test]
fn the_segmenter_refuses_inconsistent_lengths() {
    let m = samples::command(fapstream_protocol::message::CommandKind::EmergencyStop, 2);
    let bytes = signed(&m, T0);
    let err = |b: &[u8]| Segmenter::new(b, 0, 0, CanKind::Classic).err();
    let mut extra = bytes.clone();
    extra.push(0);
    assert_eq!(
        err(&extra),
        Some(Error::BadLength),
        "a byte after the trailer"
    );
    assert_eq!(
        err(&bytes[..bytes.len() - 1]),
        Some(Error::Truncated),
        "a short trailer"
    );
    // The trailer without the signed flag: an unsigned message with 13 stray bytes.
    let mut unflagged = bytes.clone();
    unflagged[2] &= !fapstream_protocol::message::flags::SIGNED;
    assert_eq!(
        err(&unflagged),
        Some(Error::BadLength),
        "trailer, flag clear"
    );
    assert_eq!(err(&bytes[..5]), Some(Error::Truncated), "a bare fragment");
    assert_eq!(err(&[]), Some(Error::Truncated), "nothing");
    assert!(err(&bytes).is_none());
}
