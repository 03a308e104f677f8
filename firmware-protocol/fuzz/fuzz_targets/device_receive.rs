//! Any bytes into a device (`Device::receive`, as a firmware does with each received
//! message), keyed or not: never panics, the head's positions stay inside their travel, and
//! whatever is answered encodes. Inputs get a consistent `body_len` and a correct CRC half
//! of the time, so the device logic behind the decoders is reached.
#![no_main]

use fapstream_protocol::device::{
    ChannelConfig, Device, DeviceInfo, FapTerms, Head, HeadConfig, SlewLimits, TravelRange,
};
use fapstream_protocol::message::{MAX_SIGNED_MESSAGE_LEN, crc32c};
use fapstream_protocol::signing::SigningKey;
use libfuzzer_sys::fuzz_target;

fn device(keyed: bool) -> Device<4> {
    let range = TravelRange {
        min: 1000.0,
        neutral: 1500.0,
        max: 2000.0,
    };
    let limits = SlewLimits {
        max_velocity: 2000.0,
        max_acceleration: 20_000.0,
    };
    let channels = [3u8, 48, 53, 54].map(|f| ChannelConfig::new(FapTerms::one(f), range, limits));
    let head = Head::new(&channels, HeadConfig::default()).expect("valid");
    let mut d = Device::new(head, DeviceInfo::new(3));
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
        if mode & 2 == 2 && b.len() >= 16 && b.len() <= MAX_SIGNED_MESSAGE_LEN - 13 {
            let n = b.len();
            b[10..12].copy_from_slice(&((n - 16) as u16).to_le_bytes());
            b[2] &= !0x04;
            let crc = crc32c(&b[..n - 4]);
            b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        }
        now += 7_000;
        if let Ok(h) = d.receive(&b, now) {
            if let Some(body) = h.reply() {
                let m = d.message(body, now);
                let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
                m.encode(&mut out).expect("an answer encodes");
            }
        }
        while let Some(m) = d.poll(now) {
            let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
            m.encode(&mut out).expect("what the device sends encodes");
        }
        for c in d.head().channels() {
            assert!((1000.0..=2000.0).contains(&c.position()));
        }
    }
});
