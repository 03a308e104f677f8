//! The `.fba` decoder on arbitrary bytes (after a valid start code half of the time): must
//! never panic.
#![no_main]

use fapstream::fap::fba::decode_fba;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = decode_fba(data);
    let mut with_start = vec![0, 0, 1, 0xBA];
    with_start.extend_from_slice(data);
    let _ = decode_fba(&with_start);
});
