//! Property tests: no decoder panics on any input, random valid messages round-trip, and a
//! single flipped bit anywhere in a valid UDP datagram, serial frame or CAN transfer gives
//! an error, never a different valid message.
//!
//! Case counts are small for the debug CI build; `FAPSTREAM_SOAK=1` multiplies them by 100.

use fapstream_protocol::FapValues;
use fapstream_protocol::can::{CanFrame, Reassembler};
use fapstream_protocol::can::{CanKind, Segmenter};
use fapstream_protocol::message::CommandKind;
use fapstream_protocol::message::{
    Body, Command, FapFrame, FapFrameView, Header, MAX_MESSAGE_LEN, Message,
};
use fapstream_protocol::serial::SerialReceiver;
use fapstream_protocol::serial::cobs;
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};
use proptest::prelude::*;

#[path = "../common/fap_values.rs"]
mod fap_values;

fn cases(n: u32) -> ProptestConfig {
    let soak = std::env::var_os("FAPSTREAM_SOAK").is_some_and(|v| v == "1");
    ProptestConfig::with_cases(if soak { n * 100 } else { n })
}

fn arb_value() -> impl Strategy<Value = i32> {
    prop_oneof![
        4 => -63i32..=63,
        4 => -1000i32..=1000,
        2 => -60_000i32..=60_000,
        1 => any::<i32>(),
        1 => Just(0),
    ]
}

fn arb_values() -> impl Strategy<Value = FapValues> {
    fap_values::fap_values(arb_value())
}

fn arb_message() -> impl Strategy<Value = Message> {
    let header = (any::<u8>(), any::<u16>(), any::<u32>());
    let body = prop_oneof![
        4 => (arb_values(), any::<bool>()).prop_map(|(values, key_frame)| {
            Body::FapFrame(FapFrame { key_frame, values })
        }),
        1 => (0u32..4, any::<u32>(), any::<u32>()).prop_map(|(c, ms, session)| {
            let kind = match c {
                0 => CommandKind::GoNeutral,
                1 => CommandKind::EmergencyStop,
                2 => CommandKind::Resume { stop_id: ms },
                _ => CommandKind::SetWatchdogTimeout { ms },
            };
            Body::Command(Command::new(kind, session))
        }),
        1 => (any::<u8>(), proptest::collection::vec(-1.0e6f32..1.0e6, 1..=32)).prop_map(
            |(first, t)| {
                let n = t.len().min(256 - usize::from(first));
                Body::ChannelTargets(fapstream_protocol::message::ChannelTargets {
                    first_channel: first,
                    targets: t[..n.max(1)].iter().copied().collect(),
                })
            }
        ),
    ];
    (header, body).prop_filter_map("first channel overflow", |((head_id, seq, t), body)| {
        if let Body::ChannelTargets(ct) = &body
            && usize::from(ct.first_channel) + ct.targets.len() > 256
        {
            return None;
        }
        Some(Message::new(
            Header {
                head_id,
                seq,
                timestamp_us: t,
                from_device: false,
            },
            body,
        ))
    })
}

fn encode(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("valid message encodes");
    buf[..n].to_vec()
}

/// Every message a serial receiver produces from `bytes` followed by a delimiter.
fn serial_messages(bytes: &[u8]) -> Vec<Message> {
    let mut rx = SerialReceiver::new();
    let mut out = Vec::new();
    let mut stream = bytes.to_vec();
    stream.push(0);
    let mut rest = &stream[..];
    while !rest.is_empty() {
        let (used, got) = rx.feed(rest);
        if let Some(Ok(m)) = got {
            out.push(m);
        }
        rest = &rest[used..];
    }
    out
}

fn can_messages(frames: &[CanFrame], kind: CanKind) -> Vec<Message> {
    let mut rx = Reassembler::<4>::new(kind);
    frames
        .iter()
        .filter_map(|f| match rx.push(f, 0) {
            Some(Ok(m)) => Some(m),
            _ => None,
        })
        .collect()
}

