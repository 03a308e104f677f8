//! Servo dynamics: how a real actuator follows the position the device core commands.
//!
//! The device core's output is a commanded position (a pulse width); the horn gets there
//! later. The model, integrated in fixed steps:
//!
//! ```text
//! e = command - position
//! v_wanted = 0                        if |e| <= dead_band   (the servo's amplifier ignores it)
//!          = e / max(lag, dt)         otherwise             (first-order lag)
//! v_wanted = clamp(v_wanted, ±max_speed)
//! v       += clamp(v_wanted - v, ±max_accel · dt)
//! position += v · dt
//! ```

use serde::Serialize;

/// Parameters of one servo, in the channel's device units (e.g. µs of pulse width).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ServoModel {
    /// First-order lag time constant, seconds (0 = none).
    pub lag_s: f32,
    /// Highest speed, units per second.
    pub max_speed: f32,
    /// Highest acceleration, units per second squared.
    pub max_accel: f32,
    /// Errors up to this size are not corrected, units.
    pub dead_band: f32,
}

/// One servo's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Servo {
    model: ServoModel,
    position: f32,
    velocity: f32,
}

impl Servo {
    /// A servo at rest at `position`.
    pub fn new(model: ServoModel, position: f32) -> Servo {
        Servo {
            model,
            position,
            velocity: 0.0,
        }
    }

    /// Actual position, units.
    pub fn position(&self) -> f32 {
        self.position
    }

    /// Actual velocity, units per second.
    pub fn velocity(&self) -> f32 {
        self.velocity
    }

    /// The parameters.
    pub fn model(&self) -> &ServoModel {
        &self.model
    }

    /// Advances `dt_s` seconds toward `command`.
    pub fn step(&mut self, command: f32, dt_s: f32) {
        if dt_s.is_nan() || dt_s <= 0.0 || !command.is_finite() {
            return;
        }
        let m = &self.model;
        let e = command - self.position;
        let wanted = if e.abs() <= m.dead_band {
            0.0
        } else {
            (e / m.lag_s.max(dt_s)).clamp(-m.max_speed, m.max_speed)
        };
        let dv = (wanted - self.velocity).clamp(-m.max_accel * dt_s, m.max_accel * dt_s);
        self.velocity += dv;
        self.position += self.velocity * dt_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const M: ServoModel = ServoModel {
        lag_s: 0.03,
        max_speed: 5000.0,
        max_accel: 150_000.0,
        dead_band: 3.0,
    };

    #[test]
    fn settles_within_dead_band_and_respects_speed() {
        let mut s = Servo::new(M, 1500.0);
        let mut top = 0.0f32;
        for _ in 0..1000 {
            s.step(1900.0, 0.001);
            top = top.max(s.velocity().abs());
        }
        assert!((s.position() - 1900.0).abs() <= 3.5, "{}", s.position());
        assert!(top <= 5000.0 + 1e-3);
    }

    #[test]
    fn lag_shapes_the_response() {
        let mut s = Servo::new(
            ServoModel {
                max_speed: 1e9,
                max_accel: 1e12,
                ..M
            },
            0.0,
        );
        for _ in 0..30 {
            s.step(100.0, 0.001);
        }
        // After one time constant a first-order lag has covered about 63 %.
        assert!((55.0..=70.0).contains(&s.position()), "{}", s.position());
    }
}
