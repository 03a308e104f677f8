//! Any bytes into the signing verifier: never panics, and whatever it accepts is a message
//! signed with its key that it then refuses as a replay. The other half of the inputs is made
//! into a consistent message (body_len, CRC) and signed with the verifier's key at a timestamp
//! taken from the input, so the accepting path is reached: the signed frame must be accepted
//! once, and the same frame with one byte changed (position and bits from the input) must be
//! rejected.
#![no_main]

use fapstream_protocol::message::{MAX_MESSAGE_LEN, MAX_SIGNED_MESSAGE_LEN, crc32c};
use fapstream_protocol::signing::{self, AuthError, SigningKey, SigningPolicy, Verifier};
use libfuzzer_sys::fuzz_target;

fn verifier(key: &SigningKey) -> Verifier<2> {
    let policy = SigningPolicy::OPTIONAL.require(0x20);
    let mut v = Verifier::new(policy);
    v.add_key(key.clone(), 0).expect("room");
    v
}

fuzz_target!(|data: &[u8]| {
    let key = SigningKey::new(1, &[0x3c; 32]);
    let mut v = verifier(&key);
    if let Ok(ok) = v.verify(data) {
        assert!(data.starts_with(ok.message));
        if ok.signature.is_some() {
            assert_eq!(v.verify(data), Err(AuthError::Replayed));
        }
    }
    let _ = signing::split(data);

    // The signed path: bytes 0..8 a timestamp and a mutation, the rest the message.
    if data.len() < 8 + 16 || data.len() > 8 + MAX_MESSAGE_LEN {
        return;
    }
    let ts = u64::from_le_bytes(data[..8].try_into().expect("8 bytes")) & signing::TIMESTAMP_MAX;
    let mut m = data[8..].to_vec();
    let n = m.len();
    m[2] &= !fapstream_protocol::message::flags::SIGNED;
    m[10..12].copy_from_slice(&((n - 16) as u16).to_le_bytes());
    let crc = crc32c(&m[..n - 4]);
    m[n - 4..].copy_from_slice(&crc.to_le_bytes());
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let Ok(len) = signing::sign(&m, &key, ts, &mut out) else {
        assert_eq!(ts, 0, "a consistent message signs at any timestamp but 0");
        return;
    };
    let signed = &mut out[..len];
    let mut fresh = verifier(&key);
    let ok = fresh.verify(signed).expect("a signed message verifies");
    assert_eq!(ok.message.len(), n);
    assert_eq!(ok.signature.map(|s| s.timestamp), Some(ts));
    let at = usize::from(u16::from_le_bytes([data[6], data[7]])) % len;
    let flip = data[5] | 1;
    signed[at] ^= flip;
    let mut again = verifier(&key);
    assert!(
        again.verify(signed).is_err(),
        "byte {at} ^ {flip:#04x} accepted"
    );
});
