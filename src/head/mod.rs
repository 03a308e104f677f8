//! A head on the host: the firmware's device core run in this process, with a driver behind
//! it for the actuators. The seam every host-driven head plugs into: the simulated head
//! (`crate::sim::head`), `loopback?profile=`, `sim --listen`, the demo, and servo
//! controllers (Maestro, Dynamixel, PCA9685) to come.
//!
//! - [`Profile`]: the calibration profile (the TOML of `examples/heads/`), parsed and
//!   checked once, errors naming field and line; [`Profile::build_head`] builds the device
//!   core's calibration from it.
//! - [`ControllerTable`]: a servo controller's own settings in a profile (`[controller]`
//!   and each channel's `controller = {...}`), read by that controller's driver.
//! - [`HeadDriver`]: the driver trait (write channel targets; read actual positions and
//!   faults; engage and release torque; say what it can do, [`Capabilities`]).
//! - [`HostHead`]: the device core with its profile and a driver on one clock: it
//!   owns the control loop, takes messages from a link or frames from the host's own
//!   stream, and calls the driver every control tick.
//! - [`HeadSink`]: a [`HostHead`] as a destination of the engine's stream, at the
//!   stream's rate, going to neutral (then releasing torque) at shutdown.
//!
//! This module depends on `fapstream-protocol` and the sink layer only.

mod controller_table;
mod driver;
mod floor_file;
mod host;
mod profile;
mod profile_error;
mod sink;

pub use controller_table::ControllerTable;
pub use driver::{Capabilities, DriverError, Feedback, HeadDriver};
pub use floor_file::FileFloor;
pub use host::{HeadOptions, HeadSettings, HostHead, HostHeadCounters};
pub use profile::{ChannelProfile, DEFAULT_SERVO, DEFAULT_TELEMETRY_HZ, Profile, ServoModel};
pub use profile_error::ProfileError;
pub use sink::{
    FAILING_DRIVER_ERRORS, HeadMonitor, HeadReport, HeadSink, NEUTRAL_TIMEOUT, NEUTRAL_TOLERANCE,
    persistent_driver_errors,
};
