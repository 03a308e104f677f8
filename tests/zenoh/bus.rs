//! The bus through the library: two sessions on 127.0.0.1 (peer to peer, explicit endpoints)
//! carry messages in order and complete; a subscriber in a stopped process slows neither the
//! publisher nor a subscriber that keeps reading.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::{Duration, Instant};

use fapstream::zenoh::{Bus, BusConfig, Delivery};

use crate::cli_support::wait_for;
use crate::common::{endpoint, start_sim};

/// A numbered message of `len` bytes.
fn numbered(i: u64, len: usize) -> Vec<u8> {
    let mut m = vec![0xA5u8; len.max(8)];
    m[..8].copy_from_slice(&i.to_le_bytes());
    m
}

fn number(bytes: &[u8]) -> u64 {
    u64::from_le_bytes(bytes[..8].try_into().unwrap())
}

/// Publishes `n` frame-sized messages at 500 Hz (5 heads at 100 Hz) from one session to
/// another, express or not; returns what arrived, in arrival order.
fn carry(express: bool, n: u64) -> Vec<u64> {
    let e = endpoint();
    let publisher_bus = Bus::open(&BusConfig::listening(&e)).unwrap();
    let subscriber_bus = Bus::open(&BusConfig::connecting(&e)).unwrap();
    let got = Arc::new(Mutex::new(Vec::new()));
    let sink = got.clone();
    let _sub = subscriber_bus
        .subscribe(
            "fapstream/order/frames",
            Box::new(move |d: Delivery| sink.lock().unwrap().push(number(&d.bytes))),
        )
        .unwrap();
    let publisher = publisher_bus
        .publisher("fapstream/order/frames", express)
        .unwrap();
    // Wait until the subscription is known: a probe gets through.
    assert!(
        wait_for(Duration::from_secs(10), || {
            let _ = publisher.put(numbered(u64::MAX, 64), 1);
            std::thread::sleep(Duration::from_millis(20));
            !got.lock().unwrap().is_empty()
        }),
        "no message got through in 10 s"
    );
    std::thread::sleep(Duration::from_millis(50));
    got.lock().unwrap().clear();
    let start = Instant::now();
    for i in 0..n {
        publisher.put(numbered(i, 120), 1).unwrap();
        let due = start + Duration::from_micros(2000 * (i + 1));
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    wait_for(Duration::from_secs(3), || {
        got.lock().unwrap().len() as u64 >= n
    });
    got.lock().unwrap().clone()
}

#[test]
fn messages_arrive_in_order_and_complete_express_or_batched() {
    // 1000 messages each way in one run: express (the default) and batched (`express=off`).
    const N: u64 = 1000;
    let want: Vec<u64> = (0..N).collect();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let express = carry(true, N);
    let batched = carry(false, N);
    println!(
        "zenoh 500 Hz, load {}: express {} of {N} arrived, batched {} of {N}",
        load.split_whitespace().next().unwrap_or("?"),
        express.len(),
        batched.len()
    );
    for (what, got) in [("express", &express), ("batched", &batched)] {
        assert!(
            got.windows(2).all(|w| w[0] < w[1]),
            "{what}: messages out of order or repeated: {got:?}"
        );
        assert_eq!(got, &want, "{what}: messages lost");
    }
}

#[test]
fn a_stopped_subscriber_slows_neither_the_publisher_nor_the_others() {
    let e = endpoint();
    let publisher_bus = Bus::open(&BusConfig::listening(&e)).unwrap();
    // A head in another process, subscribed to the key, then stopped (SIGSTOP): it reads
    // nothing more, and its socket buffers fill.
    let stopped = start_sim(&format!("zenoh://fapstream/slow/frames?connect={e}"));
    let reader_bus = Bus::open(&BusConfig::connecting(&e)).unwrap();
    let received = Arc::new(AtomicU64::new(0));
    let count = received.clone();
    let _sub = reader_bus
        .subscribe(
            "fapstream/slow/frames",
            Box::new(move |_: Delivery| {
                count.fetch_add(1, Relaxed);
            }),
        )
        .unwrap();
    let publisher = publisher_bus
        .publisher("fapstream/slow/frames", true)
        .unwrap();
    assert!(
        wait_for(Duration::from_secs(10), || {
            let _ = publisher.put(numbered(0, 64), 1);
            std::thread::sleep(Duration::from_millis(20));
            received.load(Relaxed) > 0
        }),
        "the reader heard nothing in 10 s"
    );
    let pid = stopped.pid();
    // SAFETY: signalling our own child, not yet waited for.
    unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
    // 3 s of 4-KiB messages at 4000 a second (16 MB/s, far beyond what the stopped head's
    // socket buffers take): each put must return at once.
    let before = received.load(Relaxed);
    let (mut sent, mut dropped) = (0u64, 0u64);
    let mut slowest = Duration::ZERO;
    let start = Instant::now();
    let mut i = 0u64;
    while start.elapsed() < Duration::from_secs(3) {
        let t = Instant::now();
        match publisher.put(numbered(i, 4096), 1) {
            Ok(()) => sent += 1,
            Err(_) => dropped += 1,
        }
        slowest = slowest.max(t.elapsed());
        i += 1;
        let due = start + Duration::from_micros(250 * i);
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    let elapsed = start.elapsed();
    std::thread::sleep(Duration::from_millis(300));
    let heard = received.load(Relaxed) - before;
    // SAFETY: as above.
    unsafe { libc::kill(pid as i32, libc::SIGCONT) };
    let _ = stopped.interrupt();
    println!(
        "stopped subscriber: {i} puts in {elapsed:?} (slowest {slowest:?}), {sent} handed to the session, {dropped} dropped at the queue; the reading subscriber heard {heard}"
    );
    // The publisher kept its pace (a blocking put would stall it for seconds)...
    assert!(
        slowest < Duration::from_millis(200),
        "a put took {slowest:?}"
    );
    assert!(i >= 4000, "only {i} puts in 3 s");
    // ...and the subscriber still reading heard most of it (a session blocked on the
    // stopped one would have delivered nothing more).
    assert!(
        heard >= i / 2,
        "the reading subscriber heard {heard} of {i}"
    );
}

/// FAP 3's value in a FAP frame message (the tests number their frames with it).
fn frame_tick(bytes: &[u8]) -> Option<i32> {
    use fapstream::protocol::message::Body;
    let m = fapstream::protocol::udp::decode_datagram(bytes).ok()?;
    match m.body {
        Body::FapFrame(f) => f.values.get(3),
        _ => None,
    }
}

#[test]
fn a_wildcard_subscriber_hears_every_head_of_one_session_in_order() {
    use fapstream::protocol::FapValues;
    use fapstream::sink::{OutFrame, StreamInfo};
    let e = endpoint();
    let listener = Bus::open(&BusConfig::listening(&e)).unwrap();
    let heard: Arc<Mutex<Vec<(String, i32)>>> = Arc::default();
    let h = heard.clone();
    let _sub = listener
        .subscribe(
            "fapstream/*/frames",
            Box::new(move |d: Delivery| {
                if let Some(t) = frame_tick(&d.bytes) {
                    h.lock().unwrap().push((d.key, t));
                }
            }),
        )
        .unwrap();
    // Two heads' sinks with the same bus parameters: one session between them.
    let origin = Instant::now();
    let stream = StreamInfo {
        rate_hz: 100.0,
        name: "wildcard".into(),
        origin,
    };
    let sinks: Vec<_> = ["head1", "head2"]
        .iter()
        .map(|head| {
            let (tx, rx) = crossbeam_channel::bounded(4);
            let address = format!("zenoh://fapstream/{head}/frames?connect={e}&hb=0");
            let handle = fapstream::registry::sinks()
                .spawn(&address, rx, stream.clone())
                .unwrap();
            (tx, handle)
        })
        .collect();
    let frame = |tick: u64| {
        let mut v = FapValues::default();
        v.set(3, tick as i32);
        OutFrame::new(v, tick, origin.elapsed().as_micros() as u64)
    };
    // Until both heads get through (the sessions have met), then 300 frames each at 100 Hz.
    let mut tick = 0u64;
    let both = wait_for(Duration::from_secs(10), || {
        for (tx, _) in &sinks {
            let _ = tx.send(frame(tick));
        }
        tick += 1;
        std::thread::sleep(Duration::from_millis(10));
        let got = heard.lock().unwrap();
        ["head1", "head2"]
            .iter()
            .all(|h| got.iter().any(|(k, _)| k.contains(h)))
    });
    assert!(
        both,
        "not both heads heard in 10 s: {:?}",
        heard.lock().unwrap()
    );
    std::thread::sleep(Duration::from_millis(50));
    heard.lock().unwrap().clear();
    let first = 1000u64;
    for t in first..first + 300 {
        for (tx, _) in &sinks {
            tx.send(frame(t)).unwrap();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    for (_, handle) in sinks {
        handle.shutdown();
    }
    let got = heard.lock().unwrap().clone();
    for head in ["fapstream/head1/frames", "fapstream/head2/frames"] {
        let ticks: Vec<i32> = got
            .iter()
            .filter(|(k, _)| k == head)
            .map(|(_, t)| *t)
            .filter(|&t| t >= first as i32)
            .collect();
        // Every frame, in order (the sink may repeat one as a key frame or heartbeat: no
        // frame goes back).
        assert!(
            ticks.windows(2).all(|w| w[0] <= w[1]),
            "{head}: out of order: {ticks:?}"
        );
        let mut distinct = ticks.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), 300, "{head}: {ticks:?}");
    }
}
