//! The head: mapping (single FAP, weighted sums, inversion, clamping), hold semantics,
//! calibration validation, the watchdog, emergency stop, parking and tick independence.

use fapstream_protocol::FapValues;
use fapstream_protocol::device::{
    ApplyOutcome, CalibrationError, Channel, ChannelConfig, ChannelError, DeviceCommand, FapTerm,
    FapTerms, Field, Head, HeadConfig, MAX_TERMS, Mode, SlewLimits, TravelRange,
};

const MS: u64 = 1000;

fn jaw() -> ChannelConfig {
    ChannelConfig::new(
        FapTerms::one(3),
        TravelRange::new(1000.0, 1200.0, 2000.0),
        SlewLimits::new(2000.0, 20_000.0),
    )
    .with_gain(0.5)
}

fn smile_left() -> ChannelConfig {
    let terms = FapTerms::new(&[
        FapTerm {
            fap: 12,
            weight: 0.6,
        },
        FapTerm {
            fap: 59,
            weight: 0.4,
        },
    ])
    .expect("two terms");
    ChannelConfig::new(
        terms,
        TravelRange::new(1000.0, 1500.0, 2000.0),
        SlewLimits::new(1000.0, 5000.0),
    )
    .with_inverted(true)
}

fn brow() -> ChannelConfig {
    ChannelConfig::new(
        FapTerms::one(31),
        TravelRange::new(-45.0, 0.0, 45.0),
        SlewLimits::new(90.0, 360.0),
    )
    .with_gain(2.0)
}

fn head() -> Head<8> {
    Head::new(&[jaw(), smile_left(), brow()], HeadConfig::default()).expect("valid")
}

fn frame(values: &[(usize, i32)]) -> FapValues {
    let mut f = FapValues::default();
    for &(fap, v) in values {
        f.set(fap, v);
    }
    f
}

fn targets<const N: usize>(h: &Head<N>) -> Vec<f32> {
    h.channels().iter().map(Channel::target).collect()
}

/// Checks the limits of every channel between two snapshots `dt` seconds apart.
fn check_limits(before: &[Channel], after: &[Channel], dt: f32) {
    for (i, (a, b)) in before.iter().zip(after).enumerate() {
        let lim = a.config().limits;
        let range = a.config().range;
        let slack = 1e-4 * lim.max_velocity + 1e-3;
        assert!(
            b.velocity().abs() <= lim.max_velocity + slack,
            "ch {i}: {b:?}"
        );
        assert!(
            (b.velocity() - a.velocity()).abs() <= lim.max_acceleration * dt * 1.001 + slack,
            "ch {i}: velocity {} -> {} in {dt} s",
            a.velocity(),
            b.velocity()
        );
        assert!(
            (b.position() - a.position()).abs() <= lim.max_velocity * dt * 1.0001 + 0.05,
            "ch {i}: position {} -> {} in {dt} s",
            a.position(),
            b.position()
        );
        assert!(
            b.position() >= range.min && b.position() <= range.max,
            "ch {i}: {b:?}"
        );
    }
}

/// Streams `frames` frames at `period` from `t0` with sequence numbers from `seq0`,
/// ticking every `tick` in between; returns the time after the last frame.
fn stream(
    h: &mut Head<8>,
    seq0: u16,
    t0: u64,
    frames: u16,
    period: u64,
    tick: u64,
    f: &FapValues,
) -> u64 {
    let mut t = t0;
    for k in 0..frames {
        assert_eq!(
            h.apply(seq0.wrapping_add(k), t as u32, f, t),
            ApplyOutcome::Applied
        );
        let end = t + period;
        while t + tick <= end {
            t += tick;
            h.tick(t);
        }
        t = end;
    }
    t
}

