//! Per-channel calibration: which FAPs drive an actuator and how, its travel and its limits.
//!
//! A channel's target in device units is
//!
//! ```text
//! raw    = offset + gain * Σ weight_i * fap_i          (fap_i in FAPU, as f32)
//! raw    = 2 * neutral - raw        if inverted        (mirror about neutral)
//! target = clamp(raw, min, max)
//! ```
//!
//! With the usual `offset = neutral`, the neutral face (every FAP 0) puts the actuator at
//! neutral and `inverted` turns the direction of travel around neutral.

use core::fmt;

use super::follower::SlewLimits;
use crate::fap_set::{FAP_COUNT, FapMask};

/// Most FAPs one channel can sum.
pub const MAX_TERMS: usize = 4;
/// Lowest FAP number a channel may use (FAP 1 and 2 are structured, not positions).
pub const FIRST_CHANNEL_FAP: u8 = 3;
/// Highest FAP number a channel may use.
pub const LAST_CHANNEL_FAP: u8 = FAP_COUNT as u8;

/// One term of a channel's weighted sum: `weight * value of FAP fap`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FapTerm {
    /// FAP number, 3..=68.
    pub fap: u8,
    /// Weight (finite; may be negative).
    pub weight: f32,
}

/// The 1..=[`MAX_TERMS`] FAP terms of one channel (fixed storage, no allocation).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FapTerms {
    items: [FapTerm; MAX_TERMS],
    len: u8,
}

impl FapTerms {
    /// A single FAP with weight 1.
    pub const fn one(fap: u8) -> Self {
        let blank = FapTerm { fap, weight: 0.0 };
        let mut items = [blank; MAX_TERMS];
        items[0].weight = 1.0;
        FapTerms { items, len: 1 }
    }

    /// Terms from a slice of 1..=[`MAX_TERMS`] entries.
    pub fn new(terms: &[FapTerm]) -> Result<Self, ChannelError> {
        if terms.is_empty() {
            return Err(ChannelError::NoTerms);
        }
        if terms.len() > MAX_TERMS {
            return Err(ChannelError::TooManyTerms { count: terms.len() });
        }
        let mut items = [FapTerm {
            fap: 0,
            weight: 0.0,
        }; MAX_TERMS];
        for (slot, term) in items.iter_mut().zip(terms) {
            *slot = *term;
        }
        Ok(FapTerms {
            items,
            len: terms.len() as u8,
        })
    }

    /// The terms in use.
    pub fn as_slice(&self) -> &[FapTerm] {
        self.items.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// Number of terms (1..=[`MAX_TERMS`]).
    pub fn len(&self) -> usize {
        self.as_slice().len()
    }

    /// Always false for terms built by [`FapTerms::one`] or [`FapTerms::new`].
    pub fn is_empty(&self) -> bool {
        self.as_slice().is_empty()
    }
}

/// Travel of one actuator in device units (µs, ticks, degrees...): `min <= neutral <= max`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TravelRange {
    /// Lowest position ever commanded.
    pub min: f32,
    /// Rest position: where the watchdog and "go to neutral" send the actuator.
    pub neutral: f32,
    /// Highest position ever commanded.
    pub max: f32,
}

impl TravelRange {
    /// The travel `min..=max` resting at `neutral`.
    pub const fn new(min: f32, neutral: f32, max: f32) -> Self {
        TravelRange { min, neutral, max }
    }
}

/// Calibration of one channel (one actuator).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ChannelConfig {
    /// The FAPs summed (one FAP, or a weighted sum of up to [`MAX_TERMS`]).
    pub terms: FapTerms,
    /// Device units per FAPU of the weighted sum.
    pub gain: f32,
    /// Device position for a weighted sum of 0 (usually `range.neutral`).
    pub offset: f32,
    /// Mirror the mapped value about `range.neutral` (mounting on the other side).
    pub inverted: bool,
    /// Travel; targets are clamped into it.
    pub range: TravelRange,
    /// Velocity and acceleration limits of the commanded position.
    pub limits: SlewLimits,
}

