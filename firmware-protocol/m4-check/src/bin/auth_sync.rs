//! Signing, time sync and playout on a Cortex-M4F (`thumbv7em-none-eabihf`) with the
//! undefined-symbol panic handler of `image.rs`: the image links only if no panic path
//! survives in `signing` (HMAC-SHA256 included), `time_sync`, `playout` and the `Device`
//! that runs them (a signing key, a 100 ms playout delay with 24 held messages, the clock
//! exchange). Every entry point a device uses is driven with inputs the optimiser cannot see
//! through. It is never run.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use fapstream_protocol::FapValues;
use fapstream_protocol::device::{Device, DeviceInfo};
use fapstream_protocol::message::{MAX_MESSAGE_LEN, MAX_SIGNED_MESSAGE_LEN};
use fapstream_protocol::playout::{PlayoutBuffer, PlayoutConfig, Pushed};
use fapstream_protocol::signing::{self, MemoryFloor, Signer, SigningKey, SigningPolicy, Verifier};
use fapstream_protocol::time_sync::{TimeSync, TimeSyncConfig, TimeSyncReply, TimeSyncRequest};

#[path = "../image.rs"]
mod image;

#[entry]
fn main() -> ! {
    let secret: [u8; 32] = black_box([0x5a; 32]);
    let mut verifier: Verifier<2> = Verifier::new(SigningPolicy::OPTIONAL.require(0x20));
    black_box(
        verifier
            .add_key(SigningKey::new(black_box(1), &secret), black_box(0))
            .is_ok(),
    );
    let mut signer = Signer::new(SigningKey::new(black_box(2), &secret), black_box(0));
    let mut sync: TimeSync<16> = TimeSync::new(TimeSyncConfig::default());
    let mut playout: PlayoutBuffer<FapValues, 24> = PlayoutBuffer::new(PlayoutConfig::default());
    // A device with six servos, a key and a playout delay.
    let info = DeviceInfo::new(black_box(1));
    let config = black_box(PlayoutConfig::default());
    let Ok(mut device) = Device::<6, 24>::with_playout(image::six_servo_head(), info, config)
    else {
        image::stay()
    };
    black_box(
        device
            .add_key(SigningKey::new(black_box(1), &secret), black_box(0))
            .is_ok(),
    );
    let mut floor = black_box(MemoryFloor::default());
    black_box(device.load_floor(&mut floor).ok());
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    loop {
        let now: u64 = black_box(0);
        let len: usize = black_box(MAX_MESSAGE_LEN);
        black_box(&mut buf);
        // Receive: verify a frame, split it.
        let accepted = match verifier.verify(black_box(&buf[..])) {
            Ok(v) => v.message.len(),
            Err(_) => 0,
        };
        black_box(accepted);
        black_box(signing::split(black_box(&buf[..])).is_ok());
        black_box(verifier.high_water());
        black_box(verifier.counters());
        // Send: sign a message in place and by copy.
        black_box(signer.sign_in_place(&mut buf, len, now).ok());
        let message = buf.get(..len).unwrap_or(&[]);
        black_box(signer.sign(black_box(message), &mut out, now).ok());
        // Time sync: request, reply, map.
        let request = sync.request(now);
        black_box(request.encode_body(&mut out).ok());
        black_box(TimeSyncRequest::decode_body(black_box(&buf[..8])).ok());
        if let Ok(reply) = TimeSyncReply::decode_body(black_box(&buf[..16])) {
            black_box(sync.on_reply(&reply, now).ok());
            black_box(reply.encode_body(&mut out).ok());
        }
        let map = sync.clock_map(now);
        if let Some(m) = map {
            black_box(m.host_to_device(black_box(5), now));
            black_box(m.device_to_host(now));
        }
        // Playout: hold a frame, release what is due.
        let (seq, ts) = black_box((0u16, 0u32));
        let frame: FapValues = black_box(FapValues::default());
        if let Pushed::Overflow { forced, .. } = playout.push(seq, ts, frame, now, map.as_ref()) {
            black_box(forced);
        }
        while let Some(r) = playout.pop_due(now) {
            black_box(r);
        }
        black_box(playout.next_due());
        if black_box(false) {
            black_box(playout.clear());
        }
        // The device: a (signed) message in, held or applied, answered; what is due released.
        // Its answers are signed (Device::encode) and its replay floor persisted (P4).
        if let Ok(handled) = device.receive(black_box(buf.get(..len).unwrap_or(&[])), now) {
            if let Some(body) = handled.reply() {
                let m = device.message(body, now);
                black_box(device.encode(&m, &mut out).ok());
            }
        }
        while let Some(m) = device.poll(now) {
            black_box(device.encode(&m, &mut out).ok());
        }
        black_box(device.persist_floor(&mut floor).ok());
        black_box(device.playout_counters());
        black_box(device.next_playout_due());
        black_box(device.head().positions().sum::<f32>());
    }
}
