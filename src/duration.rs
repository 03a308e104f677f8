//! The one grammar of a duration, wherever one is written: command-line options
//! (`--duration 10s`), link specs (`latency=5ms,drop_at=5s`) and clip specs
//! (`smile:hold=300ms`).
//!
//! A duration is a number (integer or decimal, not negative) followed by its unit: `us` (or
//! `µs`), `ms`, `s`, `m` (minutes) or `h`, e.g. `10s`, `500ms`, `2m`, `1.5s`, `250us`. A bare
//! number is refused everywhere, with a message naming the units: `5` could mean 5 s or
//! 5 ms, and a head told the wrong one moves a thousand times too late or too early.

use std::time::Duration;

/// The longest duration accepted: 10^9 s (about 31 years).
pub const MAX_SECONDS: f64 = 1e9;

/// The units a duration may take, as the error messages list them.
pub const UNITS: &str = "us, ms, s, m or h";

/// Why a duration was refused. The message says what is wrong, not the text: the caller
/// names the option or key and quotes the value (`latency=5: give a unit ...`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DurationError {
    /// No unit after the number.
    #[error("give a unit ({UNITS}), e.g. 10s or 500ms")]
    NoUnit,
    /// The part before the unit is not a plain decimal number.
    #[error("not a duration: expected a number and a unit ({UNITS}), e.g. 10s or 500ms")]
    NotANumber,
    /// A negative duration.
    #[error("a duration cannot be negative")]
    Negative,
    /// Zero where a positive duration is needed ([`parse_positive`]).
    #[error("the duration must be above 0")]
    Zero,
    /// Past [`MAX_SECONDS`].
    #[error("a duration must be at most 1e9 s")]
    TooLong,
}

/// Parses a duration of zero or more (see the module doc for the grammar).
pub fn parse(text: &str) -> Result<Duration, DurationError> {
    let t = text.trim();
    let (number, seconds_per_unit) = split_unit(t).ok_or_else(|| {
        if t.trim_start_matches(['-', '+']).parse::<f64>().is_ok() {
            DurationError::NoUnit
        } else {
            DurationError::NotANumber
        }
    })?;
    let number = number.trim();
    // Only plain decimal numbers: no `inf`, `nan` or exponents hiding in a unit's place.
    let plain = !number.is_empty()
        && number
            .trim_start_matches(['-', '+'])
            .chars()
            .all(|c| c.is_ascii_digit() || c == '.');
    let value: f64 = match number.parse() {
        Ok(v) if plain => v,
        _ => return Err(DurationError::NotANumber),
    };
    if number.starts_with('-') {
        return Err(DurationError::Negative);
    }
    let seconds = value * seconds_per_unit;
    if !seconds.is_finite() || seconds > MAX_SECONDS {
        return Err(DurationError::TooLong);
    }
    Ok(Duration::from_secs_f64(seconds))
}

/// Parses a duration above zero (a run's length, a timeout).
pub fn parse_positive(text: &str) -> Result<Duration, DurationError> {
    let d = parse(text)?;
    if d.is_zero() {
        return Err(DurationError::Zero);
    }
    Ok(d)
}

/// Parses a duration as whole microseconds (rounded to the nearest).
pub fn parse_us(text: &str) -> Result<u64, DurationError> {
    // At most 1e15 µs: fits u64 with room to spare.
    parse(text).map(|d| (d.as_secs_f64() * 1e6).round() as u64)
}

/// Splits `10ms` into `("10", 1e-3)`; `None` without a known unit.
fn split_unit(t: &str) -> Option<(&str, f64)> {
    // Longest suffixes first: `ms` before `m` and `s`, `us` before `s`.
    const UNIT_SECONDS: [(&str, f64); 6] = [
        ("ms", 1e-3),
        ("us", 1e-6),
        ("µs", 1e-6),
        ("s", 1.0),
        ("m", 60.0),
        ("h", 3600.0),
    ];
    UNIT_SECONDS
        .iter()
        .find_map(|&(unit, scale)| t.strip_suffix(unit).map(|n| (n, scale)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_unit() {
        assert_eq!(parse("10s").unwrap(), Duration::from_secs(10));
        assert_eq!(parse("500ms").unwrap(), Duration::from_millis(500));
        assert_eq!(parse("2m").unwrap(), Duration::from_secs(120));
        assert_eq!(parse("1h").unwrap(), Duration::from_secs(3600));
        assert_eq!(parse("1.5s").unwrap(), Duration::from_millis(1500));
        assert_eq!(parse("250us").unwrap(), Duration::from_micros(250));
        assert_eq!(parse("250µs").unwrap(), Duration::from_micros(250));
        assert_eq!(parse(" 3 s ").unwrap(), Duration::from_secs(3));
        assert_eq!(parse("0s").unwrap(), Duration::ZERO);
        assert_eq!(parse_us("1.5ms").unwrap(), 1500);
    }

    #[test]
    fn refusals_name_the_fault() {
        assert!(matches!(parse("10"), Err(DurationError::NoUnit)));
        assert!(matches!(parse("-5"), Err(DurationError::NoUnit)));
        assert!(matches!(parse("-5s"), Err(DurationError::Negative)));
        assert!(matches!(parse("-0s"), Err(DurationError::Negative)));
        assert!(matches!(parse("abc"), Err(DurationError::NotANumber)));
        assert!(matches!(parse("s"), Err(DurationError::NotANumber)));
        assert!(matches!(parse("infs"), Err(DurationError::NotANumber)));
        assert!(matches!(parse("1e3s"), Err(DurationError::NotANumber)));
        assert!(matches!(parse("2e9s"), Err(DurationError::NotANumber)));
        assert!(matches!(parse("99999999999s"), Err(DurationError::TooLong)));
        assert!(matches!(parse_positive("0ms"), Err(DurationError::Zero)));
        let msg = parse("10").unwrap_err().to_string();
        assert!(msg.contains("us, ms, s, m or h"), "{msg}");
    }
}
