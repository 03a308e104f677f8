//! Link-time "no panic" check of the device core: a no_std cdylib that calls every public
//! entry point of `fapstream_protocol::device`, whose `#[panic_handler]` calls an undefined
//! symbol. Linked with `--no-undefined`, the release build fails if any panic path (bounds
//! check, overflow, unwrap) survives optimisation. Run by `.ci/run`.
#![no_std]
use core::panic::PanicInfo;
use fapstream_protocol::FapValues;
use fapstream_protocol::device::*;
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
pub extern "C" fn dev_misc(i: usize, p: f32, out: *mut f32, n: usize, seq: u16, hz: u32) -> u32 {
    let out = unsafe { core::slice::from_raw_parts_mut(out, n) };
    head()
        .map(|h| {
            h.seed_position(i, p);
            h.note_sequence(seq);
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
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}
