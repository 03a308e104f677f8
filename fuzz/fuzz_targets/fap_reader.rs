//! The `.fap` reader (tolerant and strict) on arbitrary bytes: must never panic, and
//! whatever it recovers must write and read back to the same frames.
#![no_main]

use fapstream::fap::text::{Profile, WriteOptions, read_fap, read_fap_strict, write_fap};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = read_fap_strict(data);
    if let Ok(r) = read_fap(data) {
        let opts = WriteOptions {
            profile: Profile::Xface,
            ..WriteOptions::default()
        };
        let (bytes, _) = write_fap(&r.file, &opts);
        let back = read_fap(&bytes).expect("own output must read");
        let a: Vec<_> = r.file.values().collect();
        let b: Vec<_> = back.file.values().collect();
        assert_eq!(a, b, "write/read changed the frames");
    }
});
