//! `pca9685:///dev/i2c-1?address=0x40&profile=FILE`: an NXP PCA9685 16-channel PWM board
//! (Adafruit's servo driver and its clones) on Linux i2c-dev, a [`HeadDriver`] under the
//! device core ([`crate::head::HostHead`]).
//!
//! The register layer is the `pwm-pca9685` crate, generic over embedded-hal 1.0's
//! [`I2c`]: on Linux the bus is `linux-embedded-hal`'s i2c-dev
//! ([`Pca9685Factory`]); a test double of the bus checks the writes against the datasheet.
//!
//! - **Start** (when the head engages torque): MODE1 with SLEEP set (PRE_SCALE can only be
//!   written while the oscillator is off), PRE_SCALE = `round(osc / (4096 × rate)) − 1`
//!   (121 at 50 Hz for the nominal 25 MHz; [`prescale`]), MODE2 totem-pole outputs, every
//!   output full off (one auto-increment write, which sets MODE1's AI bit first, so an old
//!   session's pulses never come back), SLEEP cleared, 500 µs for the oscillator, then the
//!   datasheet's restart (MODE1 read; where RESTART is set, RESTART written 1).
//! - **Targets.** Each control tick whose targets changed, all 16 outputs go in one
//!   auto-increment write from LED0_ON_L (0x06), 4 bytes per output (ON at count 0, OFF at
//!   the pulse's count; outputs no channel drives are full off): 66 bytes on the bus. The
//!   writes are paced so they take at most half the bus ([`write_time_us`] at the
//!   profile's `i2c_hz`).
//! - **Torque.** Released with ALL_LED_OFF full off (no more pulses: the servos go limp),
//!   which the head does only after every channel reached neutral.
//! - **No failsafe.** The board holds its last pulses for ever if the host dies or the
//!   cable is pulled: it has no timeout of its own ([`Capabilities::own_failsafe`] is
//!   false). The host's watchdog is the only line of defence and a profile cannot relax it
//!   beyond [`MAX_WATCHDOG_MS`]. If the host process itself dies (`kill -9`), the
//!   face stays where it was: cut the servo power (an `OE` switch or relay) for that case.

mod settings;

use std::path::PathBuf;
use std::time::Duration;

use embedded_hal::i2c::I2c;
use pwm_pca9685::{Channel, ChannelOnOffControl, OutputDriver, Pca9685};

use crate::head::{Capabilities, DriverError, HeadDriver};
use crate::sink::{Address, Sink, SinkError, SinkFactory};

pub use settings::{
    COUNTS, DEFAULT_I2C_HZ, DEFAULT_RATE_HZ, MAX_WATCHDOG_MS, NOMINAL_OSCILLATOR_HZ, OUTPUTS,
    Pca9685Settings, prescale,
};

/// The board's address when the address gives none (all address pins low).
pub const DEFAULT_ADDRESS: u8 = 0x40;
/// Bytes of one write of every output: the register pointer and 4 bytes per output.
pub const FRAME_BYTES: usize = 1 + 4 * OUTPUTS;

/// The time one I²C write of `bytes` data bytes takes at `i2c_hz`, µs: a START, the
/// address byte and each data byte as 9 bit times (8 bits and the ACK), a STOP.
pub fn write_time_us(bytes: usize, i2c_hz: u32) -> f64 {
    (2.0 + 9.0 * (1.0 + bytes as f64)) * 1e6 / f64::from(i2c_hz)
}

/// A PCA9685 on an I²C bus (see the module docs).
pub struct Pca9685Driver<I2C> {
    describe: String,
    address: u8,
    settings: Pca9685Settings,
    pwm: Pca9685<I2C>,
    sent: Option<[ChannelOnOffControl; OUTPUTS]>,
    engaged: bool,
    last_write_us: Option<u64>,
    min_interval_us: u64,
    writes: u64,
    bus_errors: u64,
}

impl<I2C> std::fmt::Debug for Pca9685Driver<I2C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pca9685Driver")
            .field("describe", &self.describe)
            .field("settings", &self.settings)
            .field("engaged", &self.engaged)
            .finish()
    }
}

