//! A PCA9685 driven from the host, against the emulated board behind the I²C test double
//! of `tests/servo_pca9685/board.rs`: the time from a frame leaving the clock (handed to the
//! sink's channel, as the pipeline does) to the next write of all 16 outputs on the bus
//! double, and the bus load, at 50 and 100 frames/s, for `examples/heads/head12-pca9685.toml`
//! (12 channels). The bus time is figured for a 400 kHz I²C clock (and 100 kHz, a
//! Raspberry Pi's default): a START, 9 bit times per byte (address byte and 65 data bytes),
//! a STOP.
//!
//! `cargo bench --bench servo_pca9685` (release). `FAPSTREAM_PCA9685_BENCH_S` sets the
//! seconds per rate (default 3). The double takes no bus time itself, so the latency is the
//! host's (head loop, driver, crate); a real bus adds [`write_time_us`] to it.
//!
//! Measured 2026-12-24 (2 shared cores, load average ~14, 2 s per rate): 50 Hz p50 66 µs,
//! 100 Hz p50 31 µs frame -> write; ~163 writes/s of 66 bytes (one per changed 5 ms control
//! tick), 1490 µs each at 400 kHz = 24 % of the bus (at 100 kHz 5960 µs: 97 %, so a 12-channel
//! head wants 400 kHz). The p99 (20-50 ms) counts frames that moved no output (nothing is
//! written until a target changes) and the loaded machine.

#[path = "../tests/servo_pca9685/board.rs"]
#[allow(dead_code)]
mod board;

#[path = "common/servo_run.rs"]
mod servo_run;

use std::time::{Duration, Instant};

use fapstream::head::Profile;
use fapstream::servo::pca9685::{FRAME_BYTES, Pca9685Driver, Pca9685Settings, write_time_us};
use fapstream::sink::{Address, StreamInfo};

fn profile_path() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/heads/head12-pca9685.toml")
}

fn run(rate: f64, seconds: f64) {
    let p = Profile::load(&profile_path(), &fapstream::fap::number_by_name).expect("profile");
    let settings = Pca9685Settings::from_profile(&p).expect("settings");
    let i2c_hz = settings.i2c_hz;
    let bus = board::Board::new(0x40, settings.oscillator_hz);
    let origin = bus.state().origin;
    let driver = Pca9685Driver::new(bus.clone(), 0x40, settings, "bench".into()).unwrap();
    let address = Address::parse(&format!(
        "pca9685:///dev/i2c-double?profile={}",
        profile_path().display()
    ))
    .unwrap();
    let sink = fapstream::servo::servo_head_sink(&address, p, driver, 1).unwrap();
    let (tx, rx) = crossbeam_channel::bounded(4);
    let stream = StreamInfo {
        rate_hz: rate,
        name: "bench".into(),
        origin,
    };
    let handle = fapstream::sink::spawn(sink, rx, stream).unwrap();
    let n = (rate * seconds) as u64;
    let start = Instant::now();
    let start_at = origin.elapsed();
    let sent_at = servo_run::send_paced(&tx, start, origin, rate, n);
    let elapsed = start.elapsed().as_secs_f64();
    let all_writes = bus
        .state()
        .log
        .iter()
        .filter(|t| matches!(t, board::Transfer::Write { bytes, .. } if bytes.len() == FRAME_BYTES))
        .count();
    let frames: Vec<Duration> = bus
        .state()
        .log
        .iter()
        .filter_map(|t| match t {
            board::Transfer::Write { at, bytes }
                if bytes.len() == FRAME_BYTES && *at >= start_at =>
            {
                Some(*at)
            }
            _ => None,
        })
        .collect();
    drop(tx);
    let status = handle.shutdown();
    let ticks_total = servo_run::head_ticks(&status);
    let lat = servo_run::latencies_us(&sent_at, &frames);
    let q = |f: f64| servo_run::quantile(&lat, f);
    let writes_per_s = frames.len() as f64 / elapsed;
    let bus_bytes = FRAME_BYTES + 1;
    let t400 = write_time_us(FRAME_BYTES, 400_000);
    let t100 = write_time_us(FRAME_BYTES, 100_000);
    println!(
        "{rate:>5.0} Hz: frame -> 16-output write on the bus p50 {:>5} us  p99 {:>5} us  max {:>6} us  ({} frames); \
         {:.0} writes/s ({:.2} per frame), {:.1} bus bytes per control tick ({ticks_total} ticks), {bus_bytes} bytes a write = \
         {t400:.0} us at 400 kHz ({:.1} % of the bus), {t100:.0} us at 100 kHz ({:.1} %); profile i2c_hz {i2c_hz}",
        q(0.5),
        q(0.99),
        lat.last().unwrap(),
        lat.len(),
        writes_per_s,
        writes_per_s / rate,
        (all_writes * bus_bytes) as f64 / ticks_total as f64,
        writes_per_s * t400 / 1e4,
        writes_per_s * t100 / 1e4,
    );
}

fn main() {
    let seconds = std::env::var("FAPSTREAM_PCA9685_BENCH_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    println!(
        "pca9685: head12-pca9685.toml, 12 channels on 16 outputs, emulated board on an I2C double"
    );
    for rate in [50.0, 100.0] {
        run(rate, seconds);
    }
}
