//! End-to-end latency of the link layer: from a frame built (and handed to the sink's
//! channel, as the pipeline does) to the frame decoded by an independent receiver, over UDP
//! on 127.0.0.1 and over a pseudo-terminal. Prints p50 / p99 / max per link.
//!
//! `cargo bench --bench link` (release). `FAPSTREAM_LINK_BENCH_FRAMES` sets the frames per
//! link (default 3000, at 500 Hz).

#[path = "../tests/link/pty.rs"]
#[allow(dead_code)]
mod pty;

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use fapstream::protocol::message::Body;
use fapstream::protocol::{FapValues, udp};
use fapstream::sink::{OutFrame, SinkHandle, StreamInfo};

const RATE_HZ: f64 = 500.0;

fn values(i: u64) -> FapValues {
    let mut v = FapValues::default();
    for fap in 3..=68usize {
        v.set(fap, ((i as i32 * 7 + fap as i32 * 13) % 2000) - 1000);
    }
    v
}

/// Streams `n` frames at `RATE_HZ`, each stamped with its build time on `origin`.
fn stream_frames(tx: &crossbeam_channel::Sender<OutFrame>, n: u64, origin: Instant) {
    let period = Duration::from_secs_f64(1.0 / RATE_HZ);
    let start = Instant::now();
    for i in 0..n {
        let due = start + period * i as u32;
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        let v = values(i);
        let ts = origin.elapsed().as_micros() as u64;
        tx.send(OutFrame::new(v, i, ts)).unwrap();
    }
}

fn report(name: &str, mut lat_us: Vec<u64>, sent: u64, handle_stats: &fapstream::sink::SinkStatus) {
    lat_us.sort_unstable();
    let q = |p: f64| lat_us[((lat_us.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name:<28} frames {:>5}/{sent}  p50 {:>5} us  p99 {:>5} us  max {:>6} us  (dropped at sender {}, errors {})",
        lat_us.len(),
        q(0.5),
        q(0.99),
        lat_us.last().unwrap(),
        handle_stats.dropped_at_sender,
        handle_stats.errors
    );
}

fn spawn(address: &str, origin: Instant) -> (crossbeam_channel::Sender<OutFrame>, SinkHandle) {
    let (tx, rx) = crossbeam_channel::bounded(4);
    let stream = StreamInfo {
        rate_hz: RATE_HZ,
        name: "bench".into(),
        origin,
    };
    (
        tx,
        fapstream::registry::sinks()
            .spawn(address, rx, stream)
            .unwrap(),
    )
}

fn udp_bench(n: u64) {
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let port = rx.local_addr().unwrap().port();
    let origin = Instant::now();
    let receiver = std::thread::spawn(move || {
        let mut buf = [0u8; 512];
        let mut lat = Vec::new();
        while let Ok(len) = rx.recv(&mut buf) {
            let m = udp::decode_datagram(&buf[..len]).unwrap();
            let now = origin.elapsed().as_micros() as u64;
            if let Body::FapFrame(_) = m.body {
                lat.push(now.saturating_sub(u64::from(m.header.timestamp_us)));
                if lat.len() as u64 == n {
                    break;
                }
            }
        }
        lat
    });
    let (tx, handle) = spawn(&format!("udp://127.0.0.1:{port}?hb=0"), origin);
    stream_frames(&tx, n, origin);
    let lat = receiver.join().unwrap();
    let stats = handle.shutdown();
    report("udp 127.0.0.1, full frame", lat, n, &stats);
}

fn pty_bench(n: u64) {
    let p = pty::Pty::open();
    let origin = Instant::now();
    let (tx, handle) = spawn(
        &format!("serial://{}?baud=3000000&hb=0", p.slave.display()),
        origin,
    );
    let collect = std::thread::spawn({
        let messages = p.messages.clone();
        move || {
            let mut lat = Vec::new();
            while let Ok(r) = messages.recv_timeout(Duration::from_secs(2)) {
                if let pty::PtyRead::Message(m, at) = r
                    && let Body::FapFrame(_) = m.body
                {
                    let t = at.duration_since(origin).as_micros() as u64;
                    lat.push(t.saturating_sub(u64::from(m.header.timestamp_us)));
                    if lat.len() as u64 == n {
                        break;
                    }
                }
            }
            lat
        }
    });
    stream_frames(&tx, n, origin);
    let lat = collect.join().unwrap();
    let stats = handle.shutdown();
    drop(p);
    report("pty serial 3 Mbaud, full", lat, n, &stats);
}

fn main() {
    // `cargo bench` passes --bench; nothing else is parsed.
    let n = std::env::var("FAPSTREAM_LINK_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    println!(
        "link latency, frame built -> decoded by an independent receiver, {n} frames at {RATE_HZ} Hz"
    );
    udp_bench(n);
    pty_bench(n);
}
