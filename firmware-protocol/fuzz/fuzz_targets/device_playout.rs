//! Any bytes into a device with a playout delay (`Device<4, 16>`, `PROTOCOL.md` §11.2), from
//! two sources (§13.4), with time advancing by input-chosen steps: never panics, the head's
//! positions stay inside their travel, the buffer never holds more than its capacity and
//! holds nothing while the head is stopped or parked, and whatever is answered or sent
//! encodes. Inputs get a consistent `body_len` and a correct CRC half of the time, so the
//! device logic behind the decoders is reached.
#![no_main]

mod common;

use fapstream_protocol::device::{Device, DeviceInfo, Mode, Source};
use fapstream_protocol::playout::PlayoutConfig;
use libfuzzer_sys::fuzz_target;

const HELD: usize = 16;

fn device(delay_ms: u8) -> Option<Device<4, HELD>> {
    let config = PlayoutConfig {
        delay_us: (u32::from(delay_ms) + 1) * 1_000,
        ..Default::default()
    };
    Device::<4, HELD>::with_playout(common::head(), DeviceInfo::new(3), config).ok()
}

fuzz_target!(|data: &[u8]| {
    let Some((&[mode, delay_ms], rest)) = data.split_first_chunk::<2>() else {
        return;
    };
    let Some(mut d) = device(delay_ms) else {
        return;
    };
    let mut now = 0u64;
    // Several messages per input, separated by 0xFE; each chunk's first byte picks the
    // source and how far time moves before it arrives.
    for chunk in rest.split(|&b| b == 0xFE) {
        let Some((&step, msg)) = chunk.split_first() else {
            continue;
        };
        let mut b = msg.to_vec();
        if mode & 1 == 1 {
            common::make_consistent(&mut b, 0);
        }
        now += u64::from(step & 0x7F) * 1_000;
        let source = Source::CanNode(step >> 7);
        let handled = d.receive_from(&b, source, now);
        common::answers_encode(&mut d, handled, now);
        assert!(d.playout_held() <= HELD);
        if matches!(d.head().mode(), Mode::EmergencyStop | Mode::Parked) {
            assert_eq!(d.playout_held(), 0, "nothing held may reach a stopped head");
        }
        common::assert_in_travel(d.head());
    }
});
