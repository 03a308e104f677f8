//! Sequence numbers through the device core: wrap-around, duplicates, stale frames, gaps.

use fapstream_protocol::FapValues;
use fapstream_protocol::device::{
    ApplyOutcome, ChannelConfig, Counters, FapTerms, Head, HeadConfig, SlewLimits, TravelRange,
};
use fapstream_protocol::message::{SeqOrder, seq_newer, seq_order};

fn head() -> Head<4> {
    let channel = ChannelConfig::new(
        FapTerms::one(3),
        TravelRange::new(1000.0, 1500.0, 2000.0),
        SlewLimits::new(1000.0, 10_000.0),
    );
    Head::new(&[channel], HeadConfig::default()).expect("valid calibration")
}

fn frame(open_jaw: i32) -> FapValues {
    let mut f = FapValues::default();
    f.set(3, open_jaw);
    f
}

/// Frames 10 ms apart, so the watchdog never interferes.
fn offer(h: &mut Head<4>, seq: u16, value: i32, t_ms: u64) -> ApplyOutcome {
    h.apply(seq, (t_ms * 1000) as u32, &frame(value), t_ms * 1000)
}

fn invariant(c: &Counters) {
    let sum = c
        .frames_applied
        .wrapping_add(c.stale_dropped)
        .wrapping_add(c.duplicates_dropped)
        .wrapping_add(c.ignored_estop)
        .wrapping_add(c.ignored_parked);
    assert_eq!(c.frames_received, sum, "{c:?}");
}

#[test]
fn serial_number_arithmetic() {
    assert!(seq_newer(0, 65535));
    assert!(seq_newer(1, 65535));
    assert!(seq_newer(100, 65500));
    assert!(!seq_newer(65535, 0));
    assert!(!seq_newer(65500, 100));
    assert_eq!(seq_order(42, 42), SeqOrder::Duplicate);
    assert_eq!(seq_order(32767, 0), SeqOrder::Newer { skipped: 32766 });
    // Exactly half-way is ambiguous: treated as older, never applied.
    assert_eq!(seq_order(32768, 0), SeqOrder::Older);
    assert_eq!(seq_order(0, 32768), SeqOrder::Older);
    for last in [0u16, 1, 1000, 32767, 32768, 65534, 65535] {
        for step in [1u16, 2, 100, 32767] {
            let next = last.wrapping_add(step);
            assert!(seq_newer(next, last), "{next} after {last}");
            assert!(!seq_newer(last, next), "{last} after {next}");
        }
    }
}

#[test]
fn wrap_around_is_newer_and_old_frames_after_wrap_are_stale() {
    let mut h = head();
    assert_eq!(offer(&mut h, 65534, 10, 0), ApplyOutcome::Applied);
    assert_eq!(offer(&mut h, 65535, 20, 10), ApplyOutcome::Applied);
    assert_eq!(offer(&mut h, 0, 30, 20), ApplyOutcome::Applied);
    assert_eq!(h.last_applied_seq(), Some(0));
    assert_eq!(h.held_fap(3), Some(30));
    // Late deliveries from before the wrap are stale and change nothing.
    assert_eq!(offer(&mut h, 65535, 999, 25), ApplyOutcome::Stale);
    assert_eq!(offer(&mut h, 65000, 999, 26), ApplyOutcome::Stale);
    assert_eq!(offer(&mut h, 32768, 999, 27), ApplyOutcome::Stale);
    assert_eq!(h.held_fap(3), Some(30));
    assert_eq!(h.channels()[0].target(), 1530.0);
    assert_eq!(offer(&mut h, 1, 40, 30), ApplyOutcome::Applied);
    let c = h.counters();
    assert_eq!(c.frames_applied, 4);
    assert_eq!(c.stale_dropped, 3);
    assert_eq!(c.out_of_order, 0);
    invariant(&c);
}

