//! The slew-limited follower: moves one actuator toward its target as fast as its velocity
//! and acceleration limits allow, and stops exactly on it.
//!
//! [`follow`] integrates the time-optimal motion toward a fixed target *analytically*: within
//! one call it walks through the phases (turn around if moving away, accelerate, cruise at
//! the velocity limit, brake on the braking curve `v = sqrt(2 a d)`) and splits the interval
//! at every phase change. The result is therefore the same, up to f32 rounding, whether a
//! second is advanced in one call or in a thousand; nothing depends on the tick rate.
//!
//! Guarantees for valid limits (finite, > 0) and a finite state:
//! - |velocity| never exceeds `max_velocity` (unless it already did on entry, in which case
//!   the follower first brakes to it at `max_acceleration`);
//! - the velocity changes at no more than `max_acceleration`;
//! - from rest, or from any state that can still stop in time, the motion reaches the target
//!   without passing it and ends there with velocity 0 (exactly, not asymptotically);
//! - if the target moved inside the braking distance, passing it is unavoidable without
//!   breaking the acceleration limit: the follower brakes at full deceleration, stops past
//!   it by at most that braking distance, and comes back. The limits win over "no overshoot".

/// Velocity and acceleration limits of one actuator, in device units per second and per
/// second squared. Both must be finite and positive.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SlewLimits {
    /// Maximum speed, device units per second (> 0).
    pub max_velocity: f32,
    /// Maximum acceleration and deceleration, device units per second² (> 0).
    pub max_acceleration: f32,
}

impl SlewLimits {
    /// Limits of `max_velocity` units/s and `max_acceleration` units/s².
    pub const fn new(max_velocity: f32, max_acceleration: f32) -> Self {
        SlewLimits {
            max_velocity,
            max_acceleration,
        }
    }

    /// Whether both limits are finite and strictly positive.
    pub fn is_valid(&self) -> bool {
        self.max_velocity.is_finite()
            && self.max_velocity > 0.0
            && self.max_acceleration.is_finite()
            && self.max_acceleration > 0.0
    }
}

/// The commanded state of one actuator.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Motion {
    /// Position, device units.
    pub position: f32,
    /// Velocity, device units per second (signed).
    pub velocity: f32,
}

/// Relative position tolerance for "at the target" (about 80 f32 ulps).
const POS_TOL_REL: f32 = 1.0e-5;
/// Absolute floor of the position tolerance, for targets near zero.
const POS_TOL_ABS: f32 = 1.0e-9;
/// Velocity tolerance relative to the velocity limit.
const VEL_TOL_REL: f32 = 1.0e-5;
/// Upper bound of phases walked in one call (a full move needs at most five).
const MAX_PHASES: usize = 12;

/// Advances `state` by `dt_s` seconds toward `target` within `limits` (see the module docs).
///
/// Never panics. A non-positive or non-finite `dt_s`, or invalid limits, leave the state
/// unchanged (invalid limits mean "do not move"); a non-finite position is replaced by the
/// target and a non-finite velocity by 0 (these cannot arise from validated calibrations).
pub fn follow(state: Motion, target: f32, limits: SlewLimits, dt_s: f32) -> Motion {
    let mut p = state.position;
    let mut v = state.velocity;
    if !target.is_finite() {
        return Motion {
            position: p,
            velocity: 0.0,
        };
    }
    if !p.is_finite() {
        p = target;
        v = 0.0;
    }
    if !v.is_finite() {
        v = 0.0;
    }
    if !dt_s.is_finite() || dt_s <= 0.0 || !limits.is_valid() {
        return Motion {
            position: p,
            velocity: v,
        };
    }
    let a = limits.max_acceleration;
    let vmax = limits.max_velocity;
    let tol_v = VEL_TOL_REL * vmax;
    let mut t = dt_s;
    for _ in 0..MAX_PHASES {
        if t <= 0.0 {
            break;
        }
        let e = target - p;
        let tol_p = POS_TOL_REL * p.abs().max(target.abs()) + POS_TOL_ABS;
        if e.abs() <= tol_p && v.abs() <= tol_v {
            p = target;
            v = 0.0;
            break;
        }
        // Work in the frame where the target lies ahead: d >= 0 is the distance to it and u
        // the speed toward it. At the target but still moving: the target is behind.
        let s: f32 = if e > 0.0 || (e == 0.0 && v <= 0.0) {
            1.0
        } else {
            -1.0
        };
        let d = e * s;
        let u = v * s;
        let phase = if u < 0.0 {
            moving_away(u, a, t)
        } else {
            let braking = u * u / (2.0 * a);
            let margin = d - braking;
            if margin < 0.0 || (margin <= tol_p && margin <= braking) {
                brake(d, u, a, margin, t)
            } else if u > vmax + tol_v {
                over_speed(u, vmax, a, t)
            } else if u >= vmax - tol_v {
                cruise(vmax, margin, t)
            } else {
                accelerate(u, vmax, a, margin, t)
            }
        };
        t -= phase.duration;
        match phase.end {
            End::AtTarget => {
                p = target;
                v = 0.0;
            }
            End::Moved { distance, speed } => {
                p += s * distance;
                v = s * speed;
                if v == 0.0 && (target - p).abs() <= tol_p {
                    p = target;
                }
            }
        }
    }
    Motion {
        position: p,
        velocity: v,
    }
}

