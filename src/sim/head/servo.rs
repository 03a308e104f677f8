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

use crate::head::ServoModel;
use crate::head::{Capabilities, DriverError, Feedback, HeadDriver, Profile};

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

/// The simulated actuators of a head as its [`HeadDriver`]: one [`Servo`] per channel,
/// integrated from one write to the next toward the position last written. Reads positions;
/// no torque control, no failsafe of its own (the device core's watchdog is its only one).
#[derive(Clone, Debug)]
pub struct SimServos {
    servos: Vec<Servo>,
    last_us: Option<u64>,
}

impl SimServos {
    /// One servo per channel of `profile`, at rest at its neutral.
    pub fn new(profile: &Profile) -> SimServos {
        SimServos {
            servos: profile
                .channels
                .iter()
                .map(|c| Servo::new(c.servo, c.config.range.neutral))
                .collect(),
            last_us: None,
        }
    }

    /// The servos, in channel order.
    pub fn servos(&self) -> &[Servo] {
        &self.servos
    }
}

impl HeadDriver for SimServos {
    fn describe(&self) -> &str {
        "simulated servos"
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            reads_positions: true,
            torque_control: false,
            own_failsafe: false,
        }
    }

    fn write(&mut self, targets: &[f32], now_us: u64) -> Result<(), DriverError> {
        let last = self.last_us.replace(now_us).unwrap_or(now_us);
        let dt_s = now_us.saturating_sub(last) as f32 * 1e-6;
        for (servo, &target) in self.servos.iter_mut().zip(targets) {
            servo.step(target, dt_s);
        }
        Ok(())
    }

    fn read(&mut self, _now_us: u64, feedback: &mut Feedback) -> Result<(), DriverError> {
        for (out, servo) in feedback.actual.iter_mut().zip(&self.servos) {
            *out = servo.position();
        }
        Ok(())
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
