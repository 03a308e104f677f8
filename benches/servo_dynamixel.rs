//! Dynamixel Protocol 2.0 figures: the bus load of one control tick (Sync Write of Goal
//! Position plus Sync Read of Present Position, 12 servos at 1 Mbaud) at 50, 100, 200 and
//! 400 Hz, and which rate does not fit; then, measured on a real pty against the library's
//! emulated bus (`fapstream::sim::emulators::dynamixel`), the time from a frame leaving the
//! clock (handed to the host-side head) to its Goal Position bytes decoded at the far end of
//! the pty, at 50 and 100 Hz.
//!
//! `cargo bench --bench servo_dynamixel` (prints the figures; a few seconds).

use std::path::Path;
use std::time::{Duration, Instant};

use fapstream::head::{HeadOptions, HeadSettings, HostHead, Profile};
use fapstream::protocol::FapValues;
use fapstream::servo::dynamixel::bus::DxlBus;
use fapstream::servo::dynamixel::table::TickLoad;
use fapstream::servo::dynamixel::{DynamixelDriver, DynamixelSettings};
use fapstream::servo::{SERVO_PERIOD_US, servo_identity};

use fapstream::sim::emulators::dynamixel::{DynamixelBus, Event, Servo};

const SERVOS: usize = 12;
const BAUD: u32 = 1_000_000;

fn bus_load() {
    println!("bus load per tick, {SERVOS} servos at {BAUD} baud (8N1):");
    for delay_us in [0u64, 500] {
        let load = TickLoad::new(SERVOS, BAUD, Duration::from_micros(delay_us));
        println!(
            "  return delay {delay_us} us: Sync Write {} B = {:.2} ms, Sync Read {} B + delays = {:.2} ms, both {:.2} ms",
            load.sync_write_bytes,
            load.sync_write.as_secs_f64() * 1e3,
            load.sync_read_bytes,
            load.sync_read.as_secs_f64() * 1e3,
            load.both().as_secs_f64() * 1e3
        );
        for hz in [50u32, 100, 200, 400] {
            let period = Duration::from_secs_f64(1.0 / f64::from(hz));
            let share = load.share_of(period);
            let write_only = load.sync_write.as_secs_f64() / period.as_secs_f64();
            println!(
                "    {hz:>3} Hz: write+read {:5.1} % of the period ({}), write only {:4.1} %",
                share * 100.0,
                if share <= 1.0 { "fits" } else { "DOES NOT FIT" },
                write_only * 100.0
            );
        }
    }
}

fn percentile(sorted: &[Duration], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i].as_secs_f64() * 1e6
}

fn latency(rate_hz: u32, frames: usize) {
    let profile_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/heads/head12-dynamixel.toml");
    let profile =
        Profile::load(&profile_path, &fapstream::fap::number_by_name).expect("the example profile");
    let servos = profile
        .channels
        .iter()
        .enumerate()
        .map(|(i, c)| Servo::new(i as u8 + 1, 1200, c.config.range.neutral as i32, 0, 4095))
        .collect();
    let emu = DynamixelBus::start(servos).expect("a pseudo-terminal pair for the emulated bus");
    let settings = DynamixelSettings::from_profile(&profile).unwrap();
    let bus = DxlBus::open(&emu.slave, BAUD, settings.read_timeout).unwrap();
    let driver = DynamixelDriver::start("bench", bus, settings).unwrap();
    let read_interval = driver.read_interval();
    let settings = HeadSettings {
        identity: servo_identity(&profile, 1),
        links: 0,
        period_us: SERVO_PERIOD_US,
        options: HeadOptions::default(),
    };
    let mut head = HostHead::new(profile, driver, settings).unwrap();
    head.set_stream_rate_hz(f64::from(rate_hz));
    head.engage().unwrap();
    let origin = Instant::now();
    let period = Duration::from_secs_f64(1.0 / f64::from(rate_hz));
    let mut replies = Vec::new();
    let (mut to_wire, mut in_driver) = (Vec::new(), Vec::new());
    let mut values = FapValues::default();
    for n in 0..frames {
        let deadline = origin + period * (n as u32 + 1);
        std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
        // Open the jaw a little more each frame: every frame changes channel 1's goal.
        values.set(3, (n % 50) as i32 * 4);
        let seen = emu.state().events.len();
        let left = Instant::now();
        head.apply_frame(
            n as u16 + 1,
            &values,
            left.duration_since(origin).as_micros() as u64,
            &mut replies,
        );
        in_driver.push(left.elapsed());
        replies.clear();
        // The first Goal of id 1 the emulator decoded after the frame left.
        let wait_until = Instant::now() + Duration::from_millis(50);
        while Instant::now() < wait_until {
            let st = emu.state();
            if let Some((t, _)) = st.events[seen..]
                .iter()
                .find(|(t, e)| *t >= left && matches!(e, Event::Goal { id: 1, .. }))
            {
                to_wire.push(t.duration_since(left));
                break;
            }
            drop(st);
            std::thread::sleep(Duration::from_micros(100));
        }
    }
    to_wire.sort();
    in_driver.sort();
    println!(
        "  {rate_hz:>3} Hz, {} frames: frame -> Goal Position decoded at the pty's far end p50 {:.0} us, p99 {:.0} us, max {:.0} us; \
         head+driver per frame p50 {:.0} us, max {:.0} us (Sync Read every {:?})",
        to_wire.len(),
        percentile(&to_wire, 0.5),
        percentile(&to_wire, 0.99),
        percentile(&to_wire, 1.0),
        percentile(&in_driver, 0.5),
        percentile(&in_driver, 1.0),
        read_interval.unwrap_or_default()
    );
}

fn main() {
    bus_load();
    println!(
        "latency on a pty against the emulated bus (12 servos; a pty has no baud rate, so this is the host's share):"
    );
    latency(50, 250);
    latency(100, 500);
}
