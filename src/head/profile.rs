//! Calibration profiles: a head described in TOML (`examples/heads/*.toml`), checked field by
//! field, every error naming the field and its line.
//!
//! ```toml
//! name = "minimal 3-servo head"
//! head_id = 3             # the id the head answers to (255 = broadcast only)
//! max_rate_hz = 100       # highest FapFrame rate it accepts (its Hello)
//! telemetry_hz = 10       # Telemetry rate (default 10, the protocol's status rate)
//! units = "us"            # what positions are measured in, for plots (default "device units")
//! [watchdog]
//! timeout_ms = 150        # optional: fixed frame-silence timeout (else max(3 periods, 100 ms))
//! [servo]                 # servo dynamics shared by every channel (each may override)
//! lag_ms = 30             # first-order lag time constant
//! max_speed = 5000        # device units per second
//! max_accel = 150000      # device units per second squared
//! dead_band = 2           # device units
//! [[channel]]
//! name = "jaw"
//! fap = "open_jaw"        # a FAP by name or number 3..=68, weight 1
//! # terms = [{ fap = "stretch_l_cornerlip", weight = 0.6 }, { fap = 12, weight = 0.4 }]
//! gain = 0.6              # device units per FAPU of the weighted sum
//! offset = 1300           # position for a sum of 0 (default: neutral)
//! inverted = false        # mirror about neutral
//! min = 1200
//! neutral = 1300
//! max = 1900
//! max_velocity = 1500     # slew limit of the commanded position, units/s
//! max_acceleration = 20000
//! servo = { lag_ms = 40 } # per-channel servo overrides
//! controller = { channel = 0 } # this channel on a servo controller (its driver reads it)
//! [controller]            # a servo controller's own settings (read by its driver:
//!                         # see `ControllerTable`)
//! ```

use std::ops::Range;
use std::path::Path;

use fapstream_protocol::device::{
    ChannelConfig, FIRST_CHANNEL_FAP, FapTerm, FapTerms, HeadConfig, LAST_CHANNEL_FAP, MAX_TERMS,
    MAX_WATCHDOG_TIMEOUT_MS, MIN_WATCHDOG_TIMEOUT_MS, SlewLimits, TravelRange,
};
use fapstream_protocol::message::MAX_CHANNELS;
use serde::Deserialize;
use toml::Spanned;

use fapstream_protocol::device::{CalibrationError, Head};
use serde::Serialize;

use super::controller_table::ControllerTable;

/// Default Telemetry rate, Hz: the protocol's status rate (the recommended heartbeat rate of
/// `PROTOCOL.md` §5.2, which the sim uses for Telemetry too).
pub const DEFAULT_TELEMETRY_HZ: f64 = 10.0;

/// Dynamics of the actuator behind one channel, in the channel's device units (e.g. µs of
/// pulse width): the profile's `[servo]` table. The simulated head integrates them
/// (`crate::sim::head::Servo`); a real head ignores them.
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

/// Servo dynamics used when the profile gives none: a typical analogue hobby servo
/// (0.12 s per 60°, about 5500 µs/s at 11 µs per degree; 25 ms lag; 3 µs dead band).
pub const DEFAULT_SERVO: ServoModel = ServoModel {
    lag_s: 0.025,
    max_speed: 5500.0,
    max_accel: 150_000.0,
    dead_band: 3.0,
};

/// One channel of a profile: its name, the device core's calibration and the servo.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelProfile {
    /// Name (unique within the profile).
    pub name: String,
    /// Calibration for the device core.
    pub config: ChannelConfig,
    /// Dynamics of the actuator behind it.
    pub servo: ServoModel,
    /// This channel's settings on a servo controller (`controller = { channel = 0, ... }`),
    /// read by the controller's driver.
    pub controller: Option<ControllerTable>,
}