/// One phase walked by [`follow`], in the target-ahead frame.
struct Phase {
    /// Seconds this phase used of the remaining interval.
    duration: f32,
    /// Where it left the actuator.
    end: End,
}

enum End {
    /// Landed exactly on the target at rest.
    AtTarget,
    /// Travelled `distance` toward the target (negative = away) and now moves at `speed`.
    Moved { distance: f32, speed: f32 },
}

/// Uniform acceleration `acc` for `h` seconds from speed `u`.
fn moved(u: f32, acc: f32, h: f32, speed: f32) -> Phase {
    Phase {
        duration: h,
        end: End::Moved {
            distance: u * h + 0.5 * acc * h * h,
            speed,
        },
    }
}

/// Moving away from the target (`u < 0`): full acceleration toward it until at rest.
fn moving_away(u: f32, a: f32, t: f32) -> Phase {
    let to_rest = -u / a;
    if t >= to_rest {
        moved(u, a, to_rest, 0.0)
    } else {
        moved(u, a, t, u + a * t)
    }
}

/// On or inside the braking curve: decelerate. On the curve (`0 <= margin`, tiny) the
/// deceleration that lands exactly on the target (at most `a`) is used; inside it (the
/// target came too close) full deceleration, which stops past the target.
fn brake(d: f32, u: f32, a: f32, margin: f32, t: f32) -> Phase {
    let lands = margin >= 0.0 && d > 0.0;
    let dec = if lands { (u * u / (2.0 * d)).min(a) } else { a };
    let to_rest = u / dec;
    if t >= to_rest {
        if lands {
            Phase {
                duration: to_rest,
                end: End::AtTarget,
            }
        } else {
            moved(u, -dec, to_rest, 0.0)
        }
    } else {
        moved(u, -dec, t, u - dec * t)
    }
}

/// Faster than the velocity limit (only possible on entry): brake to it. The margin to the
/// braking curve stays constant while decelerating, so the curve cannot be crossed here.
fn over_speed(u: f32, vmax: f32, a: f32, t: f32) -> Phase {
    let to_limit = (u - vmax) / a;
    if t >= to_limit {
        moved(u, -a, to_limit, vmax)
    } else {
        moved(u, -a, t, u - a * t)
    }
}

/// At the velocity limit: coast until the braking curve is reached.
fn cruise(vmax: f32, margin: f32, t: f32) -> Phase {
    let h = (margin / vmax).min(t);
    Phase {
        duration: h,
        end: End::Moved {
            distance: vmax * h,
            speed: vmax,
        },
    }
}

/// Below the limit and outside the braking curve: full acceleration until the velocity
/// limit or the braking curve, whichever comes first.
fn accelerate(u: f32, vmax: f32, a: f32, margin: f32, t: f32) -> Phase {
    // Margin to the curve while accelerating: m(h) = margin - 2 u h - a h², root below,
    // written without cancellation.
    let to_curve = margin / (u + libm::sqrtf(u * u + a * margin));
    let to_limit = (vmax - u) / a;
    if to_limit <= to_curve && to_limit <= t {
        moved(u, a, to_limit, vmax)
    } else {
        let h = to_curve.min(t);
        moved(u, a, h, u + a * h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: SlewLimits = SlewLimits {
        max_velocity: 100.0,
        max_acceleration: 400.0,
    };

    #[test]
    fn trapezoid_from_rest_lands_exactly() {
        // 0 -> 100: accelerate 0.25 s (12.5), cruise 0.75 s (75), brake 0.25 s (12.5).
        let m = follow(Motion::default(), 100.0, LIM, 10.0);
        assert_eq!(m.position, 100.0);
        assert_eq!(m.velocity, 0.0);
        let half = follow(Motion::default(), 100.0, LIM, 0.25);
        assert!((half.position - 12.5).abs() < 1e-4, "{half:?}");
        assert!((half.velocity - 100.0).abs() < 1e-3, "{half:?}");
        let mid = follow(Motion::default(), 100.0, LIM, 0.625);
        assert!((mid.position - 50.0).abs() < 1e-3, "{mid:?}");
    }

    #[test]
    fn triangle_move() {
        // 0 -> 4: peak velocity sqrt(a d) = 40 < 100, reached at t = 0.1 s.
        let m = follow(Motion::default(), 4.0, LIM, 0.1);
        assert!((m.position - 2.0).abs() < 1e-5, "{m:?}");
        assert!((m.velocity - 40.0).abs() < 1e-3, "{m:?}");
        let end = follow(m, 4.0, LIM, 0.1);
        assert_eq!(end.position, 4.0);
        assert_eq!(end.velocity, 0.0);
    }

    #[test]
    fn moving_away_turns_around() {
        let m = follow(
            Motion {
                position: 0.0,
                velocity: -100.0,
            },
            10.0,
            LIM,
            5.0,
        );
        assert_eq!(m.position, 10.0);
        assert_eq!(m.velocity, 0.0);
    }

    #[test]
    fn bad_inputs_do_not_move() {
        let s = Motion {
            position: 1.0,
            velocity: 0.0,
        };
        assert_eq!(follow(s, 5.0, LIM, -1.0), s);
        assert_eq!(follow(s, 5.0, LIM, f32::NAN), s);
        let bad = SlewLimits {
            max_velocity: 0.0,
            max_acceleration: 1.0,
        };
        assert_eq!(follow(s, 5.0, bad, 1.0), s);
        assert_eq!(follow(s, f32::NAN, LIM, 1.0), s);
    }
}
