//! The device core: what a head's firmware (and fapstream's simulated head) runs between
//! the decoded frames and the actuators.
//!
//! - [`calibration`]: per-channel mapping from FAPs to a device position (one FAP or a
//!   weighted sum of up to [`MAX_TERMS`], gain, offset, inversion about neutral, clamping to
//!   min / max) and its validation with typed errors;
//! - [`follower`]: the slew-limited follower (velocity and acceleration limits, exact for
//!   any tick interval, stops on the target);
//! - [`sequence`]: 16-bit sequence numbers with wrap-around;
//! - [`watchdog`]: the frame-silence timeout rule;
//! - [`Head`]: all of it together, with [`DeviceCommand`]s and [`Counters`] for telemetry.
//!
//! Everything is `no_std`, allocation-free and uses f32 (no f64), so it runs on a
//! Cortex-M4F as is; the lints below keep panicking constructs out of the module.
#![deny(
    clippy::indexing_slicing,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::unreachable,
    clippy::todo,
    clippy::unimplemented
)]

pub mod calibration;
pub mod command;
pub mod counters;
pub mod follower;
pub mod head;
pub mod sequence;
pub mod watchdog;

pub use calibration::{
    CalibrationError, ChannelConfig, ChannelError, FapTerm, FapTerms, Field, MAX_TERMS, TravelRange,
};
pub use command::{ApplyOutcome, DeviceCommand, Mode};
pub use counters::Counters;
pub use follower::{Motion, SlewLimits, follow};
pub use head::{Channel, Head, HeadConfig, Status};
