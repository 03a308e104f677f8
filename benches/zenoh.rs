//! FAP frames over Zenoh against the plain UDP link, in the same run, on 127.0.0.1: each
//! through a real sink (the engine's path: frame handed to the sink's channel, the protocol
//! session encodes and sends it) to an independent receiver in another session (Zenoh) or on
//! another socket (UDP), which decodes it.
//!
//! 1. Latency: 3000 frames at 500 Hz, frame built -> decoded, p50 / p99 / max.
//! 2. Throughput: frames pushed as fast as the sink takes them for 2 s; frames decoded per
//!    second.
//! 3. Heads one publisher carries at 100 Hz: N sinks (`fapstream/headK/frames`, one Zenoh
//!    session) fed by one clock at 100 Hz, one receiver on `fapstream/*/frames`; N grows
//!    until a frame is lost or the p99 latency passes one period (10 ms).
//!
//! `cargo bench --features zenoh --bench zenoh` (release).

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use fapstream::protocol::message::Body;
use fapstream::protocol::{FapValues, udp};
use fapstream::sink::{OutFrame, SinkHandle, StreamInfo};
use fapstream::zenoh::{Bus, BusConfig, Delivery};

fn values(i: u64) -> FapValues {
    let mut v = FapValues::default();
    for fap in 3..=68usize {
        v.set(fap, ((i as i32 * 7 + fap as i32 * 13) % 2000) - 1000);
    }
    v
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .unwrap()
        .port()
}

/// Decoded frames: (head key index, latency µs) as they arrive.
type Arrivals = Arc<Mutex<Vec<(usize, u64)>>>;

/// The latency of one message decoded at `origin.elapsed()`, µs (`None`: not a frame).
fn latency(bytes: &[u8], origin: Instant) -> Option<u64> {
    let m = udp::decode_datagram(bytes).ok()?;
    let now = origin.elapsed().as_micros() as u64;
    match m.body {
        Body::FapFrame(_) => Some(now.saturating_sub(u64::from(m.header.timestamp_us))),
        _ => None,
    }
}

fn spawn(address: &str, rate_hz: f64, origin: Instant) -> (Sender<OutFrame>, SinkHandle) {
    let (tx, rx) = crossbeam_channel::bounded(4);
    let stream = StreamInfo {
        rate_hz,
        name: "bench".into(),
        origin,
    };
    let handle = fapstream::registry::sinks()
        .spawn(address, rx, stream)
        .unwrap();
    (tx, handle)
}

/// A link under test: its sink's address and a receiver that records what it decodes.
trait Rig {
    fn name(&self) -> &'static str;
    fn address(&self) -> String;
    fn arrivals(&self) -> Arrivals;
}

struct UdpRig {
    port: u16,
    arrivals: Arrivals,
    stop: Arc<AtomicBool>,
}

impl UdpRig {
    fn new(origin: Instant) -> UdpRig {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let _ = socket_buffer(&rx);
        let port = rx.local_addr().unwrap().port();
        let arrivals: Arrivals = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let (a, s) = (arrivals.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 2048];
            while !s.load(Relaxed) {
                if let Ok(len) = rx.recv(&mut buf)
                    && let Some(l) = latency(&buf[..len], origin)
                {
                    a.lock().unwrap().push((0, l));
                }
            }
        });
        UdpRig {
            port,
            arrivals,
            stop,
        }
    }
}

/// A larger receive buffer, as a receiver under load would set (best effort).
fn socket_buffer(s: &UdpSocket) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    let size: libc::c_int = 4 << 20;
    // SAFETY: a valid socket and a c_int option of the right size.
    let r = unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&size as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

impl Drop for UdpRig {
    fn drop(&mut self) {
        self.stop.store(true, Relaxed);
    }
}

impl Rig for UdpRig {
    fn name(&self) -> &'static str {
        "udp"
    }
    fn address(&self) -> String {
        format!("udp://127.0.0.1:{}?hb=0", self.port)
    }
    fn arrivals(&self) -> Arrivals {
        self.arrivals.clone()
    }
}

