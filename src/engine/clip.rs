//! Expression clips: what to express ([`ClipSpec`], as a user or the control port names it)
//! and the shape of one clip in time ([`ClipTiming`]: phase and weight at each instant).
//!
//! A clip of duration `D` with a hold `H` at the peak spends `(D - H) / 2` going from neutral
//! to the peak (phase 0 -> pi), holds the peak phase for `H`, and spends the rest going back
//! (pi -> 2 pi), each half eased (smoothstep of time, so the motion starts and ends at zero
//! speed). Its weight over the style's neutral face rises from 0 to 1 over `ease_in` and falls
//! back to 0 over the last `ease_out` (smoothstep ramps, multiplied; each at most half the
//! clip), so every clip starts and ends exactly on the neutral face, whatever its phase there.

use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Longest clip accepted: ten minutes.
pub const MAX_CLIP_MS: u64 = 600_000;

/// A clip as asked for: the expression by name, its timing, and the style it overrides.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ClipSpec {
    /// Expression name, one of the model's (e.g. `smile`).
    pub expression: String,
    /// Whole duration in ms (default 1500).
    #[serde(default = "default_ms")]
    pub ms: u64,
    /// Time held at the peak, in ms, part of `ms` (default 0).
    #[serde(default)]
    pub hold_ms: u64,
    /// Weight ramp from the neutral face at the start, ms (default 200; at most half the clip).
    #[serde(default = "default_ease")]
    pub ease_in_ms: u64,
    /// Weight ramp back to the neutral face at the end, ms (default 200; at most half the clip).
    #[serde(default = "default_ease")]
    pub ease_out_ms: u64,
    /// Caricature for this clip (default: the performer's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Motion intensity for this clip (default: the performer's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// Geometry style as person weights (default: the performer's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometry: Option<BTreeMap<String, f64>>,
    /// Motion style as person weights (default: the performer's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<BTreeMap<String, f64>>,
}

fn default_ms() -> u64 {
    1500
}

fn default_ease() -> u64 {
    200
}

impl ClipSpec {
    /// A clip of `expression` with the default timing and the performer's style.
    pub fn new(expression: &str) -> Self {
        ClipSpec {
            expression: expression.to_string(),
            ms: default_ms(),
            hold_ms: 0,
            ease_in_ms: default_ease(),
            ease_out_ms: default_ease(),
            gamma: None,
            tau: None,
            geometry: None,
            motion: None,
        }
    }

    /// Whether the clip overrides any part of the performer's style.
    pub fn overrides_style(&self) -> bool {
        self.gamma.is_some()
            || self.tau.is_some()
            || self.geometry.is_some()
            || self.motion.is_some()
    }

