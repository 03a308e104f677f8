//! The bus through the library: two sessions on 127.0.0.1 (peer to peer, explicit endpoints)
//! carry messages in order and complete; a subscriber in a stopped process slows neither the
//! publisher nor a subscriber that keeps reading.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::{Duration, Instant};

use fapstream::zenoh::{Bus, BusConfig, Delivery};

use crate::common::{endpoint, start_sim};

/// Waits until `f` holds, up to `limit`.
fn eventually(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    f()
}

/// A numbered message of `len` bytes.
fn numbered(i: u64, len: usize) -> Vec<u8> {
    let mut m = vec![0xA5u8; len.max(8)];
    m[..8].copy_from_slice(&i.to_le_bytes());
    m
}

fn number(bytes: &[u8]) -> u64 {
    u64::from_le_bytes(bytes[..8].try_into().unwrap())
}

#[test]
fn messages_arrive_in_order_and_complete() {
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
    let publisher = publisher_bus.publisher("fapstream/order/frames").unwrap();
    // Wait until the subscription is known: a probe gets through.
    assert!(
        eventually(Duration::from_secs(10), || {
            let _ = publisher.put(numbered(u64::MAX, 64), 1);
            std::thread::sleep(Duration::from_millis(20));
            !got.lock().unwrap().is_empty()
        }),
        "no message got through in 10 s"
    );
    std::thread::sleep(Duration::from_millis(50));
    got.lock().unwrap().clear();
    // 2000 frame-sized messages at about 2 kHz (20 heads at 100 Hz).
    const N: u64 = 2000;
    let start = Instant::now();
    for i in 0..N {
        publisher.put(numbered(i, 120), 1).unwrap();
        let due = start + Duration::from_micros(500 * (i + 1));
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    assert!(
        eventually(Duration::from_secs(10), || got.lock().unwrap().len() as u64
            >= N),
        "{} of {N} arrived",
        got.lock().unwrap().len()
    );
    let got = got.lock().unwrap().clone();
    let want: Vec<u64> = (0..N).collect();
    assert_eq!(got, want, "messages out of order, lost or repeated");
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
    let publisher = publisher_bus.publisher("fapstream/slow/frames").unwrap();
    assert!(
        eventually(Duration::from_secs(10), || {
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
    assert!(i >= 6000, "only {i} puts in 3 s");
    // ...and the subscriber still reading heard most of it (a session blocked on the
    // stopped one would have delivered nothing more).
    assert!(
        heard >= i / 2,
        "the reading subscriber heard {heard} of {i}"
    );
}