proptest! {
    #![proptest_config(cases(256))]

    #[test]
    fn any_bytes_decode_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = Message::decode(&bytes);
        if let Ok(v) = FapFrameView::parse(&bytes) {
            let n = v.values().count();
            prop_assert_eq!(n, (v.mask().bits() >> 2).count_ones() as usize);
        }
        let mut out = [0u8; 512];
        let _ = cobs::decode(&bytes, &mut out);
        let mut rx = SerialReceiver::new();
        for &b in &bytes {
            let _ = rx.push(b);
        }
        let s = rx.stats();
        prop_assert!(s.bytes_discarded as usize <= bytes.len());
    }

    #[test]
    fn any_can_frames_reassemble_without_panic(
        frames in proptest::collection::vec((any::<u32>(), proptest::collection::vec(any::<u8>(), 0..=64)), 0..40),
        fd in any::<bool>(),
    ) {
        let kind = if fd { CanKind::Fd } else { CanKind::Classic };
        let mut rx = Reassembler::<4>::new(kind);
        for (id, data) in &frames {
            // Valid-looking identifiers half the time, so frames reach the transfer logic.
            let id = if id & 1 == 0 { id & 0x1FFF_FE00 } else { *id };
            if let Some(f) = CanFrame::new(id, data) {
                let _ = rx.push(&f, 0);
            }
        }
        prop_assert_eq!(rx.stats().frames as usize, frames.len());
    }

    #[test]
    fn random_messages_round_trip(m in arb_message()) {
        let bytes = encode(&m);
        prop_assert_eq!(Message::decode(&bytes), Ok(m.clone()));
        let mut framed = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&m, &mut framed).expect("frame");
        prop_assert_eq!(serial_messages(&framed[..n - 1]), vec![m.clone()]);
        for kind in [CanKind::Classic, CanKind::Fd] {
            let frames: Vec<_> = Segmenter::new(&bytes, 3, 0, kind).expect("seg").collect();
            prop_assert_eq!(can_messages(&frames, kind), vec![m.clone()]);
        }
    }
}

proptest! {
    #![proptest_config(cases(64))]

    #[test]
    fn single_bit_flip_udp_is_rejected(m in arb_message()) {
        let bytes = encode(&m);
        for bit in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            prop_assert!(Message::decode(&b).is_err(), "bit {} accepted", bit);
        }
    }

    #[test]
    fn single_bit_flip_serial_is_rejected(m in arb_message()) {
        let mut framed = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&m, &mut framed).expect("frame");
        for bit in 0..n * 8 {
            let mut b = framed[..n].to_vec();
            b[bit / 8] ^= 1 << (bit % 8);
            let got = serial_messages(&b);
            prop_assert!(got.is_empty(), "bit {} of {} gave {:?}", bit, n, got);
        }
    }

    #[test]
    fn single_bit_flip_can_is_rejected(m in arb_message(), fd in any::<bool>()) {
        let kind = if fd { CanKind::Fd } else { CanKind::Classic };
        let bytes = encode(&m);
        let frames: Vec<_> = Segmenter::new(&bytes, 3, 0, kind).expect("seg").collect();
        for i in 0..frames.len() {
            for bit in 0..frames[i].data().len() * 8 {
                let mut fs = frames.clone();
                fs[i].data_mut()[bit / 8] ^= 1 << (bit % 8);
                let got = can_messages(&fs, kind);
                prop_assert!(got.is_empty(), "frame {} bit {} gave {:?}", i, bit, got);
            }
            // Identifier bits below the priority: type, head id, direction, reserved.
            for bit in (0..2).chain(9..26) {
                let mut fs = frames.clone();
                fs[i].id ^= 1 << bit;
                prop_assert!(can_messages(&fs, kind).is_empty(), "frame {} id bit {}", i, bit);
            }
            // A different priority or host node is the same message (the identifier's CRC
            // is the CAN controller's job); it must never become a different one.
            for bit in (2..9).chain(26..29) {
                let mut fs = frames.clone();
                fs[i].id ^= 1 << bit;
                for got in can_messages(&fs, kind) {
                    prop_assert_eq!(&got, &m);
                }
            }
        }
    }
}
