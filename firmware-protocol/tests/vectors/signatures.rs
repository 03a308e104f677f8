//! Signed-message vectors (`vectors/signing.txt`, `PROTOCOL.md` §10): generated here when
//! `FAPSTREAM_REGEN_VECTORS=1` is set or the file is missing, otherwise regenerated in memory
//! and compared with the file byte for byte; then every line of the file is checked on its own
//! (sign lines re-signed and verified, accept and reject lines run through a fresh verifier).
//!
//! Line format, all hex without spaces:
//! `sign <name> key=<32 bytes> key_id=<n> identity=<u64 hex> timestamp=<n> message=<unsigned>
//! signed=<signed>`, `accept|reject <name> key=<32 bytes> key_id=<n> identity=<u64 hex>
//! floor=<n> policy=required|optional frame=<bytes> [error=<AuthError>]`.

use std::fmt::Write as _;

use fapstream_protocol::Error;
use fapstream_protocol::message::flags::SIGNED;
use fapstream_protocol::message::{Message, SIGNATURE_LEN};
use fapstream_protocol::signing::{
    self, AuthError, KEY_LEN, MAX_TIMESTAMP_JUMP, SigningKey, SigningPolicy, Verifier,
    timestamp_from_unix_us,
};

use super::common::{Line, check_or_write, encode, reseal, sample};

/// 2026-06-01 00:00:00 UTC in signature units.
const T0: u64 = timestamp_from_unix_us(1_780_272_000 * 1_000_000);
/// The device identity (`unique_id`) every vector is signed for.
const DEVICE: u64 = 0x5a17_0000_0000_0001;
/// Another device of the same key group.
const OTHER_DEVICE: u64 = 0x5a17_0000_0000_0002;

fn key_a() -> [u8; KEY_LEN] {
    core::array::from_fn(|i| i as u8)
}

fn key_b() -> [u8; KEY_LEN] {
    core::array::from_fn(|i| (i as u8).wrapping_mul(7).wrapping_add(3))
}

/// Bytes as the signing file writes them: hex without spaces.
fn hex(bytes: &[u8]) -> String {
    super::common::hex(bytes, "")
}

/// The encoded sample message called `name`.
fn message(name: &str) -> Vec<u8> {
    encode(&sample(name))
}

fn signed(message: &[u8], key: &[u8; KEY_LEN], id: u8, ts: u64) -> Vec<u8> {
    signed_for(message, key, id, ts, DEVICE)
}

fn signed_for(message: &[u8], key: &[u8; KEY_LEN], id: u8, ts: u64, identity: u64) -> Vec<u8> {
    let mut out = vec![0u8; message.len() + SIGNATURE_LEN];
    let key = SigningKey::new(id, key).bound(identity);
    let n = signing::sign(message, &key, ts, &mut out).expect("sign");
    out.truncate(n);
    out
}

/// A vector line for a receiver: kind, name, receiver state, frame, expected error.
type Case<'a> = (
    &'static str,
    &'static str,
    Receiver<'a>,
    Vec<u8>,
    Option<AuthError>,
);

struct Receiver<'a> {
    key: [u8; KEY_LEN],
    key_id: u8,
    floor: u64,
    policy: &'a str,
}

fn receiver_line(
    kind: &str,
    name: &str,
    r: &Receiver,
    frame: &[u8],
    error: Option<AuthError>,
) -> String {
    let mut s = format!(
        "{kind} {name} key={} key_id={} identity={DEVICE:016x} floor={} policy={} frame={}",
        hex(&r.key),
        r.key_id,
        r.floor,
        r.policy,
        hex(frame)
    );
    if let Some(e) = error {
        write!(s, " error={e:?}").expect("write");
    }
    s
}

