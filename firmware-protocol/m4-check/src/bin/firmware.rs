//! A Cortex-M4F firmware image (`thumbv7em-none-eabihf`, with cortex-m-rt's vector table,
//! reset handler and linker script) whose main loop is what a head's firmware does: bytes
//! from a UART and frames from a CAN FD mailbox are decoded, applied to the device core, the
//! core is ticked, its positions go to the PWM outputs and telemetry goes back over the UART.
//!
//! The inputs come through `black_box`, so nothing is optimised away, and the panic handler
//! calls a symbol that does not exist: the image links only if no panic path (bounds check,
//! overflow, unwrap) survives optimisation anywhere in the device's side of the protocol for
//! this 32-bit target. `.ci/run` builds it and prints its flash and RAM use; it is never run.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::ptr::addr_of;

use cortex_m_rt::entry;
use fapstream_protocol::can::{CanFrame, CanKind, Reassembler};
use fapstream_protocol::device::{Device, DeviceInfo};
use fapstream_protocol::serial::{self, MAX_FRAME_LEN, SerialReceiver};

#[path = "../image.rs"]
mod image;

/// This head's id on the bus.
const HEAD_ID: u8 = 1;

/// What the UART's DMA has received since the last loop.
static mut UART_RX: [u8; 512] = [0; 512];
/// The CAN controller's receive mailbox: identifier, length and payload.
static mut CAN_RX: (u32, usize, [u8; 64]) = (0, 0, [0; 64]);

#[entry]
fn main() -> ! {
    // Six servos (jaw, lip corners, cheeks, head pitch), in microseconds of pulse width.
    let head = image::six_servo_head();
    let mut device = Device::new(head, DeviceInfo::new(HEAD_ID));
    let mut uart = SerialReceiver::new();
    let mut can = Reassembler::<4>::new(CanKind::Fd);
    let mut tx = [0u8; MAX_FRAME_LEN];
    let mut pwm = [0.0f32; 6];
    let mut now_us: u64 = 0;
    loop {
        now_us = black_box(now_us.wrapping_add(1000));

        // SAFETY: single-threaded: nothing else touches the buffers while the loop runs.
        let received: &[u8] = black_box(unsafe { &*addr_of!(UART_RX) });
        let mut rest = received;
        while !rest.is_empty() {
            let (used, got) = uart.feed(rest);
            match got {
                Some(Ok(msg)) => {
                    let handled = device.handle(&msg, now_us);
                    if let Some(body) = handled.reply() {
                        let reply = device.message(body, now_us);
                        if let Ok(n) = serial::encode_frame(&reply, &mut tx) {
                            black_box(tx.get(..n));
                        }
                    }
                }
                Some(Err(e)) => device.note_link_error(&e),
                None => {}
            }
            rest = rest.get(used..).unwrap_or(&[]);
        }

        // SAFETY: as above.
        let (id, len, data) = black_box(unsafe { &*addr_of!(CAN_RX) });
        if let Some(frame) = data.get(..*len).and_then(|d| CanFrame::new(*id, d)) {
            match can.push(&frame, now_us) {
                Some(Ok(msg)) => {
                    black_box(device.handle(&msg, now_us));
                }
                Some(Err(e)) => device.note_link_error(&e),
                None => {}
            }
        }

        // Heartbeat and Telemetry when due (the head is ticked to now on the way).
        while let Some(msg) = device.poll(now_us) {
            if let Ok(n) = serial::encode_frame(&msg, &mut tx) {
                black_box(tx.get(..n));
            }
        }
        device.head().write_positions(&mut pwm);
        black_box(&pwm);
    }
}
