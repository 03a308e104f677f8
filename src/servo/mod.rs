//! Servo controllers driven directly from the host: each is a [`crate::head::HeadDriver`]
//! speaking the controller's own protocol, run by a [`crate::head::HostHead`] (the device
//! core on the host: calibration, slew limits, watchdog, stop latch) and registered as a
//! sink scheme in [`crate::registry`]. The profile's `[controller]` table and each channel's
//! `controller = { ... }` ([`crate::head::ControllerTable`]) give the controller's settings.
//!
//! - [`dynamixel`]: Dynamixel Protocol 2.0 (X series), `dynamixel:///dev/ttyUSB0?...`.
//! - [`maestro`]: Pololu Maestro (compact and Pololu protocols), `maestro:///dev/ttyACM0?...`.
//! - [`usb_ids`]: the bus adapters and controllers `fapstream ports` recognises.

pub mod dynamixel;
pub mod maestro;
mod open;
pub mod usb_ids;

pub use open::{
    SERVO_HEAD_VENDOR_ID, SERVO_PERIOD_US, load_profile, servo_head_sink, servo_identity,
};
