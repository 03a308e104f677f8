//! Signed messages over CAN (`vectors/can-signed.txt`, `PROTOCOL.md` §7 and §10 S5): the
//! signed messages of `signing.txt`'s `sign` lines segmented for classic CAN and CAN FD at
//! their default priority, host node 0. Generated here (`FAPSTREAM_REGEN_VECTORS=1` or a
//! missing file), otherwise compared with the file byte for byte; then every transfer of the
//! file is reassembled, compared with its `signed=` bytes and verified with its key.
//!
//! Line format: `<classic|fd> <name>[<i>] id=<8 hex digits> data=<hex bytes>`.

use std::fmt::Write as _;

use fapstream_protocol::can::{CanFrame, CanKind, Reassembler, Segmenter, default_priority};
use fapstream_protocol::message::Message;
use fapstream_protocol::signing::{KEY_LEN, SigningKey, SigningPolicy, Verifier};

use super::common::{Line, check_or_write, hex};

/// One `sign` line of `signing.txt`: name, key, key id, the signed bytes.
struct Signed {
    name: String,
    key: [u8; KEY_LEN],
    key_id: u8,
    identity: u64,
    bytes: Vec<u8>,
}

/// The `sign` lines of `vectors/signing.txt` (checked against the encoders by `signatures`).
fn signed_messages() -> Vec<Signed> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/vectors/signing.txt");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {path}: {e}"));
    text.lines()
        .filter(|l| l.starts_with("sign "))
        .map(|l| {
            let line = Line::parse(l);
            Signed {
                name: line.name().to_owned(),
                key: line.bytes("key").try_into().expect("a 32-byte key"),
                key_id: line.num("key_id"),
                identity: u64::from_str_radix(line.get("identity"), 16).expect("hex identity"),
                bytes: line.bytes("signed"),
            }
        })
        .collect()
}

fn framing_name(kind: CanKind) -> &'static str {
    match kind {
        CanKind::Classic => "classic",
        CanKind::Fd => "fd",
    }
}

fn vectors_file() -> String {
    let mut out = String::from(
        "# fapstream-protocol v1 signed messages over CAN (PROTOCOL.md §7, §10 S5): the `signed`\n\
         # messages of signing.txt's sign lines, segmented at their default priority for host\n\
         # node 0 like any other message (the transfer is header, body, CRC, then the 13-byte\n\
         # trailer, then zero padding on CAN FD). Reassembled, each is exactly its signed\n\
         # bytes and verifies with its key and identity. Format: framing name[i] id=<hex> data=<hex bytes>.\n",
    );
    let signed = signed_messages();
    assert!(!signed.is_empty(), "signing.txt has sign lines");
    for kind in [CanKind::Classic, CanKind::Fd] {
        for s in &signed {
            let m = Message::decode(&s.bytes).expect("a signed vector decodes");
            let seg = Segmenter::new(&s.bytes, default_priority(&m.body), 0, kind)
                .unwrap_or_else(|e| panic!("{}: segment: {e:?}", s.name));
            for (i, f) in seg.enumerate() {
                writeln!(
                    out,
                    "{} {}[{i}] id={:08x} data={}",
                    framing_name(kind),
                    s.name,
                    f.id,
                    hex(f.data(), " ")
                )
                .expect("write");
            }
        }
    }
    out
}

#[test]
fn can_signed_vectors() {
    let text = check_or_write("can-signed.txt", &vectors_file());
    let signed = signed_messages();
    for kind in [CanKind::Classic, CanKind::Fd] {
        let mut rx = Reassembler::<4>::new(kind);
        let mut got = Vec::new();
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            let (framing, rest) = line.split_once(' ').expect("framing");
            if framing != framing_name(kind) {
                continue;
            }
            let (_, rest) = rest.split_once(" id=").expect("id");
            let (id, data) = rest.split_once(" data=").expect("data");
            let id = u32::from_str_radix(id, 16).expect("hex id");
            let f = CanFrame::new(id, &super::common::unhex(data)).expect("<= 64 bytes");
            if let Some(r) = rx.push(&f, 0) {
                r.unwrap_or_else(|e| panic!("{kind:?}: {line}: {e:?}"));
                got.push(rx.last_message_bytes().to_vec());
            }
        }
        assert_eq!(
            got.len(),
            signed.len(),
            "{kind:?}: one transfer per message"
        );
        for (bytes, s) in got.iter().zip(&signed) {
            assert_eq!(bytes, &s.bytes, "{kind:?} {}", s.name);
            let mut v = Verifier::<1>::new(SigningPolicy::REQUIRED);
            v.add_key(SigningKey::new(s.key_id, &s.key).bound(s.identity), 0)
                .expect("one key");
            v.verify(bytes)
                .unwrap_or_else(|e| panic!("{kind:?} {}: {e:?}", s.name));
        }
    }
}
