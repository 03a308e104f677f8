//! Any bytes into a device (`Device::receive`, as a firmware does with each received
//! message), keyed or not: never panics, the head's positions stay inside their travel, and
//! whatever is answered encodes. Inputs get a consistent `body_len` and a correct CRC half
//! of the time, so the device logic behind the decoders is reached.
#![no_main]

mod common;

use fapstream_protocol::device::{Device, DeviceInfo};
use fapstream_protocol::signing::SigningKey;
use libfuzzer_sys::fuzz_target;

fn device(keyed: bool) -> Device<4> {
    let mut d = Device::new(common::head(), DeviceInfo::new(3));
    if keyed {
        d.add_key(SigningKey::new(1, &[7; 32]), 0).expect("room");
    }
    d
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut d = device(mode & 1 == 1);
    let mut now = 0u64;
    // Several messages per input, separated by 0xFF 0xFE.
    for chunk in rest.split(|&b| b == 0xFE) {
        let mut b = chunk.to_vec();
        if mode & 2 == 2 {
            common::make_consistent(&mut b, 0);
        }
        now += 7_000;
        let handled = d.receive(&b, now);
        common::answers_encode(&mut d, handled, now);
        common::assert_in_travel(d.head());
    }
});