#[test]
fn single_weighted_inverted_and_clamped_targets() {
    let mut h = head();
    h.apply(1, 0, &frame(&[(3, 400), (12, 100), (59, 200), (31, 10)]), 0);
    // jaw: 1200 + 0.5*400; smile: 1500 + (0.6*100 + 0.4*200) = 1640, mirrored about 1500;
    // brow: 0 + 2*10.
    assert_eq!(targets(&h), vec![1400.0, 1360.0, 20.0]);
    h.apply(2, 0, &frame(&[(3, 10_000), (12, -5000), (31, -100)]), 1);
    // Clamped: jaw 6200 -> 2000; smile 1500 + (-3000 + 80) = -1420, mirrored 4420 -> 2000;
    // brow -200 -> -45.
    assert_eq!(targets(&h), vec![2000.0, 2000.0, -45.0]);
    h.apply(3, 0, &frame(&[(3, -1000), (12, 5000)]), 2);
    assert_eq!(targets(&h), vec![1000.0, 1000.0, -45.0]);
    // An overflow of f32 clamps instead of producing garbage.
    let mut huge = Head::<1>::new(&[jaw().with_gain(1e38)], HeadConfig::default()).expect("ok");
    huge.apply(1, 0, &frame(&[(3, i32::MAX)]), 0);
    assert_eq!(huge.channels()[0].target(), 2000.0);
    huge.apply(2, 0, &frame(&[(3, i32::MIN)]), 1);
    assert_eq!(huge.channels()[0].target(), 1000.0);
}

#[test]
fn fap_outside_the_mask_holds_its_last_value() {
    let mut h = head();
    h.apply(1, 0, &frame(&[(3, 400), (12, 100), (59, 200)]), 0);
    // The brow's FAP was never sent: it rests at neutral.
    assert_eq!(h.channels()[2].target(), 0.0);
    assert_eq!(h.held_fap(31), None);
    // Only FAP 59 changes: FAP 3 and 12 keep their values.
    h.apply(2, 0, &frame(&[(59, 0)]), 1);
    assert_eq!(h.held_fap(3), Some(400));
    assert_eq!(h.held_fap(12), Some(100));
    assert_eq!(h.held_fap(59), Some(0));
    assert_eq!(targets(&h), vec![1400.0, 1440.0, 0.0]);
    // A frame with only FAP 1 and 2 (structured) changes no target but feeds the watchdog.
    let mut f = FapValues::default();
    f.mask.set(1, true);
    f.mask.set(2, true);
    assert_eq!(h.apply(3, 0, &f, 2), ApplyOutcome::Applied);
    assert_eq!(targets(&h), vec![1400.0, 1440.0, 0.0]);
}

#[test]
fn unknown_terms_of_a_weighted_sum_count_as_zero() {
    let mut h = head();
    h.apply(1, 0, &frame(&[(12, 100)]), 0);
    // 1500 + 0.6 * 100 = 1560, mirrored: 1440.
    assert_eq!(h.channels()[1].target(), 1440.0);
    assert_eq!(h.channels()[0].target(), 1200.0);
}

