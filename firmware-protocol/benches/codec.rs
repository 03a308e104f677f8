//! Encode and decode of a full FapFrame (all 66 low-level FAPs, `samples::full_frame`),
//! framed for serial (CRC-32C + COBS + delimiter) and as a bare message (UDP form).
//! Target: at most 200 ns each. Run: `cargo bench -p fapstream-protocol --bench codec`
//! (add `--features fast-crc` for the host's CRC tables).

#[path = "common/cpu.rs"]
mod cpu;

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use fapstream_protocol::message::{Body, FapFrame, MAX_MESSAGE_LEN, Message};
use fapstream_protocol::samples;
use fapstream_protocol::serial::SerialReceiver;
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};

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

/// The per-call CPU time of the four operations (robust on a loaded machine).
fn cpu_time_report() {
    let msg = samples::fap_message(samples::full_frame(), true, 4242);
    let mut framed = [0u8; MAX_FRAME_LEN];
    let framed_len = encode_frame(&msg, &mut framed).expect("frame");
    let mut plain = [0u8; MAX_MESSAGE_LEN];
    let plain_len = msg.encode(&mut plain).expect("encode");
    let n = 2_000_000;
    let mut out = [0u8; MAX_FRAME_LEN];
    let (e, unit) = cpu::per_call(n, || {
        black_box(encode_frame(black_box(&msg), black_box(&mut out)).ok());
    });
    let mut rx = SerialReceiver::new();
    let (d, _) = cpu::per_call(n, || {
        black_box(rx.feed(black_box(&framed[..framed_len])).1.is_some());
    });
    let (em, _) = cpu::per_call(n, || {
        black_box(black_box(&msg).encode(black_box(&mut out)).ok());
    });
    let (dm, _) = cpu::per_call(n, || {
        black_box(Message::decode(black_box(&plain[..plain_len])).is_ok());
    });
    // The FapFrame body alone (mask and bit-packed values; the bit packer is internal).
    let Body::FapFrame(frame) = &msg.body else {
        unreachable!("the sample is a FapFrame")
    };
    let mut packed = [0u8; 300];
    let packed_len = frame.encode_body(&mut packed).expect("room");
    let (p, _) = cpu::per_call(n, || {
        black_box(black_box(frame).encode_body(black_box(&mut packed)).ok());
    });
    let (c, _) = cpu::per_call(n, || {
        black_box(fapstream_protocol::message::crc32c(black_box(
            &plain[..plain_len - 4],
        )));
    });
    let (k, _) = cpu::per_call(n, || {
        black_box(
            fapstream_protocol::serial::cobs::encode(
                black_box(&plain[..plain_len]),
                black_box(&mut out),
            )
            .ok(),
        );
    });
    let (u, _) = cpu::per_call(n, || {
        black_box(FapFrame::decode_body(black_box(&packed[..packed_len]), true).ok());
    });
    let mut sd = fapstream_protocol::serial::cobs::StreamDecoder::<MAX_MESSAGE_LEN>::new();
    let (sdn, _) = cpu::per_call(n, || {
        black_box(sd.feed(black_box(&framed[..framed_len])).1.is_some());
    });
    eprintln!(
        "parts: FapFrame body encode {p:.0} ns, body decode {u:.0} ns, crc32c {c:.0} ns, cobs encode {k:.0} ns, \
         cobs stream decode {sdn:.0} ns"
    );
    eprintln!(
        "{unit} time per call, full frame: encode serial {e:.0} ns, decode serial {d:.0} ns, \
         encode message {em:.0} ns, decode message {dm:.0} ns (target <= 200 ns)"
    );
}

criterion_group!(benches, codec);

fn main() {
    cpu_time_report();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