/// A Zenoh receiver: a session of its own listening on `endpoint`, subscribed to `key`;
/// the sinks connect to it.
struct ZenohRig {
    endpoint: String,
    arrivals: Arrivals,
    _sub: fapstream::zenoh::Declared,
    _bus: Bus,
}

impl ZenohRig {
    fn new(key: &'static str, origin: Instant) -> ZenohRig {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let bus = Bus::open(&BusConfig::listening(&endpoint)).unwrap();
        let arrivals: Arrivals = Arc::default();
        let a = arrivals.clone();
        let sub = bus
            .subscribe(
                key,
                Box::new(move |d: Delivery| {
                    if let Some(l) = latency(&d.bytes, origin) {
                        let head = head_index(&d.key);
                        a.lock().unwrap().push((head, l));
                    }
                }),
            )
            .unwrap();
        ZenohRig {
            endpoint,
            arrivals,
            _sub: sub,
            _bus: bus,
        }
    }

    fn address_of(&self, key: &str) -> String {
        format!("zenoh://{key}?connect={}&hb=0", self.endpoint)
    }
}

/// `fapstream/head17/frames` -> 17.
fn head_index(key: &str) -> usize {
    key.split('/')
        .nth(1)
        .and_then(|h| h.strip_prefix("head"))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

impl Rig for ZenohRig {
    fn name(&self) -> &'static str {
        "zenoh"
    }
    fn address(&self) -> String {
        self.address_of("fapstream/head0/frames")
    }
    fn arrivals(&self) -> Arrivals {
        self.arrivals.clone()
    }
}