    /// Checks the timing (names are checked against a model when the clip is prepared).
    pub fn validate(&self) -> Result<(), ClipError> {
        if self.ms == 0 || self.ms > MAX_CLIP_MS {
            return Err(ClipError::Length { ms: self.ms });
        }
        if self.hold_ms > self.ms {
            return Err(ClipError::HoldTooLong {
                hold_ms: self.hold_ms,
                ms: self.ms,
            });
        }
        for (name, v) in [("gamma", self.gamma), ("tau", self.tau)] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return Err(ClipError::NotFinite { name });
            }
        }
        Ok(())
    }

    /// Parses the command line form `NAME[:key=value,...]` (e.g.
    /// `smile:gamma=1.2,tau=1.5,ms=1500,hold=300ms`), with the defaults of
    /// [`ClipSpec::new`]. The keys `ms`, `hold_ms`, `ease_in_ms` and `ease_out_ms` take whole
    /// milliseconds (their name says the unit); `hold`, `ease_in` and `ease_out` take a
    /// duration with its unit ([`crate::duration`]: `300ms`, `1.5s`), a bare number there
    /// being refused as everywhere else; `gamma` and `tau` take numbers. The one grammar of
    /// `--play`, for `stream` and `trial` alike.
    pub fn parse(s: &str) -> Result<ClipSpec, ClipError> {
        let (name, rest) = s.split_once(':').unwrap_or((s, ""));
        let name = name.trim();
        if name.is_empty() {
            return Err(ClipError::NoExpression { text: s.into() });
        }
        let mut clip = ClipSpec::new(name);
        for part in rest.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| ClipError::NotKeyValue { part: part.into() })?;
            let (k, v) = (k.trim(), v.trim());
            let bad = |why: String| ClipError::BadValue {
                key: k.into(),
                value: v.into(),
                why,
            };
            let whole_ms = || {
                v.parse::<u64>()
                    .map_err(|_| bad("expected whole milliseconds".into()))
            };
            let duration_ms = || {
                let d = crate::duration::parse(v).map_err(|e| bad(e.to_string()))?;
                if d.subsec_nanos() % 1_000_000 != 0 {
                    return Err(bad("clip times are whole milliseconds".into()));
                }
                u64::try_from(d.as_millis()).map_err(|_| bad("too long".into()))
            };
            let float = || {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| bad("expected a number".into()))
            };
            match k {
                "ms" => clip.ms = whole_ms()?,
                "hold_ms" => clip.hold_ms = whole_ms()?,
                "ease_in_ms" => clip.ease_in_ms = whole_ms()?,
                "ease_out_ms" => clip.ease_out_ms = whole_ms()?,
                "hold" => clip.hold_ms = duration_ms()?,
                "ease_in" => clip.ease_in_ms = duration_ms()?,
                "ease_out" => clip.ease_out_ms = duration_ms()?,
                "gamma" => clip.gamma = Some(float()?),
                "tau" => clip.tau = Some(float()?),
                _ => return Err(ClipError::UnknownKey { key: k.into() }),
            }
        }
        clip.validate()?;
        Ok(clip)
    }
}

/// Why a clip spec was refused: its text ([`ClipSpec::parse`]) or its timing
/// ([`ClipSpec::validate`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClipError {
    /// No expression name before the `:`.
    #[error("{text:?}: expected EXPRESSION[:key=value,...]")]
    NoExpression {
        /// The spec as given.
        text: String,
    },
    /// A part without `=`.
    #[error("{part:?}: expected key=value")]
    NotKeyValue {
        /// The part.
        part: String,
    },
    /// A value its key does not take.
    #[error("{key}={value}: {why}")]
    BadValue {
        /// The key.
        key: String,
        /// The value as given.
        value: String,
        /// What the key takes.
        why: String,
    },
    /// A key the grammar does not have.
    #[error(
        "{key:?}: unknown clip key (ms, hold, ease_in, ease_out, hold_ms, ease_in_ms, ease_out_ms, gamma, tau)"
    )]
    UnknownKey {
        /// The key.
        key: String,
    },
    /// The clip's length is 0 or past [`MAX_CLIP_MS`].
    #[error("clip ms {ms}: expected 1..={MAX_CLIP_MS}")]
    Length {
        /// The length asked for, ms.
        ms: u64,
    },
    /// The hold is longer than the clip.
    #[error("clip hold_ms {hold_ms} is longer than the clip ({ms} ms)")]
    HoldTooLong {
        /// The hold, ms.
        hold_ms: u64,
        /// The clip's length, ms.
        ms: u64,
    },
    /// `gamma` or `tau` is not finite.
    #[error("clip {name} must be finite")]
    NotFinite {
        /// `gamma` or `tau`.
        name: &'static str,
    },
}

