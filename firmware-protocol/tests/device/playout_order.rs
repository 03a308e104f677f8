//! Order through the playout buffer of [`Device`](fapstream_protocol::device::Device)
//! (`PROTOCOL.md` §11.2 P2): jittered, overtaking arrivals leave evenly and in sequence
//! order, and (a property test) the head never sees a reordered stream, whatever the jitter,
//! duplication and buffer pressure, with every arrival accounted for.

use fapstream_protocol::device::{ApplyOutcome, Device, Handled};

use super::playout::{DELAY, S, T0, drain, synced, timed};
use super::{device, hello};

/// A small deterministic generator (64-bit LCG) for the jitter.
fn jitter(state: &mut u64, below: u64) -> u64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*state >> 33) % below
}

/// Sends 100 frames meant for every 10 ms, each arriving 0..40 ms late (so many overtake
/// each other), to `d`, polling every 1 ms; returns the device times at which the head
/// applied each frame (as seen by the 1 ms polls) and the number of frames it applied.
fn stream_with_jitter<const P: usize>(d: &mut Device<64, P>, start: u64) -> (Vec<u64>, u32) {
    let mut state = 7;
    let mut arrivals: Vec<(u64, u16)> = (0..100u16)
        .map(|k| {
            let meant = start + 10_000 * u64::from(k);
            (meant + jitter(&mut state, 40_000), k + 1)
        })
        .collect();
    arrivals.sort();
    let mut applied_at = Vec::new();
    let mut last = d.head().last_applied_seq();
    let mut next = arrivals.iter().peekable();
    let mut t = start;
    // Until just after the last frame's due time (the watchdog would trip 100 ms later).
    while t < start + 1_150_000 {
        while let Some(&&(at, seq)) = next.peek()
            && at <= t
        {
            let meant = start + 10_000 * u64::from(seq - 1);
            d.handle(&timed(i32::from(seq), seq, meant), at);
            next.next();
        }
        drain(d, t);
        let now = d.head().last_applied_seq();
        if now != last {
            applied_at.push(t);
            last = now;
        }
        t += 1_000;
    }
    (applied_at, d.head().counters().frames_applied)
}

#[test]
fn jittered_arrivals_leave_evenly_and_in_order() {
    let start = T0 + 20_000;
    let mut d = synced::<16>(DELAY);
    let (applied_at, applied) = stream_with_jitter(&mut d, start);
    assert_eq!(applied, 100, "every frame applied");
    let c = d.head().counters();
    assert_eq!(
        (c.stale_dropped, c.out_of_order, c.watchdog_trips),
        (0, 0, 0)
    );
    assert_eq!(applied_at.len(), 100);
    // Each frame at its due time (meant + 100 ms), seen by the next 1 ms poll.
    for (k, at) in applied_at.iter().enumerate() {
        let due = start + 10_000 * k as u64 + u64::from(DELAY);
        assert_eq!(*at, due, "frame {k}");
    }
    let p = d.playout_counters();
    assert_eq!((p.released, p.stale_dropped, p.late_dropped), (100, 0, 0));

    // The same arrivals without a delay: overtaken frames are dropped as stale and the rest
    // are applied at the uneven arrival times.
    let mut direct = device();
    direct.handle(&hello(S), T0);
    let (direct_at, direct_applied) = stream_with_jitter(&mut direct, start);
    assert!(direct_applied < 100, "reordering costs frames on arrival");
    let gaps: Vec<u64> = direct_at.windows(2).map(|w| w[1] - w[0]).collect();
    let spread = gaps.iter().max().unwrap() - gaps.iter().min().unwrap();
    assert!(
        spread > 10_000,
        "arrival gaps spread {spread} µs: the jitter reaches the face"
    );
}

proptest::proptest! {
    /// Whatever the jitter, duplication and buffer pressure, the head never sees a stream
    /// message out of order (so it never drops one as stale or duplicate itself), and every
    /// arrival is accounted for: applied, held, or dropped by a counted playout rule.
    #[test]
    fn the_head_never_sees_a_reordered_stream(
        arrivals in proptest::collection::vec((0u64..60_000, proptest::bool::ANY), 20..80),
    ) {
        // Room for 4 only: the buffer overflows under the longer jitters (P5).
        let mut d = synced::<4>(50_000);
        let start = T0 + 10_000;
        let mut events: Vec<(u64, u16)> = Vec::new();
        for (k, (jitter, twice)) in arrivals.iter().enumerate() {
            let meant = start + 10_000 * k as u64;
            events.push((meant + jitter, k as u16));
            if *twice {
                events.push((meant + jitter / 2 + 5_000, k as u16));
            }
        }
        events.sort();
        let mut t = start;
        let mut next = events.iter().peekable();
        let end = start + 10_000 * arrivals.len() as u64 + 200_000;
        while t < end {
            while let Some(&&(at, seq)) = next.peek() && at <= t {
                let meant = start + 10_000 * u64::from(seq);
                let before = d.head().last_applied_seq();
                let h = d.handle(&timed(1, seq, meant), at);
                if let (Handled::Frame(ApplyOutcome::Applied), Some(b)) = (&h, before) {
                    proptest::prop_assert!(fapstream_protocol::message::seq_newer(seq, b));
                }
                next.next();
            }
            drain(&mut d, t);
            t += 1_000;
        }
        let head = d.head().counters();
        let p = d.playout_counters();
        proptest::prop_assert_eq!((head.stale_dropped, head.duplicates_dropped), (0, 0));
        proptest::prop_assert_eq!(head.frames_received, p.released);
        proptest::prop_assert_eq!(p.queued, p.released + d.playout_held() as u32);
        let offered = events.len() as u32;
        proptest::prop_assert_eq!(
            offered,
            p.queued + p.late_dropped + p.stale_dropped + p.duplicates_dropped
        );
        proptest::prop_assert_eq!(d.playout_held(), 0);
    }
}
