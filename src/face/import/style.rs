//! A person's expression style, drawn from the seed: how strongly, how asymmetrically and
//! with what timing they perform an expression, and how their head moves meanwhile.
//!
//! Activation curves are nonlinear in time: each shape rises along an eased curve
//! (`smoothstep^gamma`), holds, and releases along another, with a per-shape lag, so the mix
//! of shapes changes over the sequence and the path through vertex space is curved.

use rand_chacha::ChaCha8Rng;

pub(crate) use crate::face::random::{normal, uniform};

/// A stable 64-bit hash of a name (FNV-1a), so per-expression draws do not depend on which
/// other expressions were asked for.
pub(crate) fn name_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Rigid head motion style (amplitudes of slow sway plus an expression-coupled nod).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct HeadStyle {
    /// Yaw sway amplitude, degrees.
    pub yaw_deg: f64,
    /// Pitch sway amplitude, degrees.
    pub pitch_deg: f64,
    /// Roll sway amplitude, degrees.
    pub roll_deg: f64,
    /// Translation sway amplitude, mm.
    pub shift_mm: f64,
    /// Sway cycles over a sequence.
    pub cycles: f64,
    /// Pitch (degrees, + = chin up) that follows the expression's activation.
    pub nod_deg: f64,
}

/// How one person performs expressions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PerformanceStyle {
    /// Overall intensity multiplier.
    pub intensity: f64,
    /// Left-right asymmetry in -0.3..0.3: left shapes x (1 + a), right x (1 - a).
    pub asymmetry: f64,
    /// Start of the rise, as a fraction of the sequence.
    pub onset: f64,
    /// Time the apex is reached.
    pub apex: f64,
    /// Length of the apex hold.
    pub hold: f64,
    /// Time the face is neutral again.
    pub release: f64,
    /// Exponent of the rise ease curve.
    pub ease_in: f64,
    /// Exponent of the release ease curve.
    pub ease_out: f64,
    /// Largest lag between successive shapes (fraction of the sequence).
    pub lag: f64,
    /// How far the left side leads the right (fraction of the sequence; negative = the
    /// right side leads).
    pub side_lead: f64,
    /// Relative jitter of each shape's weight.
    pub mix_jitter: f64,
    /// Head motion.
    pub head: HeadStyle,
}

impl PerformanceStyle {
    /// Draws a style.
    pub(crate) fn draw(rng: &mut ChaCha8Rng) -> Self {
        let onset = uniform(rng, 0.04, 0.18);
        let apex = onset + uniform(rng, 0.18, 0.35);
        let hold = uniform(rng, 0.04, 0.2);
        let release = (apex + hold + uniform(rng, 0.2, 0.4)).min(0.9);
        PerformanceStyle {
            intensity: uniform(rng, 0.75, 1.2),
            asymmetry: uniform(rng, -0.3, 0.3),
            onset,
            apex,
            hold,
            release,
            ease_in: uniform(rng, 0.6, 2.2),
            ease_out: uniform(rng, 0.6, 2.2),
            lag: uniform(rng, 0.0, 0.08),
            side_lead: uniform(rng, -0.04, 0.04),
            mix_jitter: uniform(rng, 0.1, 0.3),
            head: HeadStyle {
                yaw_deg: uniform(rng, 1.5, 6.0),
                pitch_deg: uniform(rng, 1.0, 4.0),
                roll_deg: uniform(rng, 0.5, 2.5),
                shift_mm: uniform(rng, 1.0, 6.0),
                cycles: uniform(rng, 0.4, 1.5),
                nod_deg: uniform(rng, -4.0, 4.0),
            },
        }
    }

    /// This style varied slightly for one expression (people are not perfectly consistent).
    pub(crate) fn for_expression(&self, rng: &mut ChaCha8Rng) -> Self {
        let mut s = *self;
        s.intensity *= uniform(rng, 0.9, 1.1);
        s.asymmetry = (s.asymmetry + uniform(rng, -0.05, 0.05)).clamp(-0.35, 0.35);
        let shift = uniform(rng, -0.03, 0.03);
        s.onset = (s.onset + shift).max(0.02);
        s.apex += shift;
        s.release = (s.release + shift).min(0.92);
        s
    }
}

/// Activation timing of one shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Timing {
    /// Rise starts (fraction of the sequence).
    pub on: f64,
    /// Apex reached.
    pub peak: f64,
    /// Apex hold ends.
    pub hold_end: f64,
    /// Back at zero.
    pub off: f64,
    /// Rise exponent.
    pub ease_in: f64,
    /// Release exponent.
    pub ease_out: f64,
}

/// `smoothstep(s)^gamma` for `s` in 0..1.
pub(crate) fn ease(s: f64, gamma: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    (s * s * (3.0 - 2.0 * s)).powf(gamma)
}

impl Timing {
    /// The timing of a shape lagging `lag_k` behind the person's onset, with its own ease
    /// exponents.
    pub(crate) fn for_part(style: &PerformanceStyle, lag_k: f64, rng: &mut ChaCha8Rng) -> Self {
        let on = (style.onset + lag_k).max(0.01);
        let peak = (style.apex + 0.6 * lag_k).max(on + 0.05);
        let hold_end = peak + style.hold;
        let off = (style.release - 0.5 * lag_k).clamp(hold_end + 0.05, 0.95);
        Timing {
            on,
            peak,
            hold_end,
            off,
            ease_in: style.ease_in * uniform(rng, 0.8, 1.25),
            ease_out: style.ease_out * uniform(rng, 0.8, 1.25),
        }
    }

    /// Activation at normalised time `u` (0 = first frame, 1 = last): exactly 0 before
    /// `on` and after `off`, 1 on the hold.
    pub(crate) fn activation(&self, u: f64) -> f64 {
        if u <= self.on || u >= self.off {
            0.0
        } else if u < self.peak {
            ease((u - self.on) / (self.peak - self.on), self.ease_in)
        } else if u <= self.hold_end {
            1.0
        } else {
            1.0 - ease(
                (u - self.hold_end) / (self.off - self.hold_end),
                self.ease_out,
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn activation_is_zero_at_ends_and_one_at_apex() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..50 {
            let s = PerformanceStyle::draw(&mut rng);
            let t = Timing::for_part(&s, s.lag, &mut rng);
            assert_eq!(t.activation(0.0), 0.0);
            assert_eq!(t.activation(1.0), 0.0);
            assert_eq!(t.activation(0.5 * (t.peak + t.hold_end)), 1.0);
            assert!(t.on < t.peak && t.peak <= t.hold_end && t.hold_end < t.off);
        }
    }
}