/// A head: its identity, watchdog, telemetry rate and channels.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// Human-readable name.
    pub name: String,
    /// Head id it answers to.
    pub head_id: u8,
    /// Highest frame rate it accepts, Hz (announced in its Hello).
    pub max_rate_hz: u16,
    /// Telemetry rate, Hz.
    pub telemetry_hz: f64,
    /// Fixed watchdog timeout, ms (`None`: the protocol's rule).
    pub watchdog_timeout_ms: Option<u32>,
    /// The 1-based line of `[watchdog] timeout_ms` (0 when absent), for a driver's errors
    /// about it.
    pub watchdog_line: usize,
    /// The channels, in order.
    pub channels: Vec<ChannelProfile>,
    /// The `[controller]` table, read by the servo controller's driver.
    pub controller: Option<ControllerTable>,
    /// What positions are measured in (`units`, e.g. "us"; default "device units"), as plots
    /// label their axes.
    pub units: String,
}

/// Why a profile was refused: the file, the line (1-based, 0 when unknown) and what is wrong,
/// naming the field.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{path}: line {line}: {message}")]
pub struct ProfileError {
    /// The file (or `<string>`).
    pub path: String,
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    name: Option<String>,
    head_id: Option<Spanned<i64>>,
    max_rate_hz: Option<Spanned<i64>>,
    telemetry_hz: Option<Spanned<f64>>,
    units: Option<String>,
    watchdog: Option<RawWatchdog>,
    servo: Option<RawServo>,
    controller: Option<Spanned<toml::Table>>,
    #[serde(default)]
    channel: Vec<Spanned<RawChannel>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWatchdog {
    timeout_ms: Option<Spanned<i64>>,
}

#[derive(Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawServo {
    lag_ms: Option<Spanned<f64>>,
    max_speed: Option<Spanned<f64>>,
    max_accel: Option<Spanned<f64>>,
    dead_band: Option<Spanned<f64>>,
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum RawFap {
    Number(i64),
    Name(String),
}

#[derive(Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct RawTerm {
    fap: Spanned<RawFap>,
    weight: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChannel {
    name: Spanned<String>,
    fap: Option<Spanned<RawFap>>,
    terms: Option<Spanned<Vec<RawTerm>>>,
    gain: Option<Spanned<f64>>,
    offset: Option<Spanned<f64>>,
    #[serde(default)]
    inverted: bool,
    min: Spanned<f64>,
    neutral: Spanned<f64>,
    max: Spanned<f64>,
    max_velocity: Spanned<f64>,
    max_acceleration: Spanned<f64>,
    servo: Option<RawServo>,
    controller: Option<Spanned<toml::Table>>,
}

/// 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()
        .iter()
        .take(at.min(text.len()))
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

struct Ctx<'a> {
    path: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn error(&self, span: Range<usize>, message: String) -> ProfileError {
        ProfileError {
            path: self.path.to_string(),
            line: line_of(self.text, span.start),
            message,
        }
    }

    fn finite_f32(&self, field: &str, v: &Spanned<f64>) -> Result<f32, ProfileError> {
        let x = *v.get_ref();
        if !x.is_finite() || x.abs() > f64::from(f32::MAX) {
            return Err(self.error(v.span(), format!("{field} = {x} is not a finite number")));
        }
        Ok(x as f32)
    }

    fn positive_f32(&self, field: &str, v: &Spanned<f64>) -> Result<f32, ProfileError> {
        let x = self.finite_f32(field, v)?;
        if x <= 0.0 {
            return Err(self.error(v.span(), format!("{field} = {x} must be > 0")));
        }
        Ok(x)
    }

    fn non_negative_f32(&self, field: &str, v: &Spanned<f64>) -> Result<f32, ProfileError> {
        let x = self.finite_f32(field, v)?;
        if x < 0.0 {
            return Err(self.error(v.span(), format!("{field} = {x} must be >= 0")));
        }
        Ok(x)
    }

