//! The slew-limited follower: limits hold for random targets and tick intervals, motion
//! ends exactly on the target, no overshoot when stopping in time is possible, and the
//! result does not depend on the tick interval.

use fapstream_protocol::device::{Motion, SlewLimits, follow};
use proptest::collection::vec;
use proptest::prelude::*;

/// Position tolerance in the tests' units (positions within ±1000): the follower snaps
/// within 1e-5 relative, plus f32 rounding.
const POS_TOL: f32 = 0.05;

/// Checks one step of `dt` seconds from `a` to `b` against the limits.
fn check_step(a: Motion, b: Motion, lim: SlewLimits, dt: f32) -> Result<(), TestCaseError> {
    let vmax = lim.max_velocity;
    let amax = lim.max_acceleration;
    let v_slack = 1e-4 * vmax + 1e-3;
    prop_assert!(
        b.velocity.abs() <= vmax + v_slack,
        "speed {} > limit {vmax}",
        b.velocity
    );
    prop_assert!(
        (b.velocity - a.velocity).abs() <= amax * dt * 1.001 + v_slack,
        "velocity {} -> {} in {dt} s exceeds acceleration {amax}",
        a.velocity,
        b.velocity
    );
    let moved = b.position - a.position;
    prop_assert!(
        moved.abs() <= vmax * dt * 1.0001 + POS_TOL,
        "moved {moved} in {dt} s at speed limit {vmax}"
    );
    // With |acceleration| <= amax throughout, the displacement differs from v0 * dt by at
    // most amax * dt² / 2 (checks the acceleration bound independently of the velocity).
    let deviation = moved - a.velocity * dt;
    prop_assert!(
        deviation.abs() <= 0.5 * amax * dt * dt * 1.001 + POS_TOL,
        "displacement {moved} vs v0*dt {} in {dt} s exceeds acceleration {amax}",
        a.velocity * dt
    );
    Ok(())
}

/// Generous bound on the time to come to rest at `target` from `m`.
fn settle_bound(m: Motion, target: f32, lim: SlewLimits) -> f32 {
    let (v, a, vmax) = (m.velocity.abs(), lim.max_acceleration, lim.max_velocity);
    let distance = (target - m.position).abs() + v * v / a;
    2.0 * v / a + 2.0 * vmax / a + distance / vmax + 1.0
}

