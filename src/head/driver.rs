//! The driver seam: what the actuators behind a host-side head do when told, in the spirit of
//! ros2_control's hardware interfaces. A driver only writes and reads; the head
//! ([`super::HostHead`]) owns the loop, the device core and the timing, and calls the driver
//! once per control tick.

use serde::Serialize;

/// What a driver can do, so the head knows what to ask of it and what to rely on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Capabilities {
    /// It reads actual positions back: [`HeadDriver::read`] fills [`Feedback::actual`].
    pub reads_positions: bool,
    /// Torque can be engaged and released ([`HeadDriver::set_torque`]); the head engages it
    /// at start and releases it at the end only after every channel reached neutral.
    pub torque_control: bool,
    /// The controller stops the actuators by itself when the host falls silent (a Maestro's
    /// serial timeout, a Dynamixel's Bus Watchdog). Without one, the host's watchdog is the
    /// only line of defence and must not be disabled.
    pub own_failsafe: bool,
}

/// What a driver read back in one tick. The head allocates it once (one entry per channel)
/// and hands the same one to every [`HeadDriver::read`].
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Feedback {
    /// Actual position of each channel, device units; NaN where the driver does not know.
    pub actual: Vec<f32>,
    /// A fault code per channel, 0 for none (the driver's own codes, e.g. a Dynamixel's
    /// hardware error status).
    pub channel_faults: Vec<u16>,
    /// Faults of the controller as a whole, 0 for none (the driver's own bits, e.g. a
    /// Maestro's Get Errors word).
    pub controller_faults: u32,
}

impl Feedback {
    /// Feedback for `channels` channels: positions unknown, no faults.
    pub fn new(channels: usize) -> Feedback {
        Feedback {
            actual: vec![f32::NAN; channels],
            channel_faults: vec![0; channels],
            controller_faults: 0,
        }
    }

    /// Whether any channel or the controller reports a fault.
    pub fn has_faults(&self) -> bool {
        self.controller_faults != 0 || self.channel_faults.iter().any(|&f| f != 0)
    }
}

/// Why a driver call failed.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The port, bus or device file failed.
    #[error("{driver}: {source}")]
    Io {
        /// The driver's description.
        driver: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The controller answered something it should not have (a missing servo id, a bad
    /// checksum, a status with an error bit), named in the text.
    #[error("{driver}: {message}")]
    Controller {
        /// The driver's description.
        driver: String,
        /// What was wrong.
        message: String,
    },
}

/// The actuators of one head: a servo controller, a simulation, a test double.
///
/// Each call is made from the head's loop thread; none may block for longer than a fraction
/// of the control period. `targets` and [`Feedback`] are in channel order and in the
/// profile's device units (the device core's commanded positions, already calibrated,
/// clamped into travel and slew-limited).
pub trait HeadDriver: Send + 'static {
    /// A short description for errors and summaries (`maestro:///dev/ttyACM0`, `simulated
    /// servos`).
    fn describe(&self) -> &str;

    /// What this driver can do.
    fn capabilities(&self) -> Capabilities;

    /// Sets every channel's target at `now_us` (µs on the head's clock).
    fn write(&mut self, targets: &[f32], now_us: u64) -> Result<(), DriverError>;

    /// Reads actual positions and faults at `now_us` into `feedback`. Called only when
    /// [`Capabilities::reads_positions`]; a driver may refresh only some channels per call.
    fn read(&mut self, now_us: u64, feedback: &mut Feedback) -> Result<(), DriverError> {
        let _ = (now_us, feedback);
        Ok(())
    }

    /// Engages (`true`) or releases (`false`) torque on every channel. Called only when
    /// [`Capabilities::torque_control`].
    fn set_torque(&mut self, engaged: bool) -> Result<(), DriverError> {
        let _ = engaged;
        Ok(())
    }

    /// The controller's faults so far in words (e.g. a Maestro's error bits with their
    /// counts), for the summary; `None` when it reported none.
    fn faults(&self) -> Option<String> {
        None
    }
}

impl<D: HeadDriver + ?Sized> HeadDriver for Box<D> {
    fn describe(&self) -> &str {
        (**self).describe()
    }

    fn capabilities(&self) -> Capabilities {
        (**self).capabilities()
    }

    fn write(&mut self, targets: &[f32], now_us: u64) -> Result<(), DriverError> {
        (**self).write(targets, now_us)
    }

    fn read(&mut self, now_us: u64, feedback: &mut Feedback) -> Result<(), DriverError> {
        (**self).read(now_us, feedback)
    }

    fn set_torque(&mut self, engaged: bool) -> Result<(), DriverError> {
        (**self).set_torque(engaged)
    }

    fn faults(&self) -> Option<String> {
        (**self).faults()
    }
}
