//! A Maestro's settings as a head profile gives them: the `[controller]` table (model,
//! protocol, device number, CRC, baud, the board's serial timeout, how often to poll its
//! errors) and each channel's `controller = { channel = N, speed = S, acceleration = A }`.
//!
//! ```toml
//! [controller]
//! model = "mini12"           # micro6 | mini12 | mini18 | mini24 (required)
//! protocol = "compact"       # compact (default) | pololu
//! device = 12                # Pololu protocol only: the board's device number, 0..=127
//! crc = false                # append CRC-7 (the board's "Enable CRC" must match)
//! baud = 115200              # the UART's rate (a USB virtual port ignores it)
//! serial_timeout_ms = 250    # the timeout set on the board (required; see below)
//! error_poll_ms = 100        # how often Get Errors is asked
//! ```
//!
//! The serial timeout is the board's own failsafe and the last line of defence: if the host
//! dies, the board raises its serial-timeout error and moves every channel to its "on
//! startup or error" setting. It is stored on the board (Maestro Control Center, Serial
//! Settings → Timeout, and each channel's "On startup or error" = Go to its neutral); no
//! serial command sets it, so the profile states the value configured there and the driver
//! keeps its traffic well inside it. The host's watchdog (neutral ramp) must act first, so
//! the serial timeout must be longer than the profile's watchdog timeout.

use crate::head::{ControllerTable, Profile, ProfileError};

use super::wire::{DEFAULT_DEVICE_NUMBER, Framing, Protocol};

/// Which Maestro: how many channels it has and whether it takes Set Multiple Targets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Model {
    /// Micro Maestro 6: Set Target only.
    Micro6,
    /// Mini Maestro 12.
    Mini12,
    /// Mini Maestro 18.
    Mini18,
    /// Mini Maestro 24.
    Mini24,
}

impl Model {
    /// The names a profile uses, in order.
    pub const NAMES: [&'static str; 4] = ["micro6", "mini12", "mini18", "mini24"];

    fn parse(name: &str) -> Option<Model> {
        Some(match name {
            "micro6" => Model::Micro6,
            "mini12" => Model::Mini12,
            "mini18" => Model::Mini18,
            "mini24" => Model::Mini24,
            _ => return None,
        })
    }

    /// Its channel count.
    pub fn channels(self) -> u8 {
        match self {
            Model::Micro6 => 6,
            Model::Mini12 => 12,
            Model::Mini18 => 18,
            Model::Mini24 => 24,
        }
    }

    /// Whether it takes Set Multiple Targets (the Mini Maestros).
    pub fn multiple_targets(self) -> bool {
        self != Model::Micro6
    }
}

/// One profile channel on the board.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MaestroChannel {
    /// The board's channel number.
    pub channel: u8,
    /// Set Speed value, sent at start when given.
    pub speed: Option<u16>,
    /// Set Acceleration value, sent at start when given.
    pub acceleration: Option<u16>,
}

/// Everything the driver needs from the profile.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MaestroSettings {
    /// The board.
    pub model: Model,
    /// Protocol and CRC.
    pub framing: Framing,
    /// Baud rate of the port.
    pub baud: u32,
    /// The board's serial timeout, ms.
    pub serial_timeout_ms: u32,
    /// How often Get Errors is asked, ms.
    pub error_poll_ms: u32,
    /// The profile's channels on the board, profile order.
    pub channels: Vec<MaestroChannel>,
}

/// Default baud rate.
pub const DEFAULT_BAUD: u32 = 115_200;
/// Default Get Errors interval, ms.
pub const DEFAULT_ERROR_POLL_MS: u32 = 100;

const CONTROLLER_KEYS: [&str; 7] = [
    "model",
    "protocol",
    "device",
    "crc",
    "baud",
    "serial_timeout_ms",
    "error_poll_ms",
];
const CHANNEL_KEYS: [&str; 3] = ["channel", "speed", "acceleration"];

