//! What the servo controller benches share: the frames they send, sent at the rate's pace
//! as the clock would, and the latency from each frame to the controller's next output.
//! Included by `benches/servo_maestro.rs` and `benches/servo_pca9685.rs` with `#[path]`.

use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use fapstream::protocol::FapValues;
use fapstream::sink::{OutFrame, SinkStatus};

/// Frame `i`: the jaw and the lip corners on a 1 Hz sine, so the targets change every tick.
pub fn values(i: u64, rate: f64) -> FapValues {
    let phase = (i as f64 / rate * std::f64::consts::TAU).sin();
    let mut v = FapValues::default();
    v.set(3, (150.0 + 120.0 * phase) as i32);
    for fap in [12usize, 13, 6, 7] {
        v.set(fap, (200.0 * phase) as i32);
    }
    v
}

/// Sends `n` frames into `tx` at `rate`, the first at `start`; returns when each left,
/// measured on the emulator's clock (`origin`).
pub fn send_paced(
    tx: &Sender<OutFrame>,
    start: Instant,
    origin: Instant,
    rate: f64,
    n: u64,
) -> Vec<Duration> {
    let period = Duration::from_secs_f64(1.0 / rate);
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
    sent_at
}

/// The control ticks the host-side head ran (its `head` figures), at least 1.
pub fn head_ticks(status: &SinkStatus) -> u64 {
    status
        .own
        .as_ref()
        .and_then(|o| o.value["counters"]["ticks"].as_u64())
        .unwrap_or(1)
        .max(1)
}

/// Each frame's time to the first output at or after it, µs, sorted.
pub fn latencies_us(sent_at: &[Duration], outputs: &[Duration]) -> Vec<u64> {
    let mut lat: Vec<u64> = sent_at
        .iter()
        .filter_map(|&t| {
            outputs
                .iter()
                .find(|&&a| a >= t)
                .map(|&a| (a - t).as_micros() as u64)
        })
        .collect();
    lat.sort_unstable();
    lat
}

/// The `f` quantile of sorted `lat`.
pub fn quantile(lat: &[u64], f: f64) -> u64 {
    lat[((lat.len() - 1) as f64 * f).round() as usize]
}
