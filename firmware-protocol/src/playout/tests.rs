extern crate std;
use std::vec::Vec;

use super::*;
use proptest::prelude::*;

/// Host clock = device clock - 1_000_000 (mod 2^32).
fn map() -> ClockMap {
    ClockMap {
        reference_device_us: 0,
        offset_us: 1_000_000,
        skew_ppb: 0,
        rtt_us: 0,
    }
}

fn host(device_us: u64) -> u32 {
    map().device_to_host(device_us)
}

fn config(delay_us: u32) -> PlayoutConfig {
    PlayoutConfig {
        delay_us,
        ..PlayoutConfig::default()
    }
}

fn drain<const N: usize>(b: &mut PlayoutBuffer<u32, N>, now: u64) -> Vec<(u16, u64, u32)> {
    let mut out = Vec::new();
    while let Some(r) = b.pop_due(now) {
        out.push((r.seq, r.due_us, r.payload));
    }
    out
}

#[test]
fn frames_leave_at_their_due_time_in_order() {
    let mut b = PlayoutBuffer::<u32, 8>::new(config(100_000));
    let m = map();
    // Frames meant for device times 10_000_000 + k*20 ms arrive with jitter, before due.
    let arrivals = [
        (0u16, 0u64, 30_000u64),
        (1, 20_000, 45_000),
        (2, 40_000, 41_000),
    ];
    for (seq, meant, arrives) in arrivals {
        let now = 10_000_000 + arrives;
        let got = b.push(seq, host(10_000_000 + meant), u32::from(seq), now, Some(&m));
        assert_eq!(
            got,
            Pushed::Queued {
                due_us: 10_100_000 + meant
            }
        );
    }
    assert_eq!(b.next_due(), Some(10_100_000));
    assert!(drain(&mut b, 10_099_999).is_empty());
    assert_eq!(drain(&mut b, 10_100_000), [(0, 10_100_000, 0)]);
    assert_eq!(
        drain(&mut b, 10_200_000),
        [(1, 10_120_000, 1), (2, 10_140_000, 2)]
    );
    assert_eq!(b.counters().released, 3);
    assert!(b.is_empty());
}

#[test]
fn out_of_order_arrivals_leave_in_sequence_order() {
    let mut b = PlayoutBuffer::<u32, 8>::new(config(50_000));
    let m = map();
    let now = 5_000_000;
    for seq in [3u16, 1, 2] {
        b.push(seq, host(now + u64::from(seq) * 1000), 0, now, Some(&m));
    }
    let order: Vec<u16> = drain(&mut b, now + 1_000_000).iter().map(|r| r.0).collect();
    assert_eq!(order, [1, 2, 3]);
    // A frame older than the last released is stale; a held one's twin is a duplicate.
    assert_eq!(b.push(2, host(now), 0, now, Some(&m)), Pushed::DroppedStale);
    assert!(matches!(
        b.push(9, host(now), 0, now, Some(&m)),
        Pushed::Queued { .. }
    ));
    assert_eq!(
        b.push(9, host(now), 0, now, Some(&m)),
        Pushed::DroppedDuplicate
    );
    let c = b.counters();
    assert_eq!((c.stale_dropped, c.duplicates_dropped), (1, 1));
}

#[test]
fn sequence_order_survives_the_wrap() {
    let mut b = PlayoutBuffer::<u32, 8>::new(config(0));
    for seq in [1u16, 65535, 0, 65534] {
        b.push(seq, 0, 0, 100, None);
    }
    let order: Vec<u16> = drain(&mut b, 100).iter().map(|r| r.0).collect();
    assert_eq!(order, [65534, 65535, 0, 1]);
}

#[test]
fn late_frames_within_tolerance_go_at_once_later_ones_are_dropped() {
    let cfg = PlayoutConfig {
        delay_us: 10_000,
        late_tolerance_us: 5_000,
        max_ahead_us: 1_000_000,
    };
    let mut b = PlayoutBuffer::<u32, 4>::new(cfg);
    let m = map();
    let now = 2_000_000;
    // Meant for now - 12 ms: due now - 2 ms, late by 2 ms: released at once.
    assert_eq!(
        b.push(1, host(now - 12_000), 1, now, Some(&m)),
        Pushed::Queued { due_us: now }
    );
    // Meant for now - 16 ms: due now - 6 ms, late by 6 ms > 5 ms: dropped.
    assert_eq!(
        b.push(2, host(now - 16_000), 2, now, Some(&m)),
        Pushed::DroppedLate
    );
    assert_eq!(drain(&mut b, now), [(1, now, 1)]);
    let c = b.counters();
    assert_eq!((c.late_released, c.late_dropped, c.queued), (1, 1, 1));
}

