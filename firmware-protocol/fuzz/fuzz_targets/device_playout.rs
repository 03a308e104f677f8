//! Any bytes into a device with a playout delay (`Device<4, 16>`, `PROTOCOL.md` §11.2), from
//! two sources (§13.4), with time advancing by input-chosen steps: never panics, the head's
//! positions stay inside their travel, the buffer never holds more than its capacity and
//! holds nothing while the head is stopped or parked, and whatever is answered or sent
//! encodes. Inputs get a consistent `body_len` and a correct CRC half of the time, so the
//! device logic behind the decoders is reached.
#![no_main]

use fapstream_protocol::device::{
    ChannelConfig, Device, DeviceInfo, FapTerms, Head, HeadConfig, Mode, SlewLimits, Source,
    TravelRange,
};
use fapstream_protocol::message::{MAX_SIGNED_MESSAGE_LEN, crc32c};
use fapstream_protocol::playout::PlayoutConfig;
use libfuzzer_sys::fuzz_target;

const HELD: usize = 16;

fn device(delay_ms: u8) -> Option<Device<4, HELD>> {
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
    let config = PlayoutConfig {
        delay_us: (u32::from(delay_ms) + 1) * 1_000,
        ..Default::default()
    };
    Device::<4, HELD>::with_playout(head, DeviceInfo::new(3), config).ok()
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
        if mode & 1 == 1 && b.len() >= 16 && b.len() <= MAX_SIGNED_MESSAGE_LEN - 13 {
            let n = b.len();
            b[10..12].copy_from_slice(&((n - 16) as u16).to_le_bytes());
            b[2] &= !0x04;
            let crc = crc32c(&b[..n - 4]);
            b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        }
        now += u64::from(step & 0x7F) * 1_000;
        let source = Source::CanNode(step >> 7);
        if let Ok(h) = d.receive_from(&b, source, now) {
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
        assert!(d.playout_held() <= HELD);
        if matches!(d.head().mode(), Mode::EmergencyStop | Mode::Parked) {
            assert_eq!(d.playout_held(), 0, "nothing held may reach a stopped head");
        }
        for c in d.head().channels() {
            assert!((1000.0..=2000.0).contains(&c.position()));
        }
    }
});