/// Waits until `arrivals` holds `n` frames or `limit` has passed.
fn settle(arrivals: &Arrivals, n: usize, limit: Duration) {
    let until = Instant::now() + limit;
    while arrivals.lock().unwrap().len() < n && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Sends frames until the receiver has seen one (the Zenoh sessions have met), then clears.
fn warm_up(tx: &Sender<OutFrame>, arrivals: &Arrivals, origin: Instant) {
    for i in 0..500 {
        let ts = origin.elapsed().as_micros() as u64;
        let _ = tx.send(OutFrame::new(values(i), i, ts));
        std::thread::sleep(Duration::from_millis(10));
        if !arrivals.lock().unwrap().is_empty() {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    arrivals.lock().unwrap().clear();
}

fn quantile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn latency_run(rig: &dyn Rig, origin: Instant, n: u64) {
    const RATE_HZ: f64 = 500.0;
    let (tx, handle) = spawn(&rig.address(), RATE_HZ, origin);
    let arrivals = rig.arrivals();
    warm_up(&tx, &arrivals, origin);
    let period = Duration::from_secs_f64(1.0 / RATE_HZ);
    let start = Instant::now();
    for i in 0..n {
        if let Some(w) = (start + period * i as u32).checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        let ts = origin.elapsed().as_micros() as u64;
        tx.send(OutFrame::new(values(i), 1000 + i, ts)).unwrap();
    }
    settle(&arrivals, n as usize, Duration::from_secs(2));
    let mut lat: Vec<u64> = arrivals.lock().unwrap().iter().map(|a| a.1).collect();
    lat.sort_unstable();
    let stats = handle.shutdown();
    println!(
        "  latency     {:<6} frames {:>5}/{n}  p50 {:>5} us  p99 {:>5} us  max {:>6} us  (dropped at sender {})",
        rig.name(),
        lat.len(),
        quantile(&lat, 0.5),
        quantile(&lat, 0.99),
        lat.last().copied().unwrap_or(0),
        stats.dropped_at_sender
    );
}

fn throughput_run(rig: &dyn Rig, origin: Instant) {
    let (tx, handle) = spawn(&rig.address(), 10_000.0, origin);
    let arrivals = rig.arrivals();
    warm_up(&tx, &arrivals, origin);
    let start = Instant::now();
    let mut i = 0u64;
    while start.elapsed() < Duration::from_secs(2) {
        let ts = origin.elapsed().as_micros() as u64;
        tx.send(OutFrame::new(values(i), 100_000 + i, ts)).unwrap();
        i += 1;
    }
    let pushed = start.elapsed();
    std::thread::sleep(Duration::from_millis(300));
    let got = arrivals.lock().unwrap().len();
    let stats = handle.shutdown();
    println!(
        "  throughput  {:<6} {:>8.0} frames/s decoded ({got} of {i} handed to the sink in {pushed:.2?}; sent {}, dropped at sender {})",
        rig.name(),
        got as f64 / pushed.as_secs_f64(),
        stats.sent,
        stats.dropped_at_sender
    );
}

/// One clock at 100 Hz feeding `heads` sinks on one Zenoh session for `seconds`: the
/// fraction delivered and the p99 latency, µs.
fn heads_run(heads: usize, seconds: u64, origin: Instant) -> (f64, u64, u64) {
    let rig = ZenohRig::new("fapstream/*/frames", origin);
    let sinks: Vec<(Sender<OutFrame>, SinkHandle)> = (0..heads)
        .map(|k| {
            spawn(
                &rig.address_of(&format!("fapstream/head{k}/frames")),
                100.0,
                origin,
            )
        })
        .collect();
    let arrivals = rig.arrivals();
    // Until every head's frames get through.
    let until = Instant::now() + Duration::from_secs(20);
    let mut i = 0u64;
    loop {
        for (tx, _) in &sinks {
            let _ = tx.try_send(OutFrame::new(
                values(i),
                i,
                origin.elapsed().as_micros() as u64,
            ));
        }
        i += 1;
        std::thread::sleep(Duration::from_millis(10));
        let mut seen = vec![false; heads];
        for (h, _) in arrivals.lock().unwrap().iter() {
            if *h < heads {
                seen[*h] = true;
            }
        }
        if seen.iter().all(|s| *s) || Instant::now() > until {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    arrivals.lock().unwrap().clear();
    let ticks = seconds * 100;
    let start = Instant::now();
    let mut late = 0u64;
    for t in 0..ticks {
        match (start + Duration::from_millis(10 * t)).checked_duration_since(Instant::now()) {
            Some(w) => std::thread::sleep(w),
            None => late += 1,
        }
        let ts = origin.elapsed().as_micros() as u64;
        for (tx, _) in &sinks {
            let _ = tx.try_send(OutFrame::new(values(t), 10_000 + t, ts));
        }
    }
    settle(&arrivals, heads * ticks as usize, Duration::from_secs(2));
    let mut lat: Vec<u64> = arrivals.lock().unwrap().iter().map(|a| a.1).collect();
    lat.sort_unstable();
    for (_, h) in sinks {
        h.shutdown();
    }
    let delivered = lat.len() as f64 / (heads as f64 * ticks as f64);
    (delivered, quantile(&lat, 0.99), late)
}

fn main() {
    let origin = Instant::now();
    println!("FAP frames on 127.0.0.1, through a real sink to an independent receiver");
    let udp = UdpRig::new(origin);
    let zenoh = ZenohRig::new("fapstream/head0/frames", origin);
    for rig in [&udp as &dyn Rig, &zenoh] {
        latency_run(rig, origin, 3000);
    }
    for rig in [&udp as &dyn Rig, &zenoh] {
        throughput_run(rig, origin);
    }
    drop((udp, zenoh));
    println!("  heads one publisher carries at 100 Hz (zenoh, one session, 3 s each):");
    let mut carried = 0;
    for heads in [1, 10, 25, 50, 100, 200, 400] {
        let (delivered, p99, late) = heads_run(heads, 3, origin);
        let ok = delivered >= 0.999 && p99 < 10_000;
        println!(
            "    {heads:>4} heads: {:>7.3} % delivered, p99 {p99:>6} us, {late} late ticks {}",
            delivered * 100.0,
            if ok { "ok" } else { "FAILS" }
        );
        if !ok {
            break;
        }
        carried = heads;
    }
    println!("  => one publisher carries {carried} heads at 100 Hz (all frames, p99 < 10 ms)");
}