#[test]
fn overflow_forces_the_oldest_out_and_nothing_is_lost() {
    let mut b = PlayoutBuffer::<u32, 2>::new(config(100_000));
    let m = map();
    let now = 1_000_000;
    b.push(1, host(now), 1, now, Some(&m));
    b.push(2, host(now), 2, now, Some(&m));
    match b.push(3, host(now), 3, now, Some(&m)) {
        Pushed::Overflow { forced, .. } => assert_eq!((forced.seq, forced.payload), (1, 1)),
        other => panic!("{other:?}"),
    }
    assert_eq!(b.len(), 2);
    assert_eq!(b.last_released(), Some(1));
    assert_eq!(b.counters().overflow_forced, 1);
    let rest: Vec<u16> = drain(&mut b, now + 100_000).iter().map(|r| r.0).collect();
    assert_eq!(rest, [2, 3]);
    let mut none = PlayoutBuffer::<u32, 0>::new(config(0));
    assert!(matches!(
        none.push(1, 0, 7, 5, None),
        Pushed::Overflow {
            forced: Released { payload: 7, .. },
            ..
        }
    ));
    assert!(none.pop_due(u64::MAX).is_none());
}

#[test]
fn unsynced_frames_are_due_the_delay_after_arrival_and_far_ones_pulled_in() {
    let mut b = PlayoutBuffer::<u32, 4>::new(config(100_000));
    assert_eq!(
        b.push(1, 12345, 0, 777, None),
        Pushed::Queued { due_us: 100_777 }
    );
    let m = map();
    let now = 3_000_000;
    // Host stamp 10 s in the future: pulled in to now + 2 s.
    assert_eq!(
        b.push(2, host(now + 10_000_000), 0, now, Some(&m)),
        Pushed::Queued {
            due_us: now + 2_000_000
        }
    );
    let c = b.counters();
    assert_eq!((c.unsynced, c.pulled_in), (1, 1));
    assert_eq!(b.clear(), 2);
    assert!(b.is_empty() && b.last_released().is_none());
    assert_eq!(b.counters().cleared, 2);
}

#[test]
fn device_side_jitter_is_absorbed() {
    // 60 Hz frames with 0..40 ms arrival jitter and a 50 ms delay: every frame leaves at
    // exactly meant + delay, evenly spaced, none late.
    let mut b = PlayoutBuffer::<u32, 8>::new(config(50_000));
    let m = map();
    let mut rng = 12345u64;
    let mut out = Vec::new();
    let mut pending: Vec<(u64, u16)> = (0..120u16)
        .map(|i| {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let meant = 1_000_000 + u64::from(i) * 16_667;
            (meant + (rng >> 33) % 40_000, i)
        })
        .collect();
    pending.sort();
    let mut now = 1_000_000;
    let mut next = pending.iter().peekable();
    while now < 4_000_000 {
        while let Some(&&(arrive, i)) = next.peek() {
            if arrive > now {
                break;
            }
            let meant = 1_000_000 + u64::from(i) * 16_667;
            b.push(i, host(meant), u32::from(i), now, Some(&m));
            next.next();
        }
        for r in drain(&mut b, now) {
            out.push((r.0, r.1, now));
        }
        now += 1_000;
    }
    assert_eq!(out.len(), 120);
    for (k, (seq, due, at)) in out.iter().enumerate() {
        assert_eq!(usize::from(*seq), k);
        assert_eq!(*due, 1_050_000 + k as u64 * 16_667);
        assert!(at - due < 1_000, "released {} us after due", at - due);
    }
    assert_eq!(b.counters().late_released + b.counters().late_dropped, 0);
}

proptest! {
    #[test]
    fn releases_are_strictly_newer_and_never_panic(
        ops in proptest::collection::vec((any::<u16>(), any::<u32>(), 0u64..100_000, any::<bool>()), 0..80),
    ) {
        let mut b = PlayoutBuffer::<u16, 4>::new(PlayoutConfig::default());
        let m = map();
        let mut now = 0u64;
        let mut last: Option<u16> = None;
        for (seq, ts, step, synced) in ops {
            now += step;
            let forced = match b.push(seq, ts, seq, now, synced.then_some(&m)) {
                Pushed::Overflow { forced, .. } => Some(forced),
                _ => None,
            };
            for r in forced.into_iter().chain(core::iter::from_fn(|| b.pop_due(now))) {
                if let Some(l) = last {
                    prop_assert!(seq_newer(r.seq, l), "{} after {}", r.seq, l);
                }
                last = Some(r.seq);
            }
            prop_assert!(b.len() <= 4);
        }
    }
}
