//! Encode and decode of a full FapFrame (all 66 low-level FAPs, `samples::full_frame`),
//! framed for serial (CRC-32C + COBS + delimiter) and as a bare message (UDP form).
//! Target: at most 200 ns each. Run: `cargo bench -p fapstream-protocol --bench codec`
//! (add `--features fast-crc` for the host's CRC tables).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};
use fapstream_protocol::{MAX_MESSAGE_LEN, Message, SerialReceiver, samples};

fn codec(c: &mut Criterion) {
    let msg = samples::fap_message(samples::full_frame(), true, 4242);
    let mut framed = [0u8; MAX_FRAME_LEN];
    let framed_len = encode_frame(&msg, &mut framed).expect("frame");
    let mut plain = [0u8; MAX_MESSAGE_LEN];
    let plain_len = msg.encode(&mut plain).expect("encode");
    eprintln!("full frame: {plain_len} B message, {framed_len} B serial frame");

    c.bench_function("encode_full_frame_serial", |b| {
        let mut out = [0u8; MAX_FRAME_LEN];
        b.iter(|| encode_frame(black_box(&msg), black_box(&mut out)))
    });
    c.bench_function("decode_full_frame_serial", |b| {
        let mut rx = SerialReceiver::new();
        b.iter(|| {
            let (used, got) = rx.feed(black_box(&framed[..framed_len]));
            debug_assert_eq!(used, framed_len);
            got
        })
    });
    c.bench_function("encode_full_frame_message", |b| {
        let mut out = [0u8; MAX_MESSAGE_LEN];
        b.iter(|| black_box(&msg).encode(black_box(&mut out)))
    });
    c.bench_function("decode_full_frame_message", |b| {
        b.iter(|| Message::decode(black_box(&plain[..plain_len])))
    });
}

criterion_group!(benches, codec);
criterion_main!(benches);
