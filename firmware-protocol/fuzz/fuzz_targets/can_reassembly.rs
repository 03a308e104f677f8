//! Any sequence of CAN frames (4 id bytes, 1 length byte, data) into classic and FD
//! reassemblers: never panics; every frame is counted.
#![no_main]

use fapstream_protocol::can::CanKind;
use fapstream_protocol::can::{CanFrame, Reassembler};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let kind = if data.first().is_some_and(|b| b & 1 == 1) {
        CanKind::Fd
    } else {
        CanKind::Classic
    };
    let mut rx = Reassembler::<4>::new(kind);
    let mut rest = data.get(1..).unwrap_or(&[]);
    let mut pushed = 0u32;
    while rest.len() >= 5 {
        let raw = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]);
        // Mostly well-formed identifiers, so the transfer logic is reached.
        let id = if raw & 0x8000_0000 == 0 {
            raw & 0x1FFF_FE00
        } else {
            raw
        };
        let len = usize::from(rest[4] % 65).min(rest.len() - 5);
        let frame = CanFrame::new(id, &rest[5..5 + len]).expect("<= 64 bytes");
        let _ = rx.push(&frame, 0);
        pushed += 1;
        rest = &rest[5 + len..];
    }
    assert_eq!(rx.stats().frames, pushed);
});