/// smoothstep: 0 at 0, 1 at 1, zero slope at both ends.
#[inline]
fn smooth(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The timing of a clip in ns: phase and weight at any time since its start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipTiming {
    /// Whole duration.
    pub duration_ns: u64,
    /// Held at the peak.
    pub hold_ns: u64,
    /// Weight ramp in.
    pub ease_in_ns: u64,
    /// Weight ramp out.
    pub ease_out_ns: u64,
}

impl ClipTiming {
    /// The timing of `spec` (assumed valid). Each weight ramp is at most half the clip.
    pub fn of(spec: &ClipSpec) -> Self {
        let duration_ns = spec.ms * 1_000_000;
        ClipTiming {
            duration_ns,
            hold_ns: spec.hold_ms * 1_000_000,
            ease_in_ns: (spec.ease_in_ms * 1_000_000).min(duration_ns / 2),
            ease_out_ns: (spec.ease_out_ms * 1_000_000).min(duration_ns / 2),
        }
    }

    /// The phase at `t` ns after the start: 0 -> pi -> (hold) -> 2 pi.
    pub fn phase(&self, t: u64) -> f64 {
        let motion = self.duration_ns.saturating_sub(self.hold_ns);
        let attack = motion / 2;
        let release = motion - attack;
        if t < attack {
            PI * smooth(t as f64 / attack as f64)
        } else if t < attack + self.hold_ns {
            PI
        } else if release == 0 {
            2.0 * PI
        } else {
            PI + PI * smooth((t - attack - self.hold_ns) as f64 / release as f64)
        }
    }

    /// The weight over the neutral face at `t` ns after the start (0 after the end).
    pub fn weight(&self, t: u64) -> f64 {
        if t >= self.duration_ns {
            return 0.0;
        }
        let ramp = |x: u64, len: u64| {
            if len == 0 {
                1.0
            } else {
                smooth(x as f64 / len as f64)
            }
        };
        ramp(t, self.ease_in_ns) * ramp(self.duration_ns - t, self.ease_out_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_command_line_clips() {
        let c = ClipSpec::parse("smile:gamma=1.2,tau=1.5,ms=1500").unwrap();
        assert_eq!(c.expression, "smile");
        assert_eq!((c.gamma, c.tau, c.ms), (Some(1.2), Some(1.5), 1500));
        assert_eq!(ClipSpec::parse("surprise").unwrap().ms, 1500);
        assert!(ClipSpec::parse("smile:speed=2").is_err());
        assert!(ClipSpec::parse("smile:ms=0").is_err());
        assert!(ClipSpec::parse("smile:ms=100,hold=200ms").is_err());
        assert!(ClipSpec::parse(":ms=100").is_err());
        assert!(ClipSpec::parse("smile:tau=nan").is_err());
    }

    #[test]
    fn clip_durations_take_their_unit() {
        let c = ClipSpec::parse("smile:ms=2000,hold=0.6s,ease_in=150ms,ease_out_ms=250").unwrap();
        assert_eq!((c.hold_ms, c.ease_in_ms, c.ease_out_ms), (600, 150, 250));
        let e = ClipSpec::parse("smile:hold=600").unwrap_err().to_string();
        assert!(e.starts_with("hold=600: give a unit"), "{e}");
        let e = ClipSpec::parse("smile:ease_in=250us")
            .unwrap_err()
            .to_string();
        assert!(e.contains("whole milliseconds"), "{e}");
    }

    #[test]
    fn timing_starts_and_ends_on_neutral() {
        let mut spec = ClipSpec::new("smile");
        spec.hold_ms = 500;
        let t = ClipTiming::of(&spec);
        assert_eq!(t.weight(0), 0.0);
        assert_eq!(t.weight(t.duration_ns), 0.0);
        assert_eq!(t.weight(t.duration_ns / 2), 1.0);
        assert_eq!(t.phase(0), 0.0);
        assert_eq!(t.phase(t.duration_ns / 2), PI);
        assert!((t.phase(t.duration_ns) - 2.0 * PI).abs() < 1e-12);
        // Monotone phase.
        let mut last = -1.0;
        for i in 0..=1500 {
            let p = t.phase(i * 1_000_000);
            assert!(p >= last);
            last = p;
        }
    }
}