impl ChannelConfig {
    /// A channel driven by `terms` with gain 1, offset at neutral, not inverted.
    pub const fn new(terms: FapTerms, range: TravelRange, limits: SlewLimits) -> Self {
        ChannelConfig {
            terms,
            gain: 1.0,
            offset: range.neutral,
            inverted: false,
            range,
            limits,
        }
    }

    /// The same channel with `gain` device units per FAPU.
    pub const fn with_gain(mut self, gain: f32) -> Self {
        self.gain = gain;
        self
    }

    /// The same channel with the given `offset`.
    pub const fn with_offset(mut self, offset: f32) -> Self {
        self.offset = offset;
        self
    }

    /// The same channel, inverted (or not) about neutral.
    pub const fn with_inverted(mut self, inverted: bool) -> Self {
        self.inverted = inverted;
        self
    }

    /// Checks FAP numbers (3..=68), finite numbers, `min <= neutral <= max` and positive limits.
    pub fn validate(&self) -> Result<(), ChannelError> {
        if self.terms.is_empty() {
            return Err(ChannelError::NoTerms);
        }
        for (i, term) in self.terms.as_slice().iter().enumerate() {
            let index = i as u8;
            if !(FIRST_CHANNEL_FAP..=LAST_CHANNEL_FAP).contains(&term.fap) {
                return Err(ChannelError::FapOutOfRange {
                    term: index,
                    fap: term.fap,
                });
            }
            if !term.weight.is_finite() {
                return Err(ChannelError::NotFinite {
                    field: Field::Weight { term: index },
                });
            }
        }
        let r = &self.range;
        let l = &self.limits;
        let finite = [
            (Field::Gain, self.gain),
            (Field::Offset, self.offset),
            (Field::Min, r.min),
            (Field::Neutral, r.neutral),
            (Field::Max, r.max),
            (Field::MaxVelocity, l.max_velocity),
            (Field::MaxAcceleration, l.max_acceleration),
        ];
        for (field, value) in finite {
            if !value.is_finite() {
                return Err(ChannelError::NotFinite { field });
            }
        }
        if !(r.min <= r.neutral && r.neutral <= r.max) {
            return Err(ChannelError::RangeOrder {
                min: r.min,
                neutral: r.neutral,
                max: r.max,
            });
        }
        for (field, value) in [
            (Field::MaxVelocity, l.max_velocity),
            (Field::MaxAcceleration, l.max_acceleration),
        ] {
            if value <= 0.0 {
                return Err(ChannelError::NonPositiveLimit { field, value });
            }
        }
        Ok(())
    }

    /// The target for the held FAP values `faps` (indexed by FAP number - 1), or `None`
    /// when none of this channel's FAPs is in `known` (the channel then rests at neutral).
    /// FAPs of the sum that are not in `known` count as 0.
    pub fn target(&self, faps: &[i32; FAP_COUNT], known: FapMask) -> Option<f32> {
        let mut any = false;
        let mut sum = 0.0f32;
        for term in self.terms.as_slice() {
            let n = usize::from(term.fap);
            if known.contains(n) {
                any = true;
                let value = faps.get(n.wrapping_sub(1)).copied().unwrap_or(0);
                sum += term.weight * value as f32;
            }
        }
        any.then(|| self.map(sum))
    }

    /// Maps a weighted FAP sum to a device position inside the travel range. Sums that
    /// overflow f32 clamp to `min` or `max`; one that overflows to NaN maps to neutral.
    pub fn map(&self, sum: f32) -> f32 {
        let mut raw = self.offset + self.gain * sum;
        if self.inverted {
            raw = 2.0 * self.range.neutral - raw;
        }
        if raw.is_nan() {
            return self.range.neutral;
        }
        raw.max(self.range.min).min(self.range.max)
    }
}

