//! Link-time "no panic" and "no std" check of the device side: a no_std cdylib that calls
//! every public entry point of `fapstream_protocol::device` and the decoders a device uses
//! (serial receiver, message decoding, serial framing, CAN reassembly), whose
//! `#[panic_handler]` calls an undefined symbol. Linked with `--no-undefined`, the release
//! build fails if any panic path (bounds check, overflow, unwrap) survives optimisation, and
//! with E0152 (duplicate lang item `panic_impl`) if anything pulls std in. Run by `.ci/run`;
//! `m4-check` does the same on a Cortex-M4F.
#![no_std]
// C-ABI entry points that only have to link; their callers pass valid buffers.
#![allow(clippy::not_unsafe_ptr_arg_deref)]
use core::panic::PanicInfo;
use fapstream_protocol::FapValues;
use fapstream_protocol::can::{CanFrame, CanKind, Reassembler};
use fapstream_protocol::device::*;
use fapstream_protocol::message::{Body, MAX_MESSAGE_LEN, Message};
use fapstream_protocol::serial::{self, SerialReceiver};
unsafe extern "C" {
    fn a_panic_path_survived() -> !;
}
#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    unsafe { a_panic_path_survived() }
}
static mut HEAD: Option<Head<32>> = None;
#[unsafe(no_mangle)]
pub extern "C" fn dev_new(cal: *const ChannelConfig, n: usize) -> i32 {
    let cal = unsafe { core::slice::from_raw_parts(cal, n) };
    match Head::<32>::new(cal, HeadConfig::default()) {
        Ok(h) => {
            unsafe { *core::ptr::addr_of_mut!(HEAD) = Some(h) };
            0
        }
        Err(_) => -1,
    }
}
fn head() -> Option<&'static mut Head<32>> {
    unsafe { (*core::ptr::addr_of_mut!(HEAD)).as_mut() }
}
#[unsafe(no_mangle)]
pub extern "C" fn dev_apply(seq: u16, ts: u32, f: *const FapValues, now: u64) -> u8 {
    let f = unsafe { &*f };
    head()
        .map(|h| h.apply(seq, ts, f, now) as u8)
        .unwrap_or(255)
}
#[unsafe(no_mangle)]
pub extern "C" fn dev_targets(seq: u16, first: usize, t: *const f32, n: usize, now: u64) -> u8 {
    let t = unsafe { core::slice::from_raw_parts(t, n) };
    head()
        .map(|h| h.apply_targets(seq, 0, first, t, now) as u8)
        .unwrap_or(255)
}
#[unsafe(no_mangle)]
pub extern "C" fn dev_tick(now: u64) -> u8 {
    head().map(|h| h.tick(now) as u8).unwrap_or(255)
}
#[unsafe(no_mangle)]
pub extern "C" fn dev_cmd(c: u8, ms: u32, now: u64) -> u8 {
    let c = match c {
        0 => DeviceCommand::GoNeutral,
        1 => DeviceCommand::EmergencyStop,
        2 => DeviceCommand::Resume,
        _ => DeviceCommand::SetWatchdogTimeout { ms },
    };
    head().map(|h| h.command(c, now) as u8).unwrap_or(255)
}
#[unsafe(no_mangle)]
pub extern "C" fn dev_misc(i: usize, p: f32, out: *mut f32, n: usize, _seq: u16, hz: u32) -> u32 {
    let out = unsafe { core::slice::from_raw_parts_mut(out, n) };
    head()
        .map(|h| {
            h.seed_position(i, p);
            h.set_frame_rate_hz(hz);
            h.note_crc_error();
            h.reset_sequence();
            h.write_positions(out) as u32
                + h.status().watchdog_timeout_ms
                + h.held_fap(i).unwrap_or(0) as u32
        })
        .unwrap_or(0)
}
#[unsafe(no_mangle)]
pub extern "C" fn dev_follow(p: f32, v: f32, t: f32, vm: f32, am: f32, dt: f32) -> f32 {
    follow(
        Motion {
            position: p,
            velocity: v,
        },
        t,
        SlewLimits {
            max_velocity: vm,
            max_acceleration: am,
        },
        dt,
    )
    .position
}
static mut DEVICE: Option<Device<32>> = None;

/// Decodes one message and lets a `Device` handle it; encodes the answer and the next
/// message `poll` wants to send. Returns the bytes written to `out`.
#[unsafe(no_mangle)]
pub extern "C" fn dev_protocol(
    data: *const u8,
    len: usize,
    out: *mut u8,
    cap: usize,
    now: u64,
) -> usize {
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
    // SAFETY: single-threaded use.
    let slot = unsafe { &mut *core::ptr::addr_of_mut!(DEVICE) };
    if slot.is_none() {
        let Some(h) = head().cloned() else {
            return 0;
        };
        *slot = Some(Device::new(h, DeviceInfo::new(1)));
    }
    let Some(dev) = slot.as_mut() else {
        return 0;
    };
    let mut written = 0;
    match Message::decode(bytes) {
        Ok(m) => {
            let handled = dev.handle(&m, now);
            if let Some(body) = handled.reply() {
                let reply = dev.message(body, now);
                written += serial::encode_frame(&reply, out).unwrap_or(0);
            }
        }
        Err(e) => dev.note_link_error(&e),
    }
    while let Some(m) = dev.poll(now) {
        let rest = out.get_mut(written..).unwrap_or(&mut []);
        written += serial::encode_frame(&m, rest).unwrap_or(0);
    }
    written
}

static mut PLAYOUT_DEVICE: Option<Device<32, 8>> = None;

/// As [`dev_protocol`], for a device with a playout delay of `delay_us` (8 held messages):
/// stream messages are held and released by `poll`.
#[unsafe(no_mangle)]
pub extern "C" fn dev_playout(data: *const u8, len: usize, delay_us: u32, now: u64) -> u32 {
    if data.is_null() {
        return 0;
    }
    // SAFETY: a valid buffer from the caller.
    let bytes = unsafe { core::slice::from_raw_parts(data, len) };
    // SAFETY: single-threaded use.
    let slot = unsafe { &mut *core::ptr::addr_of_mut!(PLAYOUT_DEVICE) };
    if slot.is_none() {
        let Some(h) = head().cloned() else {
            return 0;
        };
        let config = fapstream_protocol::playout::PlayoutConfig::default();
        *slot = Device::with_playout(h, DeviceInfo::new(1), config).ok();
    }
    let Some(dev) = slot.as_mut() else {
        return 0;
    };
    let config = fapstream_protocol::playout::PlayoutConfig {
        delay_us,
        ..Default::default()
    };
    if dev.set_playout(config).is_err() {
        return 0;
    }
    let mut sent = 0;
    // A CAN node id as the source: the session binding's comparisons are linked in too.
    let source = fapstream_protocol::device::Source::CanNode(now as u8);
    if let Ok(handled) = dev.receive_from(bytes, source, now) {
        sent += u32::from(handled.reply().is_some()) + u32::from(handled.moves_reply());
    }
    while dev.poll(now).is_some() {
        sent += 1;
    }
    let c = dev.playout_counters();
    sent + c.late_dropped + dev.playout_held() as u32 + dev.next_playout_due().unwrap_or(0) as u32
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
        rest = rest.get(used..).unwrap_or(&[]);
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
    let mut rx = Reassembler::<4>::new(CanKind::Fd);
    let Some(frame) = CanFrame::new(id, bytes) else {
        return -1;
    };
    match rx.push(&frame, 0) {
        Some(Ok(m)) => (m.encoded_len() <= MAX_MESSAGE_LEN) as i32,
        Some(Err(_)) => -1,
        None => 0,
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}
