//! The demo's servo boards: an emulated Pololu Mini Maestro 12 driven through
//! `head12-maestro.toml` and an emulated chain of twelve Dynamixel X-series servos driven
//! through `head12-dynamixel.toml` ([`crate::sim::emulators`]), each on a pseudo-terminal
//! and fed as one more of the demo's sinks by address (`maestro://PTY?profile=...`,
//! `dynamixel://PTY?baud=...&profile=...`). The profiles are built in; the copies the sinks
//! load are written to the output directory. After the stream, what each board recorded is
//! written there as CSV, checked against its profile (targets taken, within the limits, no
//! error, neutral then released) and reported in one line; a board that took nothing or
//! raised errors fails the demo.
//!
//! Here the boards start, stop and are set up from their profiles; `maestro` and
//! `dynamixel` each hold one board's record (its CSV, its check, its line).

mod dynamixel;
mod maestro;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use super::DemoError;
use crate::engine::EngineStatus;
use crate::head::Profile;
use crate::servo::dynamixel::DynamixelSettings;
use crate::servo::maestro::MaestroSettings;
use crate::servo::maestro::wire::{DEFAULT_DEVICE_NUMBER, Protocol};
use crate::sim::emulators::dynamixel::{DynamixelBus, Servo};
use crate::sim::emulators::maestro::{BoardConfig, Maestro};
use dynamixel::BusRecord;
use maestro::MaestroRecord;

/// The Maestro's profile, built in (`examples/heads/head12-maestro.toml`).
const MAESTRO_PROFILE: &str = include_str!("../../../examples/heads/head12-maestro.toml");
/// The Dynamixel chain's profile, built in (`examples/heads/head12-dynamixel.toml`).
const DYNAMIXEL_PROFILE: &str = include_str!("../../../examples/heads/head12-dynamixel.toml");
/// The Maestro's record in the output directory.
pub(super) const MAESTRO_RECORD: &str = "maestro-board.csv";
/// The Dynamixel chain's record in the output directory.
pub(super) const DYNAMIXEL_RECORD: &str = "dynamixel-bus.csv";
/// The copy of the Maestro's profile its sink loads, in the output directory.
const MAESTRO_PROFILE_FILE: &str = "head12-maestro.toml";
/// The copy of the Dynamixel chain's profile its sink loads, in the output directory.
const DYNAMIXEL_PROFILE_FILE: &str = "head12-dynamixel.toml";
/// The files the boards leave in the output directory, each with what it is (for the page).
pub(super) const FILES: [(&str, &str); 4] = [
    (
        MAESTRO_PROFILE_FILE,
        "the Maestro's profile, a copy of the built-in examples/heads/head12-maestro.toml",
    ),
    (
        MAESTRO_RECORD,
        "every target the emulated Maestro took, with its time",
    ),
    (
        DYNAMIXEL_PROFILE_FILE,
        "the Dynamixel chain's profile, a copy of the built-in examples/heads/head12-dynamixel.toml",
    ),
    (
        DYNAMIXEL_RECORD,
        "every Goal Position the emulated servos took, with its time",
    ),
];
/// The Dynamixel bus's baud rate (a U2D2 at the profile's 1 Mbaud).
const DYNAMIXEL_BAUD: u32 = 1_000_000;
/// How much wider than the profile's limits the servos' own Min/Max Position Limits are set
/// (ticks), as the profile's bring-up says.
const SERVO_LIMIT_MARGIN: i32 = 20;
/// Model numbers (ROBOTIS e-Manual): XL330-M288 for the face, XM430-W350 for the neck.
const XL330_M288: u16 = 1200;
const XM430_W350: u16 = 1020;

/// A board's profile: the built-in text written to the output directory, and parsed.
struct BoardProfile {
    file: PathBuf,
    profile: Profile,
}

impl std::fmt::Display for BoardProfile {
    /// Where the sink loaded it from, and what it is a copy of.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = self.file.file_name().unwrap_or_default().to_string_lossy();
        write!(
            f,
            "{}, a copy of the built-in examples/heads/{name}",
            self.file.display()
        )
    }
}

impl BoardProfile {
    /// Writes `text` to `out/name` and parses it.
    fn write(out: &Path, name: &str, text: &str) -> Result<BoardProfile, DemoError> {
        let file = out.join(name);
        std::fs::write(&file, text)
            .map_err(DemoError::io(format!("writing {}", file.display())))?;
        let profile = Profile::parse(
            text,
            &file.display().to_string(),
            &crate::fap::number_by_name,
        )?;
        Ok(BoardProfile { file, profile })
    }
}

/// The running boards, with what checking them needs.
pub(super) struct Boards {
    maestro: Maestro,
    maestro_profile: BoardProfile,
    /// The board channel of each profile channel.
    maestro_channels: Vec<usize>,
    bus: DynamixelBus,
    bus_profile: BoardProfile,
    /// The servo id of each profile channel.
    ids: Vec<u8>,
}