impl<I2C: I2c> Pca9685Driver<I2C> {
    /// A driver for the board at `address` on `bus`, described as `describe`; nothing is
    /// written until torque is engaged (the head's start).
    pub fn new(
        bus: I2C,
        address: u8,
        settings: Pca9685Settings,
        describe: String,
    ) -> Result<Self, DriverError> {
        let pwm = Pca9685::new(bus, address).map_err(|_| DriverError::Controller {
            driver: describe.clone(),
            message: format!("0x{address:02X} is not a PCA9685 address (0x08..=0x7F, not 0x70)"),
        })?;
        let frame_us = write_time_us(FRAME_BYTES, settings.i2c_hz);
        Ok(Pca9685Driver {
            describe,
            address,
            min_interval_us: (2.0 * frame_us).ceil() as u64,
            settings,
            pwm,
            sent: None,
            engaged: false,
            last_write_us: None,
            writes: 0,
            bus_errors: 0,
        })
    }

    /// The settings read from the profile.
    pub fn settings(&self) -> &Pca9685Settings {
        &self.settings
    }

    /// Writes of every output so far.
    pub fn writes(&self) -> u64 {
        self.writes
    }

    /// The shortest gap between two writes of every output, µs (half the bus at most).
    pub fn min_interval_us(&self) -> u64 {
        self.min_interval_us
    }

    fn error<E: embedded_hal::i2c::Error>(
        &mut self,
        what: &str,
        e: pwm_pca9685::Error<E>,
    ) -> DriverError {
        self.bus_errors += 1;
        let message = match e {
            pwm_pca9685::Error::I2C(e) => {
                format!("{what} at 0x{:02X}: {} ({e:?})", self.address, e.kind())
            }
            pwm_pca9685::Error::InvalidInputData => format!("{what}: value out of range"),
        };
        DriverError::Controller {
            driver: self.describe.clone(),
            message,
        }
    }

    /// The start sequence of the module docs.
    fn start(&mut self) -> Result<(), pwm_pca9685::Error<I2C::Error>> {
        self.pwm.reset_internal_driver_state();
        self.pwm.disable()?;
        self.pwm.set_prescale(self.settings.prescale)?;
        self.pwm.set_output_driver(OutputDriver::TotemPole)?;
        let off = ChannelOnOffControl {
            full_off: true,
            ..ChannelOnOffControl::default()
        };
        self.pwm.set_all_channels(&[off; OUTPUTS])?;
        self.pwm.enable()?;
        std::thread::sleep(Duration::from_micros(500));
        self.pwm.restart(&mut SleepDelay)
    }

    /// Every output's register values for `targets` (µs, profile order).
    fn frame(&self, targets: &[f32]) -> [ChannelOnOffControl; OUTPUTS] {
        let mut frame = [ChannelOnOffControl {
            full_off: true,
            ..ChannelOnOffControl::default()
        }; OUTPUTS];
        for (&out, &us) in self.settings.channels.iter().zip(targets) {
            if us.is_finite() && us > 0.0 {
                frame[usize::from(out)] = ChannelOnOffControl {
                    off: self.settings.counts(us),
                    ..ChannelOnOffControl::default()
                };
            }
        }
        frame
    }
}

/// A blocking delay for the crate's restart (500 µs for the oscillator).
struct SleepDelay;

impl embedded_hal::delay::DelayNs for SleepDelay {
    fn delay_ns(&mut self, ns: u32) {
        std::thread::sleep(Duration::from_nanos(u64::from(ns)));
    }
}

impl<I2C: I2c + Send + 'static> HeadDriver for Pca9685Driver<I2C> {
    fn describe(&self) -> &str {
        &self.describe
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            reads_positions: false,
            torque_control: true,
            own_failsafe: false,
        }
    }

    fn write(&mut self, targets: &[f32], now_us: u64) -> Result<(), DriverError> {
        if !self.engaged {
            return Ok(());
        }
        let frame = self.frame(targets);
        let paced = self
            .last_write_us
            .is_some_and(|t| now_us.saturating_sub(t) < self.min_interval_us);
        if self.sent == Some(frame) || paced {
            return Ok(());
        }
        self.last_write_us = Some(now_us);
        match self.pwm.set_all_channels(&frame) {
            Ok(()) => {
                self.sent = Some(frame);
                self.writes += 1;
                Ok(())
            }
            Err(e) => Err(self.error("writing the outputs", e)),
        }
    }

    fn set_torque(&mut self, engaged: bool) -> Result<(), DriverError> {
        if engaged {
            if let Err(e) = self.start() {
                return Err(self.error("starting (is a PCA9685 at this address on this bus?)", e));
            }
            self.sent = None;
            self.last_write_us = None;
            self.engaged = true;
            return Ok(());
        }
        self.engaged = false;
        self.sent = None;
        self.pwm
            .set_channel_full_off(Channel::All)
            .map_err(|e| self.error("ALL_LED_OFF", e))
    }

    fn faults(&self) -> Option<String> {
        (self.bus_errors > 0).then(|| format!("I2C errors x{}", self.bus_errors))
    }
}

