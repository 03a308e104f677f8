//! Any bytes as one COBS frame: never panics; what decodes re-encodes to bytes that
//! decode to the same data.
#![no_main]

use fapstream_protocol::serial::cobs;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut out = vec![0u8; data.len()];
    if let Ok(n) = cobs::decode(data, &mut out) {
        let mut enc = vec![0u8; cobs::max_encoded_len(n)];
        let m = cobs::encode(&out[..n], &mut enc).expect("room");
        assert!(!enc[..m].contains(&0));
        let mut back = vec![0u8; m];
        let k = cobs::decode(&enc[..m], &mut back).expect("canonical decodes");
        assert_eq!(&back[..k], &out[..n]);
    }
});