/// A calibration field, for error messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Field {
    /// The weight of term `term` (0-based).
    Weight {
        /// Index of the term in the channel's sum.
        term: u8,
    },
    /// `gain`.
    Gain,
    /// `offset`.
    Offset,
    /// `range.min`.
    Min,
    /// `range.neutral`.
    Neutral,
    /// `range.max`.
    Max,
    /// `limits.max_velocity`.
    MaxVelocity,
    /// `limits.max_acceleration`.
    MaxAcceleration,
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Field::Weight { term } => write!(f, "terms[{term}].weight"),
            Field::Gain => f.write_str("gain"),
            Field::Offset => f.write_str("offset"),
            Field::Min => f.write_str("range.min"),
            Field::Neutral => f.write_str("range.neutral"),
            Field::Max => f.write_str("range.max"),
            Field::MaxVelocity => f.write_str("limits.max_velocity"),
            Field::MaxAcceleration => f.write_str("limits.max_acceleration"),
        }
    }
}

/// Why one channel's calibration is invalid.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ChannelError {
    /// The channel sums no FAP.
    NoTerms,
    /// More than [`MAX_TERMS`] terms.
    TooManyTerms {
        /// How many were given.
        count: usize,
    },
    /// A FAP number outside 3..=68.
    FapOutOfRange {
        /// Index of the term (0-based).
        term: u8,
        /// The number given.
        fap: u8,
    },
    /// A NaN or infinite number.
    NotFinite {
        /// Which field.
        field: Field,
    },
    /// Not `min <= neutral <= max`.
    RangeOrder {
        /// `range.min` given.
        min: f32,
        /// `range.neutral` given.
        neutral: f32,
        /// `range.max` given.
        max: f32,
    },
    /// A velocity or acceleration limit that is zero or negative.
    NonPositiveLimit {
        /// Which limit.
        field: Field,
        /// The value given.
        value: f32,
    },
}

impl fmt::Display for ChannelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ChannelError::NoTerms => f.write_str("no FAP terms (need 1 to 4)"),
            ChannelError::TooManyTerms { count } => {
                write!(f, "{count} FAP terms (at most {MAX_TERMS})")
            }
            ChannelError::FapOutOfRange { term, fap } => write!(
                f,
                "terms[{term}].fap = {fap} (must be {FIRST_CHANNEL_FAP}..={LAST_CHANNEL_FAP})"
            ),
            ChannelError::NotFinite { field } => write!(f, "{field} is not a finite number"),
            ChannelError::RangeOrder { min, neutral, max } => write!(
                f,
                "range needs min <= neutral <= max (got {min}, {neutral}, {max})"
            ),
            ChannelError::NonPositiveLimit { field, value } => {
                write!(f, "{field} must be > 0 (got {value})")
            }
        }
    }
}

/// Why a calibration table is invalid.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CalibrationError {
    /// The table has no channel.
    NoChannels,
    /// More channels than the head's capacity `N`.
    TooManyChannels {
        /// Channels given.
        count: usize,
        /// The head's capacity.
        capacity: usize,
    },
    /// Channel `index` (0-based) is invalid.
    Channel {
        /// Index of the channel in the table.
        index: usize,
        /// What is wrong with it.
        error: ChannelError,
    },
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CalibrationError::NoChannels => f.write_str("calibration has no channels"),
            CalibrationError::TooManyChannels { count, capacity } => write!(
                f,
                "calibration has {count} channels, the head holds at most {capacity}"
            ),
            CalibrationError::Channel { index, error } => write!(f, "channel {index}: {error}"),
        }
    }
}

impl core::error::Error for ChannelError {}
impl core::error::Error for CalibrationError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            CalibrationError::Channel { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// Validates a whole table for a head holding at most `capacity` channels.
pub fn validate_table(channels: &[ChannelConfig], capacity: usize) -> Result<(), CalibrationError> {
    if channels.is_empty() {
        return Err(CalibrationError::NoChannels);
    }
    if channels.len() > capacity {
        return Err(CalibrationError::TooManyChannels {
            count: channels.len(),
            capacity,
        });
    }
    for (index, channel) in channels.iter().enumerate() {
        channel
            .validate()
            .map_err(|error| CalibrationError::Channel { index, error })?;
    }
    Ok(())
}
