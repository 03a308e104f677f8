use super::*;
use proptest::prelude::*;

/// A host clock that runs `skew_ppm` slower than the device's and wraps mod 2^32, and a
/// network whose delays are mostly long and jittery, sometimes quiet.
struct Sim {
    rng: u64,
    host_at_zero: i128,
    skew_ppm: i128,
}

impl Sim {
    fn new(seed: u64, skew_ppm: i128, device_start: u64, host_start: u32) -> Sim {
        let mut s = Sim {
            rng: seed | 1,
            host_at_zero: 0,
            skew_ppm,
        };
        s.host_at_zero = i128::from(host_start) - s.host_unwrapped(device_start);
        s
    }

    fn host_unwrapped(&self, device_us: u64) -> i128 {
        let d = i128::from(device_us);
        self.host_at_zero + d - d * self.skew_ppm / 1_000_000
    }

    fn host(&self, device_us: u64) -> u32 {
        self.host_unwrapped(device_us).rem_euclid(1 << 32) as u32
    }

    fn next(&mut self, below: u64) -> u64 {
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        self.rng % below
    }

    /// One exchange starting at device time `t1`: (reply, t4).
    fn exchange(&mut self, t1: u64) -> (TimeSyncReply, u64) {
        let quiet = self.next(2) == 0;
        let jitter = |s: &mut Sim| if quiet { s.next(100) } else { s.next(30_000) };
        let up = 400 + jitter(self);
        let down = 400 + jitter(self);
        let hold = 20 + self.next(2_000);
        let d2 = t1 + up;
        let d3 = d2 + hold;
        let reply = TimeSyncReply {
            device_send_us: t1,
            host_receive_us: self.host(d2),
            host_send_us: self.host(d3),
        };
        (reply, d3 + down)
    }
}

fn run<const W: usize>(
    sim: &mut Sim,
    sync: &mut TimeSync<W>,
    start: u64,
    rounds: u64,
    mut check: impl FnMut(&TimeSync<W>, &Sim, u64),
) {
    for i in 0..rounds {
        let t1 = start + i * 1_000_000;
        let req = sync.request(t1);
        let (reply, t4) = sim.exchange(req.device_send_us);
        let _ = sync.on_reply(&reply, t4);
        check(sync, sim, t4 + 500_000);
    }
}

#[test]
fn converges_under_jitter_with_wrapping_clocks() {
    let start = 10_000_000_000;
    for (seed, skew) in [(1u64, 80i128), (7, -120), (99, 0), (1234, 450)] {
        let mut sim = Sim::new(seed, skew, start, u32::MAX - 20_000_000);
        let mut sync = TimeSync::<16>::new(TimeSyncConfig::default());
        let mut worst = 0i64;
        let mut wrapped = false;
        run(&mut sim, &mut sync, start, 90, |sync, sim, now| {
            wrapped |= sim.host(now) < 1 << 31;
            if now < start + 16_000_000 {
                return;
            }
            let map = sync.clock_map(now).expect("synced");
            for ahead in [0u64, 100_000, 400_000] {
                let t = now + ahead;
                let got = map.host_to_device(sim.host(t), now);
                worst = worst.max((got as i64 - t as i64).abs());
                let back = map.device_to_host(t);
                let err = back.wrapping_sub(sim.host(t)) as i32;
                assert!(err.abs() < 400, "device_to_host off by {err}");
            }
        });
        assert!(wrapped, "the host clock wrapped during the run");
        assert!(
            worst < 150,
            "seed {seed} skew {skew}: worst error {worst} us"
        );
        let skew_ppb = sync.skew_ppb(start + 90_000_000);
        assert!(
            (i64::from(skew_ppb) - (skew as i64) * 1000).abs() < 10_000,
            "measured {skew_ppb} ppb for {skew} ppm"
        );
        assert!(sync.counters().samples > 60, "{:?}", sync.counters());
    }
}

#[test]
fn without_drift_correction_the_error_would_grow() {
    // The same run, but read the offset of the best sample alone: 450 ppm over a window of
    // seconds is far more than the corrected error above, so the correction is doing work.
    let start = 5_000_000;
    let mut sim = Sim::new(5, 450, start, 123);
    let mut sync = TimeSync::<8>::new(TimeSyncConfig::default());
    let mut worst_raw = 0i64;
    run(&mut sim, &mut sync, start, 40, |sync, sim, now| {
        if now < start + 16_000_000 {
            return;
        }
        let mut map = sync.clock_map(now).expect("synced");
        map.skew_ppb = 0;
        let t = now + 400_000;
        worst_raw = worst_raw.max((map.host_to_device(sim.host(t), now) as i64 - t as i64).abs());
    });
    assert!(worst_raw > 600, "uncorrected error only {worst_raw} us");
}