    fn fap(
        &self,
        field: &str,
        fap: &Spanned<RawFap>,
        resolve: &dyn Fn(&str) -> Option<u8>,
    ) -> Result<u8, ProfileError> {
        let range = FIRST_CHANNEL_FAP..=LAST_CHANNEL_FAP;
        let n = match fap.get_ref() {
            RawFap::Number(n) => u8::try_from(*n).ok().filter(|n| range.contains(n)),
            RawFap::Name(name) => resolve(name).filter(|n| range.contains(n)),
        };
        n.ok_or_else(|| {
            let given = match fap.get_ref() {
                RawFap::Number(n) => n.to_string(),
                RawFap::Name(name) => format!("{name:?}"),
            };
            self.error(
                fap.span(),
                format!(
                    "{field} = {given}: unknown FAP (a name such as \"open_jaw\" or a number \
                     {FIRST_CHANNEL_FAP}..={LAST_CHANNEL_FAP})"
                ),
            )
        })
    }

    fn servo(
        &self,
        prefix: &str,
        raw: &RawServo,
        base: ServoModel,
    ) -> Result<ServoModel, ProfileError> {
        let mut s = base;
        if let Some(v) = &raw.lag_ms {
            s.lag_s = self.non_negative_f32(&format!("{prefix}lag_ms"), v)? * 1e-3;
        }
        if let Some(v) = &raw.max_speed {
            s.max_speed = self.positive_f32(&format!("{prefix}max_speed"), v)?;
        }
        if let Some(v) = &raw.max_accel {
            s.max_accel = self.positive_f32(&format!("{prefix}max_accel"), v)?;
        }
        if let Some(v) = &raw.dead_band {
            s.dead_band = self.non_negative_f32(&format!("{prefix}dead_band"), v)?;
        }
        Ok(s)
    }

    /// One `[[channel]]` table checked.
    /// Long (about 100 lines): each of a channel's fields checked in file order, each error
    /// naming its line and field.
    fn channel(
        &self,
        index: usize,
        c: &RawChannel,
        servo_base: ServoModel,
        resolve: &dyn Fn(&str) -> Option<u8>,
        whole: Range<usize>,
    ) -> Result<ChannelProfile, ProfileError> {
        let at = |f: &str| format!("channel[{index}] ({}).{f}", c.name.get_ref());
        let terms: Vec<FapTerm> = match (&c.fap, &c.terms) {
            (Some(_), Some(t)) => {
                return Err(self.error(
                    t.span(),
                    format!("{}: give fap or terms, not both", at("terms")),
                ));
            }
            (None, None) => {
                return Err(self.error(whole, format!("{}: missing (or give terms)", at("fap"))));
            }
            (Some(f), None) => vec![FapTerm {
                fap: self.fap(&at("fap"), f, resolve)?,
                weight: 1.0,
            }],
            (None, Some(t)) => {
                if t.get_ref().is_empty() || t.get_ref().len() > MAX_TERMS {
                    return Err(self.error(
                        t.span(),
                        format!(
                            "{}: 1 to {MAX_TERMS} terms (got {})",
                            at("terms"),
                            t.get_ref().len()
                        ),
                    ));
                }
                let mut out = Vec::new();
                for (i, term) in t.get_ref().iter().enumerate() {
                    let fap = self.fap(&at(&format!("terms[{i}].fap")), &term.fap, resolve)?;
                    let weight = match &term.weight {
                        Some(w) => self.finite_f32(&at(&format!("terms[{i}].weight")), w)?,
                        None => 1.0,
                    };
                    out.push(FapTerm { fap, weight });
                }
                out
            }
        };
        let terms = FapTerms::new(&terms)
            .map_err(|e| self.error(whole.clone(), format!("{}: {e}", at("terms"))))?;
        let min = self.finite_f32(&at("min"), &c.min)?;
        let neutral = self.finite_f32(&at("neutral"), &c.neutral)?;
        let max = self.finite_f32(&at("max"), &c.max)?;
        if min > max {
            return Err(self.error(
                c.min.span(),
                format!("{}: min = {min} is above max = {max}", at("min")),
            ));
        }
        if !(min..=max).contains(&neutral) {
            return Err(self.error(
                c.neutral.span(),
                format!(
                    "{}: neutral = {neutral} is outside min..max = {min}..{max}",
                    at("neutral")
                ),
            ));
        }
        let limits = SlewLimits {
            max_velocity: self.positive_f32(&at("max_velocity"), &c.max_velocity)?,
            max_acceleration: self.positive_f32(&at("max_acceleration"), &c.max_acceleration)?,
        };
        let range = TravelRange { min, neutral, max };
        let mut config = ChannelConfig::new(terms, range, limits).with_inverted(c.inverted);
        if let Some(g) = &c.gain {
            config = config.with_gain(self.finite_f32(&at("gain"), g)?);
        }
        if let Some(o) = &c.offset {
            config = config.with_offset(self.finite_f32(&at("offset"), o)?);
        }
        config.validate().map_err(|e| {
            self.error(
                whole,
                format!("channel[{index}] ({}): {e}", c.name.get_ref()),
            )
        })?;
        let servo = match &c.servo {
            Some(raw) => self.servo(&at("servo."), raw, servo_base)?,
            None => servo_base,
        };
        let controller = c.controller.as_ref().map(|t| {
            ControllerTable::new(
                self.path,
                line_of(self.text, t.span().start),
                &at("controller"),
                t.get_ref().clone(),
            )
        });
        Ok(ChannelProfile {
            name: c.name.get_ref().clone(),
            config,
            servo,
            controller,
        })
    }
}

