//! Commands a host sends to a head, the head's operating modes and what a frame became.

/// Smallest watchdog timeout a command can set, milliseconds.
pub const MIN_WATCHDOG_TIMEOUT_MS: u32 = 100;
/// Largest watchdog timeout a command can set, milliseconds (the watchdog cannot be
/// switched off; a longer silence always ends at neutral).
pub const MAX_WATCHDOG_TIMEOUT_MS: u32 = 60_000;

/// A command to the device core (the Command message decodes to one of these).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DeviceCommand {
    /// Ramp every channel to neutral within its slew limits and stay there ("park"):
    /// frames are counted and not applied until [`DeviceCommand::Resume`].
    /// Ignored during an emergency stop (only Resume leaves it).
    GoNeutral,
    /// Freeze every channel where it is commanded now (velocity 0 at once) and hold until
    /// [`DeviceCommand::Resume`]; frames are counted and not applied meanwhile.
    EmergencyStop,
    /// Leave the emergency stop or the parked state. Never moves anything by itself:
    /// after an emergency stop the head holds its frozen position and follows the next
    /// applied frame (the watchdog is re-armed from now, so without frames it ramps to
    /// neutral after the timeout); after parking it stays at neutral until a frame arrives.
    /// The sequence history is cleared, so the next frame is accepted whatever its number.
    /// In any other mode it does nothing.
    Resume,
    /// Set the frame-silence watchdog timeout, milliseconds, clamped to
    /// [`MIN_WATCHDOG_TIMEOUT_MS`]..=[`MAX_WATCHDOG_TIMEOUT_MS`]. Overrides the rule derived
    /// from the frame period.
    SetWatchdogTimeout {
        /// Requested timeout, milliseconds.
        ms: u32,
    },
}

/// What a head is doing. `as_u8` gives a stable code for telemetry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum Mode {
    /// Started, no frame applied yet: every channel rests at (or ramps to) neutral.
    Idle = 0,
    /// Following applied frames.
    Following = 1,
    /// The watchdog fired: ramping to / resting at neutral until a new frame arrives.
    Watchdog = 2,
    /// Parked at neutral by [`DeviceCommand::GoNeutral`] until [`DeviceCommand::Resume`].
    Parked = 3,
    /// Frozen by [`DeviceCommand::EmergencyStop`] until [`DeviceCommand::Resume`].
    EmergencyStop = 4,
}

impl Mode {
    /// The mode's code (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency stop).
    pub const fn as_u8(self) -> u8 {
        self as u8
    }

    /// The mode with code `code`, if any.
    pub const fn from_u8(code: u8) -> Option<Mode> {
        match code {
            0 => Some(Mode::Idle),
            1 => Some(Mode::Following),
            2 => Some(Mode::Watchdog),
            3 => Some(Mode::Parked),
            4 => Some(Mode::EmergencyStop),
            _ => None,
        }
    }
}

/// What [`Head::apply`](super::Head::apply) did with a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ApplyOutcome {
    /// The frame was newer and changed the targets.
    Applied,
    /// Same sequence number as the last applied frame: dropped.
    Duplicate,
    /// Older sequence number than the last applied frame: dropped.
    Stale,
    /// Emergency stop active: counted, not applied.
    EmergencyStopped,
    /// Parked by "go to neutral": counted, not applied.
    Parked,
}
