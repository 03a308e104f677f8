//! A Pololu Maestro driven from the host, against the emulated board of
//! `tests/servo_maestro/emulator.rs` on a real pseudo-terminal: the time from a frame leaving
//! the clock (handed to the sink's channel, as the pipeline does) to the next complete Set
//! Multiple Targets on the pty, and the bus load per control tick, at 50 and 100 Hz, for
//! `examples/heads/head12-maestro.toml` (12 channels on a Mini Maestro 12).
//!
//! `cargo bench --bench servo_maestro` (release). `FAPSTREAM_MAESTRO_BENCH_S` sets the
//! seconds per rate (default 4). The emulator polls its pty every 0.5 ms, which bounds the
//! resolution.

#[path = "../tests/servo_maestro/emulator.rs"]
#[allow(dead_code)]
mod emulator;

use std::time::{Duration, Instant};

use fapstream::head::Profile;
use fapstream::protocol::FapValues;
use fapstream::sink::{OutFrame, StreamInfo};

/// The line the budget is figured against: a TTL UART at the profile's 115200 baud, 10 bits
/// a byte (a USB virtual port is faster).
const BAUD: f64 = 115_200.0;

fn profile_path() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/heads/head12-maestro.toml")
}

/// Frame `i`: the jaw and the lip corners on a 1 Hz sine, so the targets change every tick.
fn values(i: u64, rate: f64) -> FapValues {
    let phase = (i as f64 / rate * std::f64::consts::TAU).sin();
    let mut v = FapValues::default();
    v.set(3, (150.0 + 120.0 * phase) as i32);
    for fap in [12usize, 13, 6, 7] {
        v.set(fap, (200.0 * phase) as i32);
    }
    v
}

fn run(rate: f64, seconds: f64) {
    let p = Profile::load(&profile_path(), &|n| {
        fapstream::fap::by_name(n).map(|f| f.number)
    })
    .expect("profile");
    let Some(m) = emulator::Maestro::start(emulator::BoardConfig {
        channels: 12,
        device: 12,
        crc: false,
        serial_timeout_ms: 500,
        home: p
            .channels
            .iter()
            .map(|c| (c.config.range.neutral * 4.0) as u16)
            .collect(),
    }) else {
        return;
    };
    let address = format!("maestro://{}?profile={}", m.path, profile_path().display());
    let origin = m.origin;
    let (tx, rx) = crossbeam_channel::bounded(4);
    let stream = StreamInfo {
        rate_hz: rate,
        name: "bench".into(),
        origin,
    };
    let handle = fapstream::registry::sinks()
        .spawn(&address, rx, stream)
        .unwrap();
    let n = (rate * seconds) as u64;
    let period = Duration::from_secs_f64(1.0 / rate);
    let start = Instant::now();
    let mut sent_at = Vec::with_capacity(n as usize);
    for i in 0..n {
        let due = start + period * i as u32;
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        let at = origin.elapsed();
        tx.send(OutFrame::new(values(i, rate), i, at.as_micros() as u64))
            .unwrap();
        sent_at.push(at);
    }
    std::thread::sleep(Duration::from_millis(100));
    let (bytes, packets) = {
        let b = m.board();
        // Every Set Multiple Targets from the host starts at channel 0.
        let packets: Vec<Duration> = b
            .history
            .iter()
            .filter(|e| e.channel == 0 && !e.by_board)
            .map(|e| e.at)
            .collect();
        (b.bytes_in, packets)
    };
    drop(tx);
    let status = handle.shutdown();
    let ticks = status
        .own
        .as_ref()
        .and_then(|o| o.value["counters"]["ticks"].as_u64())
        .unwrap_or(1)
        .max(1);
    let mut lat: Vec<u64> = sent_at
        .iter()
        .filter_map(|&t| {
            packets
                .iter()
                .find(|&&a| a >= t)
                .map(|&a| (a - t).as_micros() as u64)
        })
        .collect();
    lat.sort_unstable();
    let q = |f: f64| lat[((lat.len() - 1) as f64 * f).round() as usize];
    let elapsed = start.elapsed().as_secs_f64();
    let per_tick = bytes as f64 / ticks as f64;
    let per_s = bytes as f64 / elapsed;
    println!(
        "{rate:>5.0} Hz: frame -> Set Multiple Targets on the pty p50 {:>5} us  p99 {:>5} us  max {:>6} us  ({} frames); \
         {per_tick:.1} bytes per control tick ({ticks} ticks), {per_s:.0} B/s = {:.0} % of {BAUD} baud",
        q(0.5),
        q(0.99),
        lat.last().unwrap(),
        lat.len(),
        per_s * 10.0 / BAUD * 100.0
    );
}

fn main() {
    let seconds = std::env::var("FAPSTREAM_MAESTRO_BENCH_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4.0);
    println!("maestro: head12-maestro.toml, 12 channels, emulated Mini Maestro 12 on a pty");
    for rate in [50.0, 100.0] {
        run(rate, seconds);
    }
}