#[test]
fn calibration_errors_are_typed() {
    let cfg = HeadConfig::default();
    let err = |c: ChannelConfig| match Head::<4>::new(&[jaw(), c], cfg) {
        Err(CalibrationError::Channel { index: 1, error }) => error,
        other => panic!("expected a channel 1 error, got {other:?}"),
    };
    let mut c = jaw();
    c.range.min = 1300.0;
    assert_eq!(
        err(c),
        ChannelError::RangeOrder {
            min: 1300.0,
            neutral: 1200.0,
            max: 2000.0
        }
    );
    let mut c = jaw();
    c.range.max = 1100.0;
    assert!(matches!(err(c), ChannelError::RangeOrder { .. }));
    let mut c = jaw();
    c.gain = f32::NAN;
    assert_eq!(err(c), ChannelError::NotFinite { field: Field::Gain });
    let mut c = jaw();
    c.offset = f32::INFINITY;
    assert_eq!(
        err(c),
        ChannelError::NotFinite {
            field: Field::Offset
        }
    );
    let mut c = jaw();
    c.range.neutral = f32::NAN;
    assert_eq!(
        err(c),
        ChannelError::NotFinite {
            field: Field::Neutral
        }
    );
    let mut c = jaw();
    c.limits.max_velocity = 0.0;
    assert_eq!(
        err(c),
        ChannelError::NonPositiveLimit {
            field: Field::MaxVelocity,
            value: 0.0
        }
    );
    let mut c = jaw();
    c.limits.max_acceleration = -5.0;
    assert_eq!(
        err(c),
        ChannelError::NonPositiveLimit {
            field: Field::MaxAcceleration,
            value: -5.0
        }
    );
    let mut c = jaw();
    c.limits.max_acceleration = f32::INFINITY;
    assert_eq!(
        err(c),
        ChannelError::NotFinite {
            field: Field::MaxAcceleration
        }
    );
    for fap in [0u8, 1, 2, 69, 255] {
        let c = ChannelConfig {
            terms: FapTerms::one(fap),
            ..jaw()
        };
        assert_eq!(err(c), ChannelError::FapOutOfRange { term: 0, fap });
    }
    let terms = FapTerms::new(&[
        FapTerm {
            fap: 3,
            weight: 1.0,
        },
        FapTerm {
            fap: 4,
            weight: f32::NAN,
        },
    ])
    .expect("two terms");
    assert_eq!(
        err(ChannelConfig { terms, ..jaw() }),
        ChannelError::NotFinite {
            field: Field::Weight { term: 1 }
        }
    );
    let five = [FapTerm {
        fap: 3,
        weight: 1.0,
    }; MAX_TERMS + 1];
    assert_eq!(
        FapTerms::new(&five),
        Err(ChannelError::TooManyTerms { count: 5 })
    );
    assert_eq!(FapTerms::new(&[]), Err(ChannelError::NoTerms));
    assert_eq!(
        Head::<4>::new(&[], cfg).err(),
        Some(CalibrationError::NoChannels)
    );
    assert_eq!(
        Head::<2>::new(&[jaw(), jaw(), jaw()], cfg).err(),
        Some(CalibrationError::TooManyChannels {
            count: 3,
            capacity: 2
        })
    );
    // Messages name the channel and the field.
    let mut c = jaw();
    c.limits.max_velocity = -1.0;
    let e = Head::<4>::new(&[jaw(), c], cfg).expect_err("invalid");
    assert_eq!(
        e.to_string(),
        "channel 1: limits.max_velocity must be > 0 (got -1)"
    );
    // min == neutral == max is a valid (fixed) channel.
    let mut c = jaw();
    c.range = TravelRange::new(1500.0, 1500.0, 1500.0);
    assert!(c.validate().is_ok());
}

#[test]
fn watchdog_ramps_every_channel_to_neutral_and_counts_a_trip() {
    let mut h = head();
    assert_eq!(h.watchdog_timeout_us(), 120 * MS);
    // Drive every channel to an extreme at 25 frames/s for 2 s.
    let f = frame(&[(3, 10_000), (12, -5000), (31, 100)]);
    let t_last_frame_end = stream(&mut h, 100, 0, 50, 40 * MS, 5 * MS, &f);
    let last_frame = t_last_frame_end - 40 * MS;
    let at = |h: &Head<8>| h.positions().collect::<Vec<_>>();
    assert_eq!(at(&h), vec![2000.0, 2000.0, 45.0]);
    // Silence: no trip before the deadline, one trip at it.
    let deadline = last_frame + 120 * MS;
    let mut t = t_last_frame_end;
    while t + MS < deadline {
        t += MS;
        assert_eq!(h.tick(t), Mode::Following, "at {t}");
    }
    assert_eq!(at(&h), vec![2000.0, 2000.0, 45.0]);
    assert_eq!(h.tick(deadline), Mode::Watchdog);
    assert_eq!(h.counters().watchdog_trips, 1);
    assert_eq!(targets(&h), vec![1200.0, 1500.0, 0.0]);
    // The ramp respects every channel's limits and ends exactly at neutral.
    let mut before = h.channels().to_vec();
    let step = 7 * MS;
    for _ in 0..300 {
        t += step;
        h.tick(t);
        check_limits(&before, h.channels(), step as f32 * 1e-6);
        before = h.channels().to_vec();
    }
    assert_eq!(at(&h), vec![1200.0, 1500.0, 0.0]);
    assert!(h.channels().iter().all(|c| c.velocity() == 0.0));
    // More silence does not count more trips.
    h.tick(t + 10_000 * MS);
    assert_eq!(h.counters().watchdog_trips, 1);
    // A new frame resumes following, even from a restarted sender (lower sequence number):
    // the trip cleared the sequence history and the held FAPs.
    t += 10_000 * MS;
    assert_eq!(h.apply(3, 0, &frame(&[(3, 400)]), t), ApplyOutcome::Applied);
    assert_eq!(h.mode(), Mode::Following);
    assert_eq!(targets(&h), vec![1400.0, 1500.0, 0.0]);
    assert_eq!(h.held_fap(12), None);
}