/// Parses the address's `address` parameter: `0x40` or `64`.
fn parse_bus_address(address: &Address) -> Result<u8, SinkError> {
    let Some(raw) = address.raw_param("address") else {
        return Ok(DEFAULT_ADDRESS);
    };
    let parsed = match raw.strip_prefix("0x").or_else(|| raw.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16).ok(),
        None => raw.parse::<u8>().ok(),
    };
    parsed
        .filter(|a| (0x08..=0x7F).contains(a) && *a != 0x70)
        .ok_or_else(|| {
            SinkError::Address(address.bad_value(
                "address",
                raw,
                "a 7-bit I2C address such as 0x40 (0x08..=0x7F; 0x70 is the all-call address)",
            ))
        })
}

/// `pca9685:///dev/i2c-1?address=0x40&profile=FILE`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Pca9685Factory;

impl SinkFactory for Pca9685Factory {
    fn scheme(&self) -> &'static str {
        "pca9685"
    }

    fn usage(&self) -> &'static str {
        "pca9685:///dev/i2c-1?profile=FILE[&address=0x40]  PCA9685 16-channel PWM board on Linux i2c-dev (no failsafe of its own: the host watchdog is mandatory)"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_keys(&["address", "profile"])?;
        if address.target().is_empty() {
            return Err(SinkError::Address(address.bad_value(
                "path",
                "",
                "a PCA9685 address names its I2C bus: pca9685:///dev/i2c-1?profile=FILE",
            )));
        }
        let bus_address = parse_bus_address(address)?;
        let profile = super::load_profile(address)?;
        let settings = Pca9685Settings::from_profile(&profile)
            .map_err(|e| SinkError::NotFound(e.to_string()))?;
        let path = PathBuf::from(address.target());
        let describe = format!("pca9685://{}@0x{bus_address:02X}", path.display());
        let unique_id = (u64::from(bus_address) << 56) ^ super::path_id(address.target());
        create_on_bus(
            address,
            &path,
            bus_address,
            profile,
            settings,
            describe,
            unique_id,
        )
    }
}

#[cfg(target_os = "linux")]
fn create_on_bus(
    address: &Address,
    path: &std::path::Path,
    bus_address: u8,
    profile: crate::head::Profile,
    settings: Pca9685Settings,
    describe: String,
    unique_id: u64,
) -> Result<Box<dyn Sink>, SinkError> {
    let bus = linux_embedded_hal::I2cdev::new(path).map_err(|e| SinkError::Io {
        context: format!("{describe}: opening the I2C bus"),
        source: std::io::Error::other(e),
    })?;
    let driver = Pca9685Driver::new(bus, bus_address, settings, describe)
        .map_err(|e| SinkError::NotFound(e.to_string()))?;
    super::servo_head_sink(address, profile, driver, unique_id)
}

#[cfg(not(target_os = "linux"))]
fn create_on_bus(
    _address: &Address,
    _path: &std::path::Path,
    _bus_address: u8,
    _profile: crate::head::Profile,
    _settings: Pca9685Settings,
    describe: String,
    _unique_id: u64,
) -> Result<Box<dyn Sink>, SinkError> {
    Err(SinkError::NotFound(format!(
        "{describe}: i2c-dev exists on Linux only"
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bus_address(param: &str) -> Result<u8, SinkError> {
        let a = Address::parse(&format!("pca9685:///dev/i2c-1?address={param}&profile=p"))
            .map_err(SinkError::Address)?;
        parse_bus_address(&a)
    }

    #[test]
    fn the_bus_address_is_hex_or_decimal_and_checked() {
        assert_eq!(bus_address("0x40").unwrap(), 0x40);
        assert_eq!(bus_address("65").unwrap(), 0x41);
        for bad in ["0x70", "0x80", "0x07", "x", "0x"] {
            let e = bus_address(bad).unwrap_err().to_string();
            assert!(e.contains("address"), "{bad}: {e}");
        }
    }

    #[test]
    fn bus_time_of_a_frame() {
        // 66 bytes (address + 65) at 9 bits plus START and STOP: 596 bit times.
        assert!((write_time_us(FRAME_BYTES, 400_000) - 1490.0).abs() < 1e-9);
        assert!((write_time_us(FRAME_BYTES, 100_000) - 5960.0).abs() < 1e-9);
    }

    proptest::proptest! {
        #[test]
        fn any_address_parameter_is_checked_not_panicked_on(s in "\\PC{0,12}") {
            let _ = bus_address(&s);
        }
    }
}
