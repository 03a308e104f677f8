//! Servo controllers driven directly from the host: each is a [`crate::head::HeadDriver`]
//! speaking the controller's own protocol, run by a [`crate::head::HostHead`] (the device
//! core on the host: calibration, slew limits, watchdog, stop latch) and registered as a
//! sink scheme in [`crate::registry`]. The profile's `[controller]` table and each channel's
//! `controller = { ... }` ([`crate::head::ControllerTable`]) give the controller's settings.
//!
//! - [`dynamixel`]: Dynamixel Protocol 2.0 (X series), `dynamixel:///dev/ttyUSB0?...`.
//! - [`maestro`]: Pololu Maestro (compact and Pololu protocols), `maestro:///dev/ttyACM0?...`.
//! - [`pca9685`]: NXP PCA9685 16-channel PWM board on Linux i2c-dev,
//!   `pca9685:///dev/i2c-1?...` (no failsafe of its own: the host watchdog is mandatory).
//! - [`usb_ids`]: the bus adapters and controllers `fapstream ports` recognises.

pub mod dynamixel;
pub mod maestro;
mod open;
pub mod pca9685;
pub mod usb_ids;

pub(crate) use open::path_id;
pub use open::{
    SERVO_HEAD_VENDOR_ID, SERVO_PERIOD_US, load_profile, servo_head_sink, servo_identity,
};