#[test]
fn watchdog_timeout_rules() {
    let mut h = head();
    assert_eq!(h.watchdog_timeout_us(), 120 * MS);
    h.set_frame_rate_hz(60);
    assert_eq!(h.watchdog_timeout_us(), 100 * MS);
    h.set_frame_rate_hz(10);
    assert_eq!(h.watchdog_timeout_us(), 300 * MS);
    h.set_frame_rate_hz(0);
    assert_eq!(h.watchdog_timeout_us(), 300 * MS);
    h.command(DeviceCommand::SetWatchdogTimeout { ms: 10 }, 0);
    assert_eq!(h.watchdog_timeout_us(), 100 * MS);
    h.command(DeviceCommand::SetWatchdogTimeout { ms: 500 }, 0);
    assert_eq!(h.watchdog_timeout_us(), 500 * MS);
    assert_eq!(h.status().watchdog_timeout_ms, 500);
    h.command(DeviceCommand::SetWatchdogTimeout { ms: u32::MAX }, 0);
    assert_eq!(h.watchdog_timeout_us(), 60_000 * MS);
    let cfg = HeadConfig {
        frame_period_us: 16_667,
        watchdog_timeout_ms: Some(0),
    };
    let h2 = Head::<8>::new(&[jaw()], cfg).expect("valid");
    assert_eq!(h2.watchdog_timeout_us(), 100 * MS);
    // A 500 ms timeout: frames 400 ms apart never trip it, 600 ms apart do.
    h.command(DeviceCommand::SetWatchdogTimeout { ms: 500 }, 0);
    let f = frame(&[(3, 400)]);
    for k in 0..10u16 {
        h.apply(k, 0, &f, u64::from(k) * 400 * MS);
    }
    assert_eq!(h.counters().watchdog_trips, 0);
    h.apply(10, 0, &f, 9 * 400 * MS + 600 * MS);
    assert_eq!(h.counters().watchdog_trips, 1);
    assert_eq!(h.mode(), Mode::Following);
}

#[test]
fn emergency_stop_holds_until_resumed() {
    let mut h = head();
    let f = frame(&[(3, 10_000), (12, -5000), (31, 100)]);
    h.apply(1, 0, &f, 0);
    h.tick(50 * MS);
    let frozen: Vec<f32> = h.positions().collect();
    assert!(h.channels().iter().all(|c| c.velocity() != 0.0), "moving");
    assert_eq!(
        h.command(DeviceCommand::EmergencyStop, 50 * MS),
        Mode::EmergencyStop
    );
    assert!(h.channels().iter().all(|c| c.velocity() == 0.0));
    // Frames are counted and not applied; GoNeutral cannot leave the stop; time passes
    // far beyond the watchdog timeout and nothing moves.
    let g = frame(&[(3, -10_000)]);
    for k in 0..20u16 {
        let t = (100 + 40 * u64::from(k)) * MS;
        assert_eq!(h.apply(2 + k, 0, &g, t), ApplyOutcome::EmergencyStopped);
    }
    assert_eq!(
        h.command(DeviceCommand::GoNeutral, 1000 * MS),
        Mode::EmergencyStop
    );
    for k in 0..100 {
        h.tick((1000 + 100 * k) * MS);
    }
    assert_eq!(h.positions().collect::<Vec<_>>(), frozen);
    let c = h.counters();
    assert_eq!(c.ignored_estop, 20);
    assert_eq!(c.frames_applied, 1);
    assert_eq!(c.watchdog_trips, 0);
    assert_eq!(h.held_fap(3), Some(10_000));
    // Resume holds the frozen pose (no jump to the stale targets) ...
    let t = 11_000 * MS;
    assert_eq!(h.command(DeviceCommand::Resume, t), Mode::Following);
    h.tick(t + 50 * MS);
    assert_eq!(h.positions().collect::<Vec<_>>(), frozen);
    // ... never applies a frame older than one it saw, even one it ignored during the stop
    // (PROTOCOL.md §13.6) ...
    assert_eq!(
        h.apply(21, 0, &frame(&[(3, 400)]), t + 55 * MS),
        ApplyOutcome::Duplicate
    );
    assert_eq!(
        h.apply(1, 0, &frame(&[(3, 400)]), t + 55 * MS),
        ApplyOutcome::Stale
    );
    // ... and follows the next newer frame ...
    assert_eq!(
        h.apply(22, 0, &frame(&[(3, 400)]), t + 60 * MS),
        ApplyOutcome::Applied
    );
    assert_eq!(targets(&h), vec![1400.0, 1500.0, 0.0]);
    // ... and without more frames the watchdog takes it to neutral.
    h.tick(t + 60 * MS + 120 * MS);
    assert_eq!(h.counters().watchdog_trips, 1);
    h.tick(t + 10_000 * MS);
    assert_eq!(h.positions().collect::<Vec<_>>(), vec![1200.0, 1500.0, 0.0]);
}

