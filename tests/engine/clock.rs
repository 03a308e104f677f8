//! The clock on its own: evenly spaced absolute deadlines, and a stall skips ticks instead of
//! bursting them. Bounds are lenient (a shared 2-core machine); the bench prints real figures.

use std::time::Duration;

use fapstream::engine::{ClockConfig, LatencyHistogram, Ticker};
use fapstream::engine::{now_ns, prepare_clock_thread};

#[test]
fn ticks_follow_absolute_deadlines() {
    let cfg = ClockConfig::at(200.0);
    prepare_clock_thread(false, 0);
    let mut ticker = Ticker::start_now(&cfg);
    let t0 = ticker.t0();
    let lateness = LatencyHistogram::new();
    let mut last = None;
    let mut skipped = 0;
    for _ in 0..200 {
        let tick = ticker.wait();
        let woke = now_ns();
        // The deadline is t0 + n * 5 ms exactly: no drift, whatever the lateness.
        assert_eq!(tick.offset_ns, tick.index * 5_000_000);
        assert!(woke >= t0 + tick.offset_ns);
        lateness.record(tick.lateness_ns);
        skipped += tick.skipped;
        if let Some(prev) = last {
            assert!(tick.index > prev);
        }
        last = Some(tick.index);
    }
    let elapsed = now_ns() - t0;
    let last = last.unwrap();
    // 200 ticks take about 1 s (199 periods plus the last wake-up's lateness).
    assert!(
        (last + 1) * 5_000_000 <= elapsed + 5_000_000 && elapsed < 1_300_000_000,
        "200 ticks in {elapsed} ns (last index {last})"
    );
    assert!(skipped <= 20, "{skipped} ticks skipped on an idle clock");
    let p50 = lateness.percentile(0.5);
    assert!(p50 < 2_000_000, "median lateness {p50} ns");
}

#[test]
fn a_stall_skips_ticks_and_never_bursts() {
    let cfg = ClockConfig::at(1000.0);
    let mut ticker = Ticker::start_now(&cfg);
    for _ in 0..10 {
        ticker.wait();
    }
    std::thread::sleep(Duration::from_millis(30)); // the thread is busy for 30 periods
    let after = ticker.wait();
    assert!(after.skipped >= 20, "{after:?}");
    // The returned tick is the latest one due, so it is less than a period late...
    assert!(
        after.lateness_ns < 1_000_000 + 20_000_000,
        "late by {} ns",
        after.lateness_ns
    );
    // ...and the ticks after it keep the period: no catch-up burst.
    let start = now_ns();
    let mut n = 0;
    while now_ns() - start < 10_000_000 {
        ticker.wait();
        n += 1;
    }
    assert!(n <= 12, "{n} ticks in 10 ms after a stall at 1 kHz");
}