#[test]
fn offset_and_round_trip_of_one_exchange() {
    let mut sync = TimeSync::<4>::new(TimeSyncConfig::default());
    let req = sync.request(1_000_000);
    // Host clock = device - 250_000; 300 us up, 500 us down, held 100 us.
    let reply = TimeSyncReply {
        device_send_us: req.device_send_us,
        host_receive_us: 1_000_300 - 250_000,
        host_send_us: 1_000_400 - 250_000,
    };
    let s = sync.on_reply(&reply, 1_000_900).expect("sample");
    assert_eq!(s.rtt_us, 800);
    // True offset 250_000; the asymmetry (500 - 300) / 2 = 100 is the known NTP error.
    assert_eq!(s.offset_us, 250_100);
    assert_eq!(s.device_us, 1_000_450);
    let map = sync.clock_map(1_001_000).expect("map");
    assert_eq!(map.skew_ppb, 0);
    assert_eq!(map.host_to_device(2_000_000, 1_001_000), 2_250_100);
}

#[test]
fn replies_that_do_not_fit_are_discarded_and_counted() {
    let mut sync = TimeSync::<4>::new(TimeSyncConfig::default());
    let good = |t1| TimeSyncReply {
        device_send_us: t1,
        host_receive_us: 10,
        host_send_us: 20,
    };
    assert_eq!(sync.on_reply(&good(5), 100), Err(SyncReject::Unexpected));
    let r = sync.request(1000);
    assert_eq!(sync.on_reply(&good(999), 1100), Err(SyncReject::Unexpected));
    assert_eq!(
        sync.on_reply(&good(r.device_send_us), 999),
        Err(SyncReject::Inconsistent)
    );
    let r = sync.request(2000);
    assert!(sync.on_reply(&good(r.device_send_us), 2100).is_ok());
    assert_eq!(
        sync.on_reply(&good(r.device_send_us), 2100),
        Err(SyncReject::Unexpected),
        "duplicate"
    );
    let r = sync.request(3000);
    assert_eq!(
        sync.on_reply(&good(r.device_send_us), 3000 + 250_011),
        Err(SyncReject::RoundTripTooLong)
    );
    let r = sync.request(4000);
    let long_hold = TimeSyncReply {
        device_send_us: r.device_send_us,
        host_receive_us: 0,
        host_send_us: 5000,
    };
    assert_eq!(
        sync.on_reply(&long_hold, 4100),
        Err(SyncReject::Inconsistent)
    );
    let c = sync.counters();
    assert_eq!(
        (
            c.requests,
            c.samples,
            c.unexpected,
            c.rtt_too_long,
            c.inconsistent
        ),
        (4, 1, 3, 1, 2)
    );
}

#[test]
fn samples_expire_and_reset_forgets() {
    let cfg = TimeSyncConfig {
        sample_lifetime_us: 1_000_000,
        ..TimeSyncConfig::default()
    };
    let mut sync = TimeSync::<2>::new(cfg);
    assert_eq!(sync.clock_map(0), None);
    let r = sync.request(100);
    let reply = TimeSyncReply {
        device_send_us: r.device_send_us,
        host_receive_us: 7,
        host_send_us: 8,
    };
    sync.on_reply(&reply, 300).expect("sample");
    assert!(sync.clock_map(1_000_000).is_some());
    assert_eq!(sync.clock_map(1_000_201), None, "expired");
    sync.reset();
    assert_eq!(sync.clock_map(300), None);
}

#[test]
fn least_round_trip_wins_and_the_ring_keeps_w() {
    let mut sync = TimeSync::<3>::new(TimeSyncConfig::default());
    for (i, rtt) in [900u64, 100, 500, 700, 800].into_iter().enumerate() {
        let t1 = 1_000_000 * (i as u64 + 1);
        let r = sync.request(t1);
        let reply = TimeSyncReply {
            device_send_us: r.device_send_us,
            host_receive_us: 0,
            host_send_us: 0,
        };
        sync.on_reply(&reply, t1 + rtt).expect("sample");
    }
    // 100 was pushed out by the ring of 3; the best of 500, 700, 800 is 500.
    assert_eq!(sync.clock_map(5_000_000).map(|m| m.rtt_us), Some(500));
}