#[test]
fn go_neutral_parks_until_resumed() {
    let mut h = head();
    let f = frame(&[(3, 10_000), (12, -5000), (31, 100)]);
    let mut t = stream(&mut h, 0, 0, 25, 40 * MS, 10 * MS, &f);
    assert_eq!(h.command(DeviceCommand::GoNeutral, t), Mode::Parked);
    let mut before = h.channels().to_vec();
    for k in 0..200u16 {
        t += 10 * MS;
        assert_eq!(h.apply(100 + k, 0, &f, t), ApplyOutcome::Parked);
        check_limits(&before, h.channels(), 0.01);
        before = h.channels().to_vec();
    }
    assert_eq!(h.positions().collect::<Vec<_>>(), vec![1200.0, 1500.0, 0.0]);
    assert_eq!(h.counters().ignored_parked, 200);
    assert_eq!(h.counters().watchdog_trips, 0);
    assert_eq!(h.command(DeviceCommand::Resume, t), Mode::Idle);
    h.tick(t + 1000 * MS);
    assert_eq!(h.counters().watchdog_trips, 0, "idle has no watchdog");
    // A frame older than the last one seen (applied or ignored) is never applied after the
    // park (PROTOCOL.md §13.6); the next newer one is.
    assert_eq!(
        h.apply(5, 0, &frame(&[(31, 10)]), t + 1000 * MS),
        ApplyOutcome::Stale
    );
    assert_eq!(h.mode(), Mode::Idle);
    assert_eq!(
        h.apply(300, 0, &frame(&[(31, 10)]), t + 1000 * MS),
        ApplyOutcome::Applied
    );
    assert_eq!(h.mode(), Mode::Following);
    assert_eq!(targets(&h), vec![1200.0, 1500.0, 20.0]);
}

#[test]
fn motion_does_not_depend_on_how_often_tick_runs() {
    let mut fine = head();
    let mut coarse = head();
    let frames = [
        frame(&[(3, 10_000), (12, 300), (31, 20)]),
        frame(&[(3, -600), (31, -30)]),
        frame(&[(12, -900), (59, 400)]),
        frame(&[(3, 150), (31, 5)]),
    ];
    let mut t = 0;
    for k in 0..60u16 {
        let f = &frames[usize::from(k) % frames.len()];
        fine.apply(k, 0, f, t);
        // `coarse` is only advanced inside apply: compare at the frame instants.
        coarse.apply(k, 0, f, t);
        for (a, b) in fine.channels().iter().zip(coarse.channels()) {
            assert!((a.position() - b.position()).abs() < 0.05, "{a:?} vs {b:?}");
            assert!((a.velocity() - b.velocity()).abs() < 0.5, "{a:?} vs {b:?}");
        }
        let next = t + 33 * MS;
        while t + MS <= next {
            t += MS;
            fine.tick(t);
        }
        t = next;
    }
    // Silence long enough for the watchdog to fire inside one coarse interval.
    t += 2000 * MS;
    let mut u = t - 2000 * MS;
    while u < t {
        u += MS;
        fine.tick(u);
    }
    coarse.tick(t);
    assert_eq!(fine.counters().watchdog_trips, 1);
    assert_eq!(coarse.counters().watchdog_trips, 1);
    for (a, b) in fine.channels().iter().zip(coarse.channels()) {
        assert!((a.position() - b.position()).abs() < 0.05, "{a:?} vs {b:?}");
        assert!((a.velocity() - b.velocity()).abs() < 0.5, "{a:?} vs {b:?}");
    }
}