impl Boards {
    /// Writes both profiles to `out` and starts both boards, each set up as its profile's
    /// bring-up says (homes and serial timeout; ids, models and position limits).
    pub(super) fn start(out: &Path) -> Result<Boards, DemoError> {
        let maestro_profile = BoardProfile::write(out, MAESTRO_PROFILE_FILE, MAESTRO_PROFILE)?;
        let settings = MaestroSettings::from_profile(&maestro_profile.profile)?;
        let maestro_channels: Vec<usize> = settings
            .channels
            .iter()
            .map(|c| usize::from(c.channel))
            .collect();
        // "On startup or error": each channel's neutral; a channel the profile leaves unused off.
        let mut home = vec![0; usize::from(settings.model.channels())];
        for (c, &ch) in maestro_profile
            .profile
            .channels
            .iter()
            .zip(&maestro_channels)
        {
            if let Some(h) = home.get_mut(ch) {
                *h = (c.config.range.neutral * 4.0).round() as u16;
            }
        }
        let device = match settings.framing.protocol {
            Protocol::Pololu { device } => device,
            Protocol::Compact => DEFAULT_DEVICE_NUMBER,
        };
        let config = BoardConfig {
            channels: home.len(),
            device,
            crc: settings.framing.crc,
            serial_timeout_ms: u64::from(settings.serial_timeout_ms),
            home,
        };
        let bus_profile = BoardProfile::write(out, DYNAMIXEL_PROFILE_FILE, DYNAMIXEL_PROFILE)?;
        let ids: Vec<u8> = DynamixelSettings::from_profile(&bus_profile.profile)?
            .servos
            .iter()
            .map(|s| s.id)
            .collect();
        let servos = (bus_profile.profile.channels.iter().zip(&ids))
            .map(|(c, &id)| {
                let r = c.config.range;
                let model = if c.name.starts_with("neck") {
                    XM430_W350
                } else {
                    XL330_M288
                };
                let (min, max) = (r.min.floor() as i32, r.max.ceil() as i32);
                Servo::new(
                    id,
                    model,
                    r.neutral.round() as i32,
                    min - SERVO_LIMIT_MARGIN,
                    max + SERVO_LIMIT_MARGIN,
                )
            })
            .collect();
        // The Maestro's serial timeout counts from power-up: both start just before the
        // stream opens its sinks.
        let maestro = Maestro::start(config).map_err(DemoError::io(
            "starting the emulated Maestro on a pseudo-terminal",
        ))?;
        let bus = DynamixelBus::start(servos).map_err(DemoError::io(
            "starting the emulated Dynamixel bus on a pseudo-terminal",
        ))?;
        Ok(Boards {
            maestro,
            maestro_profile,
            maestro_channels,
            bus,
            bus_profile,
            ids,
        })
    }

    /// The boards' sink addresses: the Maestro's, then the Dynamixel chain's.
    pub(super) fn addresses(&self) -> [String; 2] {
        [
            format!(
                "maestro://{}?profile={}",
                self.maestro.path,
                super::stream::in_address(&self.maestro_profile.file)
            ),
            format!(
                "dynamixel://{}?baud={DYNAMIXEL_BAUD}&profile={}",
                self.bus.slave.display(),
                super::stream::in_address(&self.bus_profile.file)
            ),
        ]
    }

    /// Stops both boards and writes what they recorded to `out`.
    pub(super) fn stop(self, out: &Path) -> Result<Recorded, DemoError> {
        let [maestro_address, bus_address] = self.addresses();
        let maestro_pty = self.maestro.path.clone();
        let bus_pty = self.bus.slave.display().to_string();
        let origin = self.bus.origin;
        let recorded = Recorded {
            maestro: MaestroRecord {
                address: maestro_address,
                pty: maestro_pty,
                profile: self.maestro_profile,
                channels: self.maestro_channels,
                board: self.maestro.stop(),
                file: out.join(MAESTRO_RECORD),
            },
            bus: BusRecord {
                address: bus_address,
                pty: bus_pty,
                profile: self.bus_profile,
                ids: self.ids,
                state: self.bus.stop(),
                origin,
                file: out.join(DYNAMIXEL_RECORD),
            },
        };
        recorded.maestro.write()?;
        recorded.bus.write()?;
        Ok(recorded)
    }
}

/// What the boards recorded over the stream.
pub(super) struct Recorded {
    maestro: MaestroRecord,
    bus: BusRecord,
}

/// Writes `text` to `file`.
fn write_text(file: &Path, text: &str) -> Result<(), DemoError> {
    std::fs::write(file, text).map_err(DemoError::io(format!("writing {}", file.display())))
}

/// Frames the engine sent to the sink at `address`.
fn frames_sent(status: &EngineStatus, address: &str) -> u64 {
    (status.sinks.iter())
        .find(|k| k.address == address)
        .map_or(0, |k| k.sent)
}

/// Both boards checked and reported, one line each (see the module docs).
pub(super) fn report(r: &Recorded, status: &EngineStatus) -> Result<Vec<String>, DemoError> {
    Ok(vec![r.maestro.line(status)?, r.bus.line(status)?])
}
