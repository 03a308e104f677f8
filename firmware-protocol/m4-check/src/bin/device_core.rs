//! The device core alone on a Cortex-M4F (`thumbv7em-none-eabihf`), with a panic handler
//! that calls a symbol that does not exist: the image links only if no panic path (bounds
//! check, overflow, unwrap) survives optimisation for this 32-bit target, as the host's
//! `nopanic-check` shows for x86-64. Every entry point of `device::Head` (more than the
//! firmware loop of `firmware.rs` calls) is driven with inputs the optimiser cannot see
//! through. It is never run.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use fapstream_protocol::FapValues;
use fapstream_protocol::device::{DeviceCommand, Motion, follow};

#[path = "../image.rs"]
mod image;

#[entry]
fn main() -> ! {
    let mut head = image::six_servo_head();
    let limits = image::limits();
    let mut out = [0.0f32; 6];
    loop {
        let now: u64 = black_box(0);
        let (seq, ts) = black_box((0u16, 0u32));
        let frame: FapValues = black_box(FapValues::default());
        black_box(head.apply(seq, ts, &frame, now));
        let targets: [f32; 6] = black_box([0.0; 6]);
        let first: usize = black_box(0);
        black_box(head.apply_targets(seq, ts, first, &targets, now));
        black_box(head.tick(now));
        let command = match black_box(0u8) {
            0 => DeviceCommand::GoNeutral,
            1 => DeviceCommand::EmergencyStop,
            2 => DeviceCommand::Resume,
            _ => DeviceCommand::SetWatchdogTimeout { ms: black_box(250) },
        };
        black_box(head.command(command, now));
        let (i, p, hz): (usize, f32, u32) = black_box((0, 1500.0, 60));
        head.seed_position(i, p);
        head.set_frame_rate_hz(hz);
        head.note_crc_error();
        black_box(head.write_positions(&mut out));
        black_box(head.status());
        black_box(head.held_fap(i));
        head.reset_sequence();
        let (position, velocity, target, dt) = black_box((1500.0, 0.0, 1600.0, 0.001));
        black_box(follow(Motion { position, velocity }, target, limits, dt));
        black_box(&out);
    }
}
