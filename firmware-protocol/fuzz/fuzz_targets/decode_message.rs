//! Any bytes as a message (the UDP datagram): never panics; whatever decodes re-encodes
//! to a message that decodes to the same value.
#![no_main]

use fapstream_protocol::{MAX_MESSAGE_LEN, Message};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = Message::decode(data) {
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        let n = m.encode(&mut buf).expect("a decoded message re-encodes");
        assert_eq!(Message::decode(&buf[..n]).as_ref(), Ok(&m));
    }
});
