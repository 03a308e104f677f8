//! A bare-metal style user of fapstream-protocol: no std, no allocator, its own panic
//! handler. It only has to link.
#![no_std]

use core::panic::PanicInfo;

use fapstream_protocol::can::CanKind;
use fapstream_protocol::{
    Body, CanFrame, MAX_MESSAGE_LEN, Message, Reassembler, SerialReceiver, serial,
};

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

static mut RX: SerialReceiver = SerialReceiver::new();

/// Feeds serial bytes; returns the number of FapFrames decoded.
#[unsafe(no_mangle)]
pub extern "C" fn fap_feed_serial(data: *const u8, len: usize) -> u32 {
    if data.is_null() {
        return 0;
    }
    // SAFETY: the caller passes a valid buffer of `len` bytes.
    let bytes = unsafe { core::slice::from_raw_parts(data, len) };
    // SAFETY: single-threaded firmware-style use of one receiver.
    let rx = unsafe { &mut *core::ptr::addr_of_mut!(RX) };
    let mut frames = 0;
    let mut rest = bytes;
    while !rest.is_empty() {
        let (used, got) = rx.feed(rest);
        if let Some(Ok(Message {
            body: Body::FapFrame(_),
            ..
        })) = got
        {
            frames += 1;
        }
        rest = &rest[used..];
    }
    frames
}

/// Decodes one datagram and re-frames it for serial; returns the framed length or 0.
#[unsafe(no_mangle)]
pub extern "C" fn fap_reframe(data: *const u8, len: usize, out: *mut u8, cap: usize) -> usize {
    if data.is_null() || out.is_null() {
        return 0;
    }
    // SAFETY: valid buffers from the caller.
    let (bytes, out) = unsafe {
        (
            core::slice::from_raw_parts(data, len),
            core::slice::from_raw_parts_mut(out, cap),
        )
    };
    match Message::decode(bytes) {
        Ok(m) => serial::encode_frame(&m, out).unwrap_or(0),
        Err(_) => 0,
    }
}

/// Pushes one CAN FD frame into a reassembler kept by the caller (opaque, zeroed storage
/// is not valid: this entry point builds a fresh one each call and only checks linking).
#[unsafe(no_mangle)]
pub extern "C" fn fap_can_single(id: u32, data: *const u8, len: usize) -> i32 {
    if data.is_null() {
        return -1;
    }
    // SAFETY: valid buffer from the caller.
    let bytes = unsafe { core::slice::from_raw_parts(data, len) };
    let mut rx = Reassembler::<2>::new(CanKind::Fd);
    let Some(frame) = CanFrame::new(id, bytes) else {
        return -1;
    };
    match rx.push(&frame) {
        Some(Ok(m)) => (m.encoded_len() <= MAX_MESSAGE_LEN) as i32,
        Some(Err(_)) => -1,
        None => 0,
    }
}
