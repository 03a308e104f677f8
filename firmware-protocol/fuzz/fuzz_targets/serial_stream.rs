//! Any byte stream into the serial receiver, byte by byte and slice by slice: never panics,
//! both ways give the same results and the same counters.
#![no_main]

use fapstream_protocol::serial::SerialReceiver;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut a = SerialReceiver::new();
    let mut from_push = Vec::new();
    for &b in data {
        if let Some(r) = a.push(b) {
            from_push.push(r);
        }
    }
    let mut b = SerialReceiver::new();
    let mut from_feed = Vec::new();
    let mut rest = data;
    while !rest.is_empty() {
        let (used, got) = b.feed(rest);
        assert!(used > 0 && used <= rest.len());
        if let Some(r) = got {
            from_feed.push(r);
        }
        rest = &rest[used..];
    }
    assert_eq!(from_push, from_feed);
    assert_eq!(a.stats(), b.stats());
    assert!(a.stats().bytes_discarded as usize <= data.len());
});