impl MaestroSettings {
    /// Reads the settings from `profile`, every error naming file, line and field.
    pub fn from_profile(profile: &Profile) -> Result<MaestroSettings, ProfileError> {
        let table = profile.controller.as_ref().ok_or_else(|| ProfileError {
            path: profile.name.clone(),
            line: 0,
            message: "a Maestro profile needs a [controller] table (model, serial_timeout_ms)"
                .to_string(),
        })?;
        table.check_keys(&CONTROLLER_KEYS)?;
        let model = match table.string("model")? {
            None => {
                return Err(
                    table.error("model", "missing (one of: micro6, mini12, mini18, mini24)")
                );
            }
            Some(m) => Model::parse(m).ok_or_else(|| {
                table.error(
                    "model",
                    format!("`{m}` is not one of: {}", Model::NAMES.join(", ")),
                )
            })?,
        };
        let framing = framing(table)?;
        let baud = table
            .int("baud", 2_000..=250_000)?
            .unwrap_or(DEFAULT_BAUD as i64) as u32;
        let serial_timeout_ms = match table.int("serial_timeout_ms", 50..=655_350)? {
            Some(t) => t as u32,
            None => {
                return Err(table.error(
                    "serial_timeout_ms",
                    "missing: set the board's serial timeout (Control Center, Serial Settings) \
                     and give the same value here; it is the last line of defence if the host dies",
                ));
            }
        };
        if let Some(w) = profile.watchdog_timeout_ms
            && w >= serial_timeout_ms
        {
            return Err(table.error(
                "serial_timeout_ms",
                format!(
                    "{serial_timeout_ms} ms is not longer than the host watchdog's {w} ms: the \
                     host's neutral ramp must act before the board's failsafe"
                ),
            ));
        }
        let error_poll_ms = table
            .int("error_poll_ms", 10..=10_000)?
            .unwrap_or(DEFAULT_ERROR_POLL_MS as i64) as u32;
        let channels = channels(profile, model)?;
        Ok(MaestroSettings {
            model,
            framing,
            baud,
            serial_timeout_ms,
            error_poll_ms,
            channels,
        })
    }
}

fn framing(table: &ControllerTable) -> Result<Framing, ProfileError> {
    let device = table.int("device", 0..=127)?;
    let protocol = match table.string("protocol")?.unwrap_or("compact") {
        "compact" => {
            if device.is_some() {
                return Err(table.error(
                    "device",
                    "only the Pololu protocol addresses a device number (protocol = \"pololu\")",
                ));
            }
            Protocol::Compact
        }
        "pololu" => Protocol::Pololu {
            device: device.unwrap_or(i64::from(DEFAULT_DEVICE_NUMBER)) as u8,
        },
        other => {
            return Err(table.error("protocol", format!("`{other}` is not compact or pololu")));
        }
    };
    Ok(Framing {
        protocol,
        crc: table.bool("crc")?.unwrap_or(false),
    })
}

fn channels(profile: &Profile, model: Model) -> Result<Vec<MaestroChannel>, ProfileError> {
    let mut out: Vec<MaestroChannel> = Vec::with_capacity(profile.channels.len());
    for (i, c) in profile.channels.iter().enumerate() {
        let table = c.controller.as_ref().ok_or_else(|| ProfileError {
            path: profile.name.clone(),
            line: 0,
            message: format!(
                "channel[{i}] ({}): missing controller = {{ channel = N }} (its Maestro channel)",
                c.name
            ),
        })?;
        table.check_keys(&CHANNEL_KEYS)?;
        let last = i64::from(model.channels()) - 1;
        let channel = table
            .int("channel", 0..=last)?
            .ok_or_else(|| table.error("channel", "missing (the Maestro channel number)"))?
            as u8;
        if let Some(j) = out.iter().position(|o| o.channel == channel) {
            return Err(table.error(
                "channel",
                format!("Maestro channel {channel} is already driven by channel[{j}]"),
            ));
        }
        out.push(MaestroChannel {
            channel,
            speed: table.int("speed", 0..=16_383)?.map(|v| v as u16),
            acceleration: table.int("acceleration", 0..=255)?.map(|v| v as u16),
        });
    }
    Ok(out)
}
