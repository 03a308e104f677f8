//! Telemetry counters of the device core: the wire type itself
//! ([`TelemetryCounters`], `PROTOCOL.md` §5.8), so the core's counts and what Telemetry
//! carries are one list of fields.
//!
//! All counters are `u32` and wrap around (modulo 2^32); they never saturate or panic.

pub use crate::message::TelemetryCounters as Counters;

/// Adds one to a wrapping counter.
pub(crate) fn bump(counter: &mut u32) {
    *counter = counter.wrapping_add(1);
}
