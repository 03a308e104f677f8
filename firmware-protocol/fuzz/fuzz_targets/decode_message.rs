//! Any bytes as a message (the UDP datagram): never panics; whatever decodes re-encodes
//! to a message that decodes to the same value. Half of the inputs get a consistent
//! `body_len` and a correct CRC first, so the body decoders behind the CRC are reached.
#![no_main]

use fapstream_protocol::message::{MAX_MESSAGE_LEN, Message, crc32c};
use libfuzzer_sys::fuzz_target;

fn check(bytes: &[u8]) {
    if let Ok(m) = Message::decode(bytes) {
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        let n = m.encode(&mut buf).expect("a decoded message re-encodes");
        assert_eq!(Message::decode(&buf[..n]).as_ref(), Ok(&m));
    }
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= 16 && data.len() <= MAX_MESSAGE_LEN && data[0] & 0x80 == 0 {
        let mut b = data.to_vec();
        let n = b.len();
        b[10..12].copy_from_slice(&((n - 16) as u16).to_le_bytes());
        let crc = crc32c(&b[..n - 4]);
        b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        check(&b);
    }
});
