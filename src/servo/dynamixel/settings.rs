//! A Dynamixel head's settings, read from its profile: the `[controller]` table and each
//! channel's `controller = { id = N }`, every error naming the file, the line and the field.
//!
//! ```toml
//! [controller]
//! watchdog_ms = 200      # the servos' Bus Watchdog (20 ms units, 20..=2540; 0 = off)
//! read_hz = 50           # how often Present Position is read back (0 = never)
//! read_timeout_ms = 5    # how long past the packets' own time an answer may take
//! profile_velocity = true # also set each servo's own speed limit from max_velocity
//!
//! [[channel]]
//! # ...
//! controller = { id = 1 } # the servo's bus id
//! ```

use std::time::Duration;

use crate::head::{Profile, ProfileError};

use super::table::{TICKS_PER_S_PER_VELOCITY_UNIT, WATCHDOG_UNIT_MS};

/// The Bus Watchdog when the profile sets none, ms.
pub const DEFAULT_WATCHDOG_MS: u32 = 200;
/// The read-back rate when the profile sets none, Hz.
pub const DEFAULT_READ_HZ: f64 = 50.0;
/// The answer slack when the profile sets none, ms (a USB adapter's latency timer at 1 ms,
/// plus scheduling).
pub const DEFAULT_READ_TIMEOUT_MS: u64 = 5;
/// How much faster than the channel's `max_velocity` the servo's own Profile Velocity lets
/// it move (the host's slew limit stays the one that shapes motion; the servo's catches a
/// jump, e.g. the first move to neutral).
pub const PROFILE_VELOCITY_MARGIN: f64 = 1.25;

/// One channel's servo.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoSettings {
    /// The channel's name.
    pub channel: String,
    /// The servo's bus id.
    pub id: u8,
    /// Profile Velocity to write at start (0.229 rev/min units; 0 = none).
    pub profile_velocity: u32,
}

/// Everything the driver needs from the profile.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamixelSettings {
    /// The servos, in channel order.
    pub servos: Vec<ServoSettings>,
    /// Bus Watchdog value (20 ms units, 0 = off).
    pub watchdog_units: u8,
    /// The shortest time between two Sync Reads (`None`: never read).
    pub read_interval: Option<Duration>,
    /// How long past the packets' own time an answer may take.
    pub read_timeout: Duration,
}

impl DynamixelSettings {
    /// The settings of `profile`, checked.
    pub fn from_profile(profile: &Profile) -> Result<DynamixelSettings, ProfileError> {
        let mut watchdog_ms = DEFAULT_WATCHDOG_MS;
        let mut read_hz = DEFAULT_READ_HZ;
        let mut read_timeout_ms = DEFAULT_READ_TIMEOUT_MS;
        let mut set_velocity = true;
        if let Some(t) = &profile.controller {
            t.check_keys(&[
                "watchdog_ms",
                "read_hz",
                "read_timeout_ms",
                "profile_velocity",
            ])?;
            if let Some(ms) = t.int("watchdog_ms", 0..=2540)? {
                if ms != 0 && ms < 40 {
                    return Err(t.error(
                        "watchdog_ms",
                        "below 40 ms the watchdog would fire between two control ticks",
                    ));
                }
                watchdog_ms = ms as u32;
            }
            read_hz = t.float("read_hz", 0.0..=1000.0)?.unwrap_or(read_hz);
            read_timeout_ms = t
                .int("read_timeout_ms", 1..=100)?
                .map_or(read_timeout_ms, |n| n as u64);
            set_velocity = t.bool("profile_velocity")?.unwrap_or(true);
        }
        let mut servos: Vec<ServoSettings> = Vec::with_capacity(profile.channels.len());
        for (i, c) in profile.channels.iter().enumerate() {
            let missing = || ProfileError {
                path: profile.name.clone(),
                line: 0,
                message: format!(
                    "channel[{i}] ({}): a Dynamixel channel needs controller = {{ id = N }} (the servo's bus id)",
                    c.name
                ),
            };
            let t = c.controller.as_ref().ok_or_else(missing)?;
            t.check_keys(&["id"])?;
            let id = t.int("id", 0..=252)?.ok_or_else(missing)? as u8;
            if let Some(other) = servos.iter().find(|s| s.id == id) {
                return Err(t.error(
                    "id",
                    format!("id {id} already drives channel {}", other.channel),
                ));
            }
            let velocity = f64::from(c.config.limits.max_velocity);
            let profile_velocity = if set_velocity && velocity.is_finite() && velocity > 0.0 {
                (velocity * PROFILE_VELOCITY_MARGIN / TICKS_PER_S_PER_VELOCITY_UNIT)
                    .ceil()
                    .clamp(1.0, 32_767.0) as u32
            } else {
                0
            };
            servos.push(ServoSettings {
                channel: c.name.clone(),
                id,
                profile_velocity,
            });
        }
        Ok(DynamixelSettings {
            servos,
            watchdog_units: watchdog_ms.div_ceil(WATCHDOG_UNIT_MS) as u8,
            read_interval: (read_hz > 0.0).then(|| Duration::from_secs_f64(1.0 / read_hz)),
            read_timeout: Duration::from_millis(read_timeout_ms),
        })
    }

    /// The servos' bus ids, channel order.
    pub fn ids(&self) -> Vec<u8> {
        self.servos.iter().map(|s| s.id).collect()
    }
}
