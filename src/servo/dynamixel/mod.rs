//! Dynamixel Protocol 2.0 servos (X series) on a half-duplex bus adapter (ROBOTIS U2D2, an
//! FTDI or CH340 adapter with a direction pin): `dynamixel:///dev/ttyUSB0?baud=1000000&
//! profile=HEAD.toml`. The profile's channels name their servo (`controller = { id = N }`)
//! and are in ticks (0..=4095 a turn, 2048 the middle); `[controller]` sets the Bus
//! Watchdog and the read-back rate ([`DynamixelSettings`]).
//!
//! - [`table`]: the control table, the model numbers, the bus time of a tick.
//! - [`bus`]: `dynamixel2`'s packet layer with deadlines the driver computes.
//! - [`DynamixelDriver`], the [`crate::head::HeadDriver`].

pub mod bus;
mod driver;
mod settings;
pub mod table;

use std::path::Path;

pub use driver::{DynamixelDriver, FoundServo};
pub use settings::{
    DEFAULT_READ_HZ, DEFAULT_READ_TIMEOUT_MS, DEFAULT_WATCHDOG_MS, DynamixelSettings,
    PROFILE_VELOCITY_MARGIN, ServoSettings,
};

use crate::sink::{Address, Sink, SinkError, SinkFactory};

/// The baud rate when the address gives none: the X series' factory setting.
pub const DEFAULT_BAUD: u32 = 57_600;

/// The `dynamixel` scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct DynamixelFactory;

impl SinkFactory for DynamixelFactory {
    fn scheme(&self) -> &'static str {
        "dynamixel"
    }

    fn usage(&self) -> &'static str {
        "dynamixel:///dev/ttyUSB0?profile=HEAD.toml[&baud=57600] (Dynamixel Protocol 2.0 X-series servos)"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_keys(&["baud", "profile"])?;
        let baud = match address.param::<u32>("baud")? {
            None => DEFAULT_BAUD,
            Some(b) if (9_600..=10_500_000).contains(&b) => b,
            Some(b) => {
                return Err(address
                    .bad_value("baud", &b.to_string(), "outside 9600..=10500000")
                    .into());
            }
        };
        if address.target().is_empty() {
            return Err(address
                .bad_value(
                    "target",
                    "",
                    "name the bus adapter's port: dynamixel:///dev/ttyUSB0",
                )
                .into());
        }
        let profile = crate::servo::load_profile(address)?;
        let settings = DynamixelSettings::from_profile(&profile)
            .map_err(|e| SinkError::NotFound(e.to_string()))?;
        let path = Path::new(address.target());
        let bus =
            bus::DxlBus::open(path, baud, settings.read_timeout).map_err(|e| SinkError::Io {
                context: format!(
                    "{}: opening {} at {baud} baud",
                    address.as_str(),
                    path.display()
                ),
                source: e,
            })?;
        let describe = format!("dynamixel://{}", path.display());
        let driver = DynamixelDriver::start(&describe, bus, settings)
            .map_err(|e| SinkError::NotFound(e.to_string()))?;
        let unique_id = unique_id(driver.found());
        crate::servo::servo_head_sink(address, profile, driver, unique_id)
    }
}

/// A head's `unique_id` from its servos: ids and models, FNV-1a.
fn unique_id(found: &[FoundServo]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for s in found {
        for b in [s.id, s.model as u8, (s.model >> 8) as u8] {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}