impl Profile {
    /// Reads and checks a profile file. `resolve` maps FAP names to numbers (for example
    /// `fapstream::fap::table::by_name`); numbers 3..=68 are always accepted.
    pub fn load(
        path: &Path,
        resolve: &dyn Fn(&str) -> Option<u8>,
    ) -> Result<Profile, ProfileError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ProfileError {
            path: shown.clone(),
            line: 0,
            message: format!("cannot read: {e}"),
        })?;
        Profile::parse(&text, &shown, resolve)
    }

    /// Parses and checks profile text; `path` names it in errors.
    /// Long (about 100 lines): the profile's checks in file order, each naming its line.
    pub fn parse(
        text: &str,
        path: &str,
        resolve: &dyn Fn(&str) -> Option<u8>,
    ) -> Result<Profile, ProfileError> {
        let cx = Ctx { path, text };
        let raw: RawProfile = toml::from_str(text).map_err(|e| ProfileError {
            path: path.to_string(),
            line: e.span().map_or(0, |s| line_of(text, s.start)),
            message: e.message().trim().to_string(),
        })?;
        let head_id = match &raw.head_id {
            Some(v) => u8::try_from(*v.get_ref()).map_err(|_| {
                cx.error(
                    v.span(),
                    format!("head_id = {} must be 0..=255", v.get_ref()),
                )
            })?,
            None => 1,
        };
        let max_rate_hz = match &raw.max_rate_hz {
            Some(v) => u16::try_from(*v.get_ref())
                .ok()
                .filter(|&r| r > 0)
                .ok_or_else(|| {
                    cx.error(
                        v.span(),
                        format!("max_rate_hz = {} must be 1..=65535", v.get_ref()),
                    )
                })?,
            None => 100,
        };
        let telemetry_hz = match &raw.telemetry_hz {
            Some(v) => {
                let x = *v.get_ref();
                if !(x > 0.0 && x <= 1000.0) {
                    return Err(
                        cx.error(v.span(), format!("telemetry_hz = {x} must be in (0, 1000]"))
                    );
                }
                x
            }
            None => DEFAULT_TELEMETRY_HZ,
        };
        let watchdog_timeout_ms = match raw.watchdog.as_ref().and_then(|w| w.timeout_ms.as_ref()) {
            Some(v) => {
                let range = i64::from(MIN_WATCHDOG_TIMEOUT_MS)..=i64::from(MAX_WATCHDOG_TIMEOUT_MS);
                if !range.contains(v.get_ref()) {
                    return Err(cx.error(
                        v.span(),
                        format!(
                            "watchdog.timeout_ms = {} must be {MIN_WATCHDOG_TIMEOUT_MS}..={MAX_WATCHDOG_TIMEOUT_MS}",
                            v.get_ref()
                        ),
                    ));
                }
                Some(*v.get_ref() as u32)
            }
            None => None,
        };
        let watchdog_line = raw
            .watchdog
            .as_ref()
            .and_then(|w| w.timeout_ms.as_ref())
            .map_or(0, |v| line_of(text, v.span().start));
        let servo_base = match &raw.servo {
            Some(s) => cx.servo("servo.", s, DEFAULT_SERVO)?,
            None => DEFAULT_SERVO,
        };
        if raw.channel.is_empty() {
            return Err(cx.error(0..0, "no [[channel]] given (at least one)".into()));
        }
        if raw.channel.len() > MAX_CHANNELS {
            return Err(cx.error(
                raw.channel[MAX_CHANNELS].span(),
                format!("{} channels: at most {MAX_CHANNELS}", raw.channel.len()),
            ));
        }
        let mut channels: Vec<ChannelProfile> = Vec::new();
        for (index, c) in raw.channel.iter().enumerate() {
            let inner = c.get_ref();
            if inner.name.get_ref().trim().is_empty() {
                return Err(cx.error(inner.name.span(), format!("channel[{index}].name is empty")));
            }
            if let Some(first) = channels
                .iter()
                .position(|p| &p.name == inner.name.get_ref())
            {
                return Err(cx.error(
                    inner.name.span(),
                    format!(
                        "channel[{index}].name = {:?}: duplicate channel (also channel[{first}])",
                        inner.name.get_ref()
                    ),
                ));
            }
            channels.push(cx.channel(index, inner, servo_base, resolve, c.span())?);
        }
        let controller = raw.controller.as_ref().map(|t| {
            ControllerTable::new(
                path,
                line_of(text, t.span().start),
                "controller",
                t.get_ref().clone(),
            )
        });
        Ok(Profile {
            controller,
            name: raw.name.unwrap_or_else(|| path.to_string()),
            head_id,
            max_rate_hz,
            telemetry_hz,
            watchdog_timeout_ms,
            watchdog_line,
            channels,
            units: raw.units.unwrap_or_else(|| "device units".to_string()),
        })
    }

    /// The device core's head settings (watchdog).
    pub fn head_config(&self) -> HeadConfig {
        HeadConfig {
            watchdog_timeout_ms: self.watchdog_timeout_ms,
            ..HeadConfig::default()
        }
    }

    /// The calibration table for the device core.
    pub fn channel_configs(&self) -> Vec<ChannelConfig> {
        self.channels.iter().map(|c| c.config).collect()
    }

    /// The device core's head with this calibration, every channel at neutral. A parsed
    /// profile has been checked field by field, so this fails only where the core's own
    /// checks are stricter; the error then names the profile.
    pub fn build_head(&self) -> Result<Head<MAX_CHANNELS>, ProfileError> {
        Head::new(&self.channel_configs(), self.head_config()).map_err(|e: CalibrationError| {
            ProfileError {
                path: self.name.clone(),
                line: 0,
                message: format!("calibration refused by the device core: {e}"),
            }
        })
    }

    /// Each channel's neutral position, channel order.
    pub fn neutrals(&self) -> Vec<f32> {
        self.channels
            .iter()
            .map(|c| c.config.range.neutral)
            .collect()
    }
}
