//! The frame-silence watchdog rule.
//!
//! While a head follows frames, a silence longer than the timeout sends every channel to
//! neutral. The timeout is, unless a command set it explicitly,
//! `max(WATCHDOG_FRAME_PERIODS × frame period, 100 ms)`, where the frame period is the
//! sender's nominal stream period (set from the rate the host announces in its Hello;
//! [`DEFAULT_FRAME_PERIOD_US`] until then). It is never below 100 ms nor above 60 s.

use super::command::{MAX_WATCHDOG_TIMEOUT_MS, MIN_WATCHDOG_TIMEOUT_MS};

/// Frame period assumed before the host announced its rate: 40 ms (25 frames/s, the rate
/// of MPEG-4 `.fap` files), giving a 120 ms timeout.
pub const DEFAULT_FRAME_PERIOD_US: u32 = 40_000;
/// Missed frame periods that trip the watchdog.
pub const WATCHDOG_FRAME_PERIODS: u64 = 3;

/// Clamps a requested timeout to the allowed 100 ms..=60 s.
pub const fn clamp_timeout_ms(ms: u32) -> u32 {
    if ms < MIN_WATCHDOG_TIMEOUT_MS {
        MIN_WATCHDOG_TIMEOUT_MS
    } else if ms > MAX_WATCHDOG_TIMEOUT_MS {
        MAX_WATCHDOG_TIMEOUT_MS
    } else {
        ms
    }
}

/// The timeout in µs for a frame period (µs) and an optional explicit timeout (ms).
pub const fn timeout_us(frame_period_us: u32, explicit_ms: Option<u32>) -> u64 {
    let ms_to_us = 1000u64;
    match explicit_ms {
        Some(ms) => clamp_timeout_ms(ms) as u64 * ms_to_us,
        None => {
            let rule = frame_period_us as u64 * WATCHDOG_FRAME_PERIODS;
            let min = MIN_WATCHDOG_TIMEOUT_MS as u64 * ms_to_us;
            let max = MAX_WATCHDOG_TIMEOUT_MS as u64 * ms_to_us;
            if rule < min {
                min
            } else if rule > max {
                max
            } else {
                rule
            }
        }
    }
}

/// The frame period in µs for a rate in frames per second (`None` for 0).
pub const fn period_for_rate_hz(rate_hz: u32) -> Option<u32> {
    match 1_000_000u32.checked_div(rate_hz) {
        Some(p) if p > 0 => Some(p),
        Some(_) => Some(1),
        None => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rule() {
        assert_eq!(timeout_us(DEFAULT_FRAME_PERIOD_US, None), 120_000);
        assert_eq!(timeout_us(16_667, None), 100_000);
        assert_eq!(timeout_us(0, None), 100_000);
        assert_eq!(timeout_us(u32::MAX, None), 60_000_000);
        assert_eq!(timeout_us(16_667, Some(5)), 100_000);
        assert_eq!(timeout_us(16_667, Some(250)), 250_000);
        assert_eq!(timeout_us(16_667, Some(u32::MAX)), 60_000_000);
        assert_eq!(period_for_rate_hz(60), Some(16_666));
        assert_eq!(period_for_rate_hz(0), None);
        assert_eq!(period_for_rate_hz(u32::MAX), Some(1));
    }
}
