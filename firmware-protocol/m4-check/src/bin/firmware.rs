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
use core::panic::PanicInfo;
use core::ptr::addr_of;

use cortex_m_rt::entry;
use fapstream_protocol::can::{CanFrame, CanKind, Reassembler};
use fapstream_protocol::device::{
    ChannelConfig, FapTerms, Head, HeadConfig, SlewLimits, TravelRange, handle, telemetry_message,
};
use fapstream_protocol::message::Header;
use fapstream_protocol::serial::{self, MAX_FRAME_LEN, SerialReceiver};

unsafe extern "C" {
    /// Deliberately undefined: referencing it fails the link.
    fn a_panic_path_survived() -> !;
}

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    // SAFETY: never called in a linked image; that is what the link proves.
    unsafe { a_panic_path_survived() }
}

/// This head's id on the bus.
const HEAD_ID: u8 = 1;

/// What the UART's DMA has received since the last loop.
static mut UART_RX: [u8; 512] = [0; 512];
/// The CAN controller's receive mailbox: identifier, length and payload.
static mut CAN_RX: (u32, usize, [u8; 64]) = (0, 0, [0; 64]);

#[entry]
fn main() -> ! {
    // Six servos (jaw, lip corners, cheeks, head pitch), in microseconds of pulse width.
    let range = TravelRange {
        min: 1000.0,
        neutral: 1500.0,
        max: 2000.0,
    };
    let limits = SlewLimits {
        max_velocity: 2000.0,
        max_acceleration: 20_000.0,
    };
    let channels = black_box([3, 53, 54, 39, 40, 49])
        .map(|fap| ChannelConfig::new(FapTerms::one(fap), range, limits).with_gain(0.5));
    let Ok(mut head) = Head::<6>::new(&channels, HeadConfig::default()) else {
        // A calibration the core refuses: real firmware would report it and stay put.
        loop {
            core::hint::spin_loop();
        }
    };
    let mut uart = SerialReceiver::new();
    let mut can = Reassembler::<2>::new(CanKind::Fd);
    let mut tx = [0u8; MAX_FRAME_LEN];
    let mut pwm = [0.0f32; 6];
    let mut now_us: u64 = 0;
    let mut seq: u16 = 0;
    loop {
        now_us = black_box(now_us.wrapping_add(1000));

        // SAFETY: single-threaded: nothing else touches the buffers while the loop runs.
        let received: &[u8] = black_box(unsafe { &*addr_of!(UART_RX) });
        let mut rest = received;
        while !rest.is_empty() {
            let (used, got) = uart.feed(rest);
            if let Some(Ok(msg)) = got {
                black_box(handle(&mut head, HEAD_ID, &msg, now_us));
            }
            rest = rest.get(used..).unwrap_or(&[]);
        }

        // SAFETY: as above.
        let (id, len, data) = black_box(unsafe { &*addr_of!(CAN_RX) });
        if let Some(frame) = data.get(..*len).and_then(|d| CanFrame::new(*id, d))
            && let Some(Ok(msg)) = can.push(&frame)
        {
            black_box(handle(&mut head, HEAD_ID, &msg, now_us));
        }

        black_box(head.tick(now_us));
        head.write_positions(&mut pwm);
        black_box(&pwm);

        seq = seq.wrapping_add(1);
        let header = Header {
            head_id: HEAD_ID,
            seq,
            timestamp_us: now_us as u32,
            from_device: true,
        };
        if let Ok(n) = serial::encode_frame(&telemetry_message(&head, header), &mut tx) {
            black_box(tx.get(..n));
        }
    }
}