fn limits() -> impl Strategy<Value = SlewLimits> {
    (1.0f32..5000.0, 1.0f32..50_000.0).prop_map(|(v, a)| SlewLimits::new(v, a))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Random targets held for random numbers of random-length ticks: the limits hold on
    /// every tick, nothing overshoots when the target can be reached in time, and after
    /// enough time the position is exactly the target at rest.
    #[test]
    fn slew_limits_hold_and_targets_are_reached(
        lim in limits(),
        start in -1000.0f32..1000.0,
        segments in vec((-1000.0f32..1000.0, 1usize..60), 1..6),
        ticks_us in vec(100u32..200_000, 1..30),
    ) {
        let mut m = Motion { position: start, velocity: 0.0 };
        let mut tick = ticks_us.iter().cycle();
        let mut next_dt = || *tick.next().unwrap_or(&1000) as f32 * 1e-6;
        for (index, &(target, ticks)) in segments.iter().enumerate() {
            let last = index + 1 == segments.len();
            let d0 = target - m.position;
            let toward = m.velocity * d0 >= 0.0;
            let braking = m.velocity * m.velocity / (2.0 * lim.max_acceleration);
            // Overshoot is only excusable when moving toward a target that came closer
            // than the braking distance.
            let may_overshoot = toward && braking > d0.abs();
            let side = d0.signum();
            let budget = settle_bound(m, target, lim);
            let mut elapsed = 0.0f32;
            let mut n = 0usize;
            while if last { elapsed < budget } else { n < ticks } {
                let dt = next_dt();
                let next = follow(m, target, lim, dt);
                check_step(m, next, lim, dt)?;
                if !may_overshoot {
                    prop_assert!(
                        (target - next.position) * side >= -POS_TOL,
                        "overshoot: {} past {target} (from {start}, {lim:?})",
                        next.position
                    );
                }
                m = next;
                elapsed += dt;
                n += 1;
            }
            if last {
                prop_assert_eq!(m.position, target, "did not reach the target in {} s", budget);
                prop_assert_eq!(m.velocity, 0.0);
            }
        }
    }

    /// One call over a long interval equals many short calls (exact integration).
    #[test]
    fn result_does_not_depend_on_the_tick_interval(
        lim in limits(),
        start in -1000.0f32..1000.0,
        v0_frac in -1.0f32..1.0,
        target in -1000.0f32..1000.0,
        total_ms in 1u32..3000,
        pieces in 2u32..200,
    ) {
        let m0 = Motion { position: start, velocity: v0_frac * lim.max_velocity };
        let total = total_ms as f32 * 1e-3;
        let coarse = follow(m0, target, lim, total);
        let mut fine = m0;
        for _ in 0..pieces {
            fine = follow(fine, target, lim, total / pieces as f32);
        }
        let scale = 1e-4 * (1.0 + lim.max_velocity * total) + POS_TOL;
        prop_assert!(
            (coarse.position - fine.position).abs() <= scale,
            "coarse {coarse:?} vs fine {fine:?}"
        );
        prop_assert!(
            (coarse.velocity - fine.velocity).abs() <= 1e-3 * lim.max_velocity + 1e-2,
            "coarse {coarse:?} vs fine {fine:?}"
        );
    }

    /// Arbitrary (even absurd) inputs never panic and never produce a non-finite state
    /// from a finite one.
    #[test]
    fn never_panics(
        p in any::<f32>(), v in any::<f32>(), t in any::<f32>(),
        vmax in any::<f32>(), amax in any::<f32>(), dt in any::<f32>(),
    ) {
        let lim = SlewLimits { max_velocity: vmax, max_acceleration: amax };
        let m = follow(Motion { position: p, velocity: v }, t, lim, dt);
        if p.is_finite() && v.is_finite() && t.is_finite() && lim.is_valid()
            && dt.is_finite() && p.abs() < 1e6 && t.abs() < 1e6 && v.abs() <= vmax
            && vmax < 1e6 && amax < 1e7 && dt < 1e4 {
            prop_assert!(m.position.is_finite() && m.velocity.is_finite(), "{m:?}");
        }
    }
}

#[test]
fn symmetric_trapezoid_profile_sampled_every_millisecond() {
    // 0 -> -300 with 200 u/s and 1000 u/s²: 0.2 s ramp (20 u), 1.3 s cruise (260 u),
    // 0.2 s brake (20 u): 1.7 s in all.
    let lim = SlewLimits::new(200.0, 1000.0);
    let mut m = Motion::default();
    let mut t = 0.0f32;
    let mut peak = 0.0f32;
    while m.position != -300.0 || m.velocity != 0.0 {
        let next = follow(m, -300.0, lim, 0.001);
        assert!(next.position <= m.position, "not monotone at {t}");
        peak = peak.max(next.velocity.abs());
        m = next;
        t += 0.001;
        assert!(t < 2.0, "too slow: {m:?} at {t}");
    }
    assert!((t - 1.7).abs() < 0.003, "took {t} s");
    assert!((peak - 200.0).abs() < 1e-2, "peak {peak}");
}

#[test]
fn target_inside_braking_distance_overshoots_within_limits_and_returns() {
    let lim = SlewLimits::new(100.0, 100.0);
    // Moving at 100 u/s toward +; braking distance 50. New target 10 ahead.
    let mut m = Motion {
        position: 0.0,
        velocity: 100.0,
    };
    let mut furthest = 0.0f32;
    for _ in 0..4000 {
        let next = follow(m, 10.0, lim, 0.001);
        assert!((next.velocity - m.velocity).abs() <= 0.1 + 1e-3);
        furthest = furthest.max(next.position);
        m = next;
    }
    assert!((furthest - 50.0).abs() < 0.05, "stopped at {furthest}");
    assert_eq!(m.position, 10.0);
    assert_eq!(m.velocity, 0.0);
}
