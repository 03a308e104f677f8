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
    pub fn validate(&self) -> Result<(), String> {
        if self.ms == 0 || self.ms > MAX_CLIP_MS {
            return Err(format!("clip ms {}: expected 1..={MAX_CLIP_MS}", self.ms));
        }
        if self.hold_ms > self.ms {
            return Err(format!(
                "clip hold_ms {} is longer than the clip ({} ms)",
                self.hold_ms, self.ms
            ));
        }
        for (name, v) in [("gamma", self.gamma), ("tau", self.tau)] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return Err(format!("clip {name} must be finite"));
            }
        }
        Ok(())
    }

    /// Parses the command line form `NAME[:key=value,...]` with keys `ms`, `hold`,
    /// `ease_in`, `ease_out`, `gamma`, `tau` (e.g. `smile:gamma=1.2,tau=1.5,ms=1500`), with
    /// the defaults of [`ClipSpec::new`]. The one grammar of `--play`, for `stream` and
    /// `trial` alike.
    pub fn parse(s: &str) -> Result<ClipSpec, String> {
        let (name, rest) = s.split_once(':').unwrap_or((s, ""));
        let name = name.trim();
        if name.is_empty() {
            return Err(format!("{s:?}: expected EXPRESSION[:key=value,...]"));
        }
        let mut clip = ClipSpec::new(name);
        for part in rest.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| format!("{part:?}: expected key=value"))?;
            let (k, v) = (k.trim(), v.trim());
            let int = || {
                v.parse::<u64>()
                    .map_err(|_| format!("{k}={v:?}: expected whole milliseconds"))
            };
            let float = || {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| format!("{k}={v:?}: expected a number"))
            };
            match k {
                "ms" => clip.ms = int()?,
                "hold" | "hold_ms" => clip.hold_ms = int()?,
                "ease_in" | "ease_in_ms" => clip.ease_in_ms = int()?,
                "ease_out" | "ease_out_ms" => clip.ease_out_ms = int()?,
                "gamma" => clip.gamma = Some(float()?),
                "tau" => clip.tau = Some(float()?),
                _ => {
                    return Err(format!(
                        "{k:?}: unknown clip key (ms, hold, ease_in, ease_out, gamma, tau)"
                    ));
                }
            }
        }
        clip.validate()?;
        Ok(clip)
    }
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
        assert!(ClipSpec::parse("smile:ms=100,hold=200").is_err());
        assert!(ClipSpec::parse(":ms=100").is_err());
        assert!(ClipSpec::parse("smile:tau=nan").is_err());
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