#[test]
fn duplicates_are_ignored_and_counted() {
    let mut h = head();
    assert_eq!(offer(&mut h, 7, 100, 0), ApplyOutcome::Applied);
    assert_eq!(offer(&mut h, 7, -400, 10), ApplyOutcome::Duplicate);
    assert_eq!(offer(&mut h, 7, -400, 20), ApplyOutcome::Duplicate);
    assert_eq!(h.held_fap(3), Some(100));
    assert_eq!(h.channels()[0].target(), 1600.0);
    let c = h.counters();
    assert_eq!(c.duplicates_dropped, 2);
    assert_eq!(c.frames_received, 3);
    invariant(&c);
}

#[test]
fn gaps_count_as_out_of_order_and_missed() {
    let mut h = head();
    assert_eq!(offer(&mut h, 65530, 0, 0), ApplyOutcome::Applied);
    // 65531..=65535 and 0..=3 lost: 9 numbers jumped over, across the wrap.
    assert_eq!(offer(&mut h, 4, 0, 10), ApplyOutcome::Applied);
    assert_eq!(offer(&mut h, 5, 0, 20), ApplyOutcome::Applied);
    // One late frame from the gap arrives: stale.
    assert_eq!(offer(&mut h, 2, 0, 30), ApplyOutcome::Stale);
    let c = h.counters();
    assert_eq!(c.out_of_order, 1);
    assert_eq!(c.frames_missed, 9);
    assert_eq!(c.stale_dropped, 1);
    invariant(&c);
}

#[test]
fn long_run_through_several_wraps() {
    let mut h = head();
    let mut seq = 60_000u16;
    for i in 0..140_000u64 {
        // Every 97th frame is sent twice, every 89th arrives again 3 frames later.
        let t = i * 10;
        assert_eq!(offer(&mut h, seq, 1, t), ApplyOutcome::Applied, "seq {seq}");
        if i % 97 == 0 {
            assert_eq!(offer(&mut h, seq, 1, t), ApplyOutcome::Duplicate);
        }
        if i % 89 == 0 && i > 3 {
            assert_eq!(
                offer(&mut h, seq.wrapping_sub(3), 1, t),
                ApplyOutcome::Stale
            );
        }
        seq = seq.wrapping_add(1);
    }
    let c = h.counters();
    assert_eq!(c.frames_applied, 140_000);
    assert_eq!(c.duplicates_dropped, 140_000u32.div_ceil(97));
    assert_eq!(c.out_of_order, 0);
    assert_eq!(c.watchdog_trips, 0);
    invariant(&c);
}

#[test]
fn reset_sequence_accepts_a_restarted_sender() {
    let mut h = head();
    assert_eq!(offer(&mut h, 10_000, 1, 0), ApplyOutcome::Applied);
    assert_eq!(offer(&mut h, 0, 2, 10), ApplyOutcome::Stale);
    h.reset_sequence();
    assert_eq!(offer(&mut h, 0, 2, 20), ApplyOutcome::Applied);
    assert_eq!(h.last_applied_seq(), Some(0));
}

#[test]
fn gaps_in_the_stream_space_are_counted() {
    // The stream (FapFrame, ChannelTargets) has a sequence space of its own (PROTOCOL.md
    // §2): every number jumped over is a lost or late stream message.
    let mut h = head();
    assert_eq!(offer(&mut h, 100, 1, 0), ApplyOutcome::Applied);
    assert_eq!(offer(&mut h, 101, 1, 10), ApplyOutcome::Applied);
    assert_eq!(h.counters().out_of_order, 0);
    assert_eq!(h.counters().frames_missed, 0);
    assert_eq!(offer(&mut h, 104, 1, 20), ApplyOutcome::Applied);
    assert_eq!(h.counters().out_of_order, 1);
    assert_eq!(h.counters().frames_missed, 2);
    // A late frame is then stale, and no further gap.
    assert_eq!(offer(&mut h, 103, 1, 30), ApplyOutcome::Stale);
    assert_eq!(h.counters().frames_missed, 2);
    invariant(&h.counters());
}