fn vectors_file() -> String {
    let mut out = String::from(
        "# fapstream-protocol v1 signed messages (PROTOCOL.md §10). Hex without spaces.\n\
         # Trailer after the CRC: key_id(1) timestamp(6, LE, 10 us units since 2015-01-01 UTC)\n\
         # tag(6) = HMAC-SHA256(key, identity ‖ everything before the tag)[0..6], identity = the\n\
         # device's unique_id as 8 bytes LE (not sent; `identity` below, in hex); header flag\n\
         # 0x04 = signed, and the CRC is recomputed over the header with that flag set.\n\
         # sign: the unsigned message and its signed form.\n\
         # accept/reject: a receiver holding the one key `key` under `key_id` for device\n\
         # `identity`, whose last accepted timestamp is `floor`, with policy `required` (every\n\
         # type must be signed) or `optional`, must accept `frame` / reject it with `error`.\n\
         # A timestamp more than 3 years (9467280000000 units) above a nonzero floor is\n\
         # rejected as TooFarAhead.\n",
    );
    let a = key_a();
    let b = key_b();
    let signs: [(&str, &str, &[u8; KEY_LEN], u8, u64); 4] = [
        ("command_resume", "command_resume", &a, 1, T0),
        (
            "command_emergency_stop",
            "command_emergency_stop",
            &a,
            1,
            T0 + 1,
        ),
        ("fap_frame_smile", "fap_frame_smile", &b, 2, T0 + 100_000),
        (
            "heartbeat_max_timestamp",
            "heartbeat",
            &b,
            255,
            signing::TIMESTAMP_MAX,
        ),
    ];
    for (name, sample, key, id, ts) in signs {
        let m = message(sample);
        writeln!(
            out,
            "# {sample} signed with key {} id {id} at timestamp {ts}",
            if key == &a {
                "A (00 01 .. 1f)"
            } else {
                "B (i * 7 + 3)"
            }
        )
        .expect("write");
        writeln!(
            out,
            "sign {name} key={} key_id={id} identity={DEVICE:016x} timestamp={ts} message={} signed={}",
            hex(key),
            hex(&m),
            hex(&signed(&m, key, id, ts))
        )
        .expect("write");
    }

    let required = |floor| Receiver {
        key: a,
        key_id: 1,
        floor,
        policy: "required",
    };
    let resume = message("command_resume");
    let estop = message("command_emergency_stop");
    let good = signed(&resume, &a, 1, T0);
    let n = resume.len();
    let mut tag = good.clone();
    *tag.last_mut().expect("tag") ^= 0x01;
    let mut stamp = good.clone();
    stamp[n + 1] ^= 0x01;
    // An e-stop rewritten into a resume, CRC fixed: only the tag catches it.
    let mut forged = signed(&estop, &a, 1, T0 + 1);
    forged[12] = 3;
    reseal(&mut forged);
    let mut body_flip = good.clone();
    body_flip[12] ^= 0x01;
    let mut cleared = good.clone();
    cleared[2] &= !SIGNED;
    reseal(&mut cleared);
    let mut longer = good.clone();
    longer.push(0);
    let accept = |name, r, frame| ("accept", name, r, frame, None);
    let reject = |name, r, frame, error| ("reject", name, r, frame, Some(error));
    let cases: Vec<Case> = vec![
        accept("signed", required(T0 - 1), good.clone()),
        accept(
            "unsigned_when_optional",
            Receiver {
                policy: "optional",
                ..required(0)
            },
            resume.clone(),
        ),
        reject("replayed", required(T0), good.clone(), AuthError::Replayed),
        reject(
            "older_timestamp",
            required(T0 + 1000),
            good.clone(),
            AuthError::Replayed,
        ),
        reject(
            "unsigned_when_required",
            required(0),
            resume.clone(),
            AuthError::Unsigned,
        ),
        reject(
            "unknown_key_id",
            required(0),
            signed(&resume, &a, 9, T0),
            AuthError::UnknownKey(9),
        ),
        reject(
            "wrong_key",
            required(0),
            signed(&resume, &b, 1, T0),
            AuthError::BadTag,
        ),
        reject(
            "signed_for_another_device_of_the_group",
            required(0),
            signed_for(&resume, &a, 1, T0, OTHER_DEVICE),
            AuthError::BadTag,
        ),
        accept(
            "jump_at_the_limit",
            required(T0 - MAX_TIMESTAMP_JUMP),
            good.clone(),
        ),
        reject(
            "too_far_ahead",
            required(T0 - MAX_TIMESTAMP_JUMP - 1),
            good.clone(),
            AuthError::TooFarAhead,
        ),
        reject("tag_bit_flipped", required(0), tag, AuthError::BadTag),
        reject("timestamp_altered", required(0), stamp, AuthError::BadTag),
        reject(
            "estop_rewritten_to_resume_crc_fixed",
            required(0),
            forged,
            AuthError::BadTag,
        ),
        reject(
            "body_bit_flipped",
            required(0),
            body_flip,
            AuthError::Message(Error::BadCrc),
        ),
        reject(
            "signed_flag_cleared",
            required(0),
            cleared,
            AuthError::Message(Error::BadLength),
        ),
        reject(
            "trailer_truncated",
            required(0),
            good[..good.len() - 1].to_vec(),
            AuthError::Message(Error::Truncated),
        ),
        reject(
            "byte_after_trailer",
            required(0),
            longer,
            AuthError::Message(Error::BadLength),
        ),
    ];
    for (kind, name, r, frame, error) in cases {
        writeln!(out, "{}", receiver_line(kind, name, &r, &frame, error)).expect("write");
    }
    out
}