#[test]
fn mapping_is_wrap_safe() {
    let map = ClockMap {
        reference_device_us: 1 << 40,
        offset_us: 100,
        skew_ppb: 0,
        rtt_us: 0,
    };
    let now = (1u64 << 40) + 5;
    // The host timestamp 2^32 - 50 maps to just before a wrap of the low 32 bits.
    let host = map.device_to_host(now);
    assert_eq!(map.host_to_device(host, now), now);
    assert_eq!(
        map.host_to_device(host.wrapping_add(1_000), now),
        now + 1_000
    );
    assert_eq!(
        map.host_to_device(host.wrapping_sub(1_000), now),
        now - 1_000
    );
    assert_eq!(map.host_to_device(u32::MAX - 110, 0), 0, "saturates at 0");
    let drifting = ClockMap {
        skew_ppb: 1_000_000,
        ..map
    };
    assert_eq!(drifting.offset_at((1 << 40) + 1_000_000), 1100);
    assert_eq!(drifting.offset_at((1 << 40) - 1_000_000), 4_294_966_396);
    assert_eq!(drifting.offset_at(u64::MAX), 100u32.wrapping_add(4_294_967));
}

#[test]
fn body_codecs() {
    let req = TimeSyncRequest {
        device_send_us: 0x0102_0304_0506_0708,
    };
    let mut b = [0u8; 16];
    assert_eq!(req.encode_body(&mut b), Ok(8));
    assert_eq!(b[..8], [8, 7, 6, 5, 4, 3, 2, 1]);
    assert_eq!(TimeSyncRequest::decode_body(&b[..8]), Ok(req));
    assert_eq!(TimeSyncRequest::decode_body(&b[..7]), Err(Error::BadLength));
    assert_eq!(TimeSyncRequest::decode_body(&b[..9]), Err(Error::BadLength));
    assert_eq!(req.encode_body(&mut b[..7]), Err(Error::BufferTooSmall));
    let reply = TimeSyncReply {
        device_send_us: 42,
        host_receive_us: u32::MAX - 10,
        host_send_us: 20,
    };
    assert_eq!(reply.hold_us(), 31);
    assert_eq!(reply.encode_body(&mut b), Ok(16));
    assert_eq!(TimeSyncReply::decode_body(&b), Ok(reply));
    assert_eq!(TimeSyncReply::decode_body(&b[..15]), Err(Error::BadLength));
    let bad = TimeSyncReply {
        host_send_us: 1_000_001,
        host_receive_us: 0,
        ..reply
    };
    assert_eq!(
        bad.encode_body(&mut b),
        Err(Error::InvalidField("host_send_us"))
    );
    b[12..16].copy_from_slice(&1_000_001u32.to_le_bytes());
    b[8..12].copy_from_slice(&0u32.to_le_bytes());
    assert_eq!(
        TimeSyncReply::decode_body(&b),
        Err(Error::InvalidField("host_send_us"))
    );
}

proptest! {
    #[test]
    fn decoders_never_panic_and_round_trip(bytes in proptest::collection::vec(any::<u8>(), 0..40)) {
        if let Ok(r) = TimeSyncRequest::decode_body(&bytes) {
            let mut b = [0u8; 8];
            prop_assert_eq!(r.encode_body(&mut b), Ok(8));
            prop_assert_eq!(&b[..], &bytes[..]);
        }
        if let Ok(r) = TimeSyncReply::decode_body(&bytes) {
            let mut b = [0u8; 16];
            prop_assert_eq!(r.encode_body(&mut b), Ok(16));
            prop_assert_eq!(&b[..], &bytes[..]);
        }
    }

    #[test]
    fn estimator_never_panics(
        replies in proptest::collection::vec((any::<u64>(), any::<u32>(), any::<u32>(), any::<u64>()), 0..20),
        cfg in (any::<u32>(), any::<u64>(), any::<u32>(), any::<u64>()),
    ) {
        let mut sync = TimeSync::<4>::new(TimeSyncConfig {
            max_rtt_us: cfg.0,
            sample_lifetime_us: cfg.1,
            max_skew_ppm: cfg.2,
            min_skew_span_us: cfg.3,
        });
        for (t1, t2, t3, t4) in replies {
            sync.request(t1);
            let _ = sync.on_reply(&TimeSyncReply { device_send_us: t1, host_receive_us: t2, host_send_us: t3 }, t4);
            if let Some(m) = sync.clock_map(t4) {
                let _ = m.host_to_device(t2, t4);
                let _ = m.device_to_host(t4);
            }
        }
    }
}