#[test]
fn positions_telemetry_and_counters() {
    let mut h = head();
    let mut out = [0.0f32; 2];
    assert_eq!(h.write_positions(&mut out), 2);
    assert_eq!(out, [1200.0, 1500.0]);
    let mut all = [0.0f32; 8];
    assert_eq!(h.write_positions(&mut all), 3);
    h.apply(9, 1234, &frame(&[(3, 100)]), 0);
    h.apply(9, 1234, &frame(&[(3, 100)]), 10 * MS);
    h.apply(8, 1234, &frame(&[(3, 100)]), 20 * MS);
    h.note_crc_error();
    h.note_crc_error();
    let s = h.status();
    assert_eq!(s.mode, Mode::Following);
    assert_eq!(s.last_applied_seq, Some(9));
    assert_eq!(s.last_sender_timestamp_us, 1234);
    assert_eq!(s.watchdog_timeout_ms, 120);
    assert_eq!(s.counters.frames_received, 3);
    assert_eq!(s.counters.frames_applied, 1);
    assert_eq!(s.counters.duplicates_dropped, 1);
    assert_eq!(s.counters.stale_dropped, 1);
    assert_eq!(s.counters.crc_errors, 2);
    assert_eq!(Mode::from_u8(s.mode.as_u8()), Some(Mode::Following));
    assert_eq!(Mode::from_u8(5), None);
}

#[test]
fn seeded_position_ramps_to_neutral_when_idle() {
    let mut h = head();
    assert!(h.seed_position(0, 5000.0));
    assert_eq!(h.channels()[0].position(), 2000.0);
    assert!(!h.seed_position(3, 1500.0));
    assert!(!h.seed_position(0, f32::NAN));
    h.tick(0);
    h.tick(2000 * MS);
    assert_eq!(h.channels()[0].position(), 1200.0);
    assert_eq!(h.mode(), Mode::Idle);
}

#[test]
fn head_is_small_enough_for_a_microcontroller() {
    // A 32-channel head fits comfortably in a Cortex-M4's RAM.
    let size = core::mem::size_of::<Head<32>>();
    assert!(size <= 4096, "Head<32> takes {size} bytes");
}

#[test]
fn channel_targets_are_clamped_and_share_the_frame_rules() {
    let mut h = head();
    // Channels 1 and 2 only; channel 0 keeps its target.
    assert_eq!(
        h.apply_targets(1, 0, 1, &[1750.0, 99.0], 0),
        ApplyOutcome::Applied
    );
    assert_eq!(targets(&h), vec![1200.0, 1750.0, 45.0]);
    assert_eq!(h.mode(), Mode::Following);
    // Non-finite values keep the target; indices past the table are ignored.
    assert_eq!(
        h.apply_targets(2, 0, 0, &[f32::NAN, -1e9, f32::INFINITY, 5.0, 6.0], MS),
        ApplyOutcome::Applied
    );
    assert_eq!(targets(&h), vec![1200.0, 1000.0, 45.0]);
    assert_eq!(
        h.apply_targets(2, 0, 0, &[1300.0], 2 * MS),
        ApplyOutcome::Duplicate
    );
    assert_eq!(
        h.apply_targets(7, 0, 40, &[1.0], 3 * MS),
        ApplyOutcome::Applied
    );
    assert_eq!(targets(&h), vec![1200.0, 1000.0, 45.0]);
    // A FAP frame recomputes every channel from the held FAPs (none held: neutral).
    h.apply(8, 0, &frame(&[(3, 400)]), 4 * MS);
    assert_eq!(targets(&h), vec![1400.0, 1500.0, 0.0]);
    // Targets feed the watchdog like frames do, and are refused during an emergency stop.
    h.command(DeviceCommand::EmergencyStop, 5 * MS);
    assert_eq!(
        h.apply_targets(9, 0, 0, &[1900.0], 6 * MS),
        ApplyOutcome::EmergencyStopped
    );
    assert_eq!(h.counters().ignored_estop, 1);
    assert_eq!(h.counters().frames_applied, 4);
}