#[test]
fn signing_vectors() {
    let text = check_or_write("signing.txt", &vectors_file());
    let (mut signs, mut accepts, mut rejects) = (0, 0, 0);
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let l = Line::parse(line);
        let name = l.name();
        let key: [u8; KEY_LEN] = l.bytes("key").try_into().expect("32-byte key");
        let id: u8 = l.num("key_id");
        let identity = u64::from_str_radix(l.get("identity"), 16).expect("hex identity");
        match l.kind {
            "sign" => {
                let ts: u64 = l.num("timestamp");
                let m = l.bytes("message");
                let want = l.bytes("signed");
                assert_eq!(signed(&m, &key, id, ts), want, "{name}");
                let mut v: Verifier<1> = Verifier::new(SigningPolicy::REQUIRED);
                v.add_key(SigningKey::new(id, &key).bound(identity), 0)
                    .expect("room");
                let ok = v.verify(&want).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!(ok.message.len(), m.len(), "{name}");
                // The signed message differs from the plain one only in the flag and the CRC.
                assert_eq!(ok.message[2], m[2] | SIGNED, "{name}");
                assert_eq!(ok.message[3..m.len() - 4], m[3..m.len() - 4], "{name}");
                assert!(Message::decode(&m).is_ok(), "{name}");
                signs += 1;
            }
            kind @ ("accept" | "reject") => {
                let floor: u64 = l.num("floor");
                let policy = match l.get("policy") {
                    "required" => SigningPolicy::REQUIRED,
                    "optional" => SigningPolicy::OPTIONAL,
                    p => panic!("policy {p}"),
                };
                let mut v: Verifier<1> = Verifier::new(policy);
                v.add_key(SigningKey::new(id, &key).bound(identity), floor)
                    .expect("room");
                let frame = l.bytes("frame");
                let got = v.verify(&frame);
                if kind == "accept" {
                    assert!(got.is_ok(), "{name}: {got:?}");
                    assert_eq!(l.opt("error"), None, "{name}: accept line with an error");
                    accepts += 1;
                } else {
                    let err = got.expect_err(name);
                    assert_eq!(format!("{err:?}"), l.get("error"), "{name}");
                    rejects += 1;
                }
            }
            k => panic!("line kind {k}"),
        }
    }
    assert_eq!((signs, accepts, rejects), (4, 3, 14));
}
