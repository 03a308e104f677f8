//! A Pololu Maestro driven from the host, against the emulated board of
//! `fapstream::sim::emulators::maestro` on a real pseudo-terminal: the time from a frame leaving
//! the clock (handed to the sink's channel, as the pipeline does) to the next complete Set
//! Multiple Targets on the pty, and the bus load per control tick, at 50 and 100 Hz, for
//! `examples/heads/head12-maestro.toml` (12 channels on a Mini Maestro 12).
//!
//! `cargo bench --bench servo_maestro` (release). `FAPSTREAM_MAESTRO_BENCH_S` sets the
//! seconds per rate (default 4). The emulator polls its pty every 0.5 ms, which bounds the
//! resolution.

#[path = "common/servo_run.rs"]
mod servo_run;

use std::time::{Duration, Instant};

use fapstream::head::Profile;
use fapstream::sim::emulators::maestro::{BoardConfig, Maestro};
use fapstream::sink::StreamInfo;

/// The line the budget is figured against: a TTL UART at the profile's 115200 baud, 10 bits
/// a byte (a USB virtual port is faster).
const BAUD: f64 = 115_200.0;

fn profile_path() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/heads/head12-maestro.toml")
}

fn run(rate: f64, seconds: f64) {
    let p = Profile::load(&profile_path(), &fapstream::fap::number_by_name).expect("profile");
    let home = p.channels.iter().map(|c| c.config.range.neutral);
    let m = match Maestro::start(BoardConfig::homed(12, 12, false, home)) {
        Ok(m) => m,
        Err(e) => {
            println!("SKIPPED: no emulated Maestro ({e})");
            return;
        }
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
    let start = Instant::now();
    let sent_at = servo_run::send_paced(&tx, start, origin, rate, n);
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
    let ticks = servo_run::head_ticks(&status);
    let lat = servo_run::latencies_us(&sent_at, &packets);
    let q = |f: f64| servo_run::quantile(&lat, f);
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
