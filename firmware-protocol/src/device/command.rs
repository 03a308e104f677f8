//! Commands a host sends to a head, the head's operating modes and what a frame became.

use crate::message::MAX_MODE;
use crate::message::code_enum::code_enum;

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
    /// The held values are forgotten but not the sequence order: the next frame must be
    /// newer than every one seen, the ones ignored during the stop included (`PROTOCOL.md`
    /// §13.6). In any other mode it does nothing. (On the wire a Resume also names the stop
    /// it releases; [`super::Device`] checks that.)
    Resume,
    /// Set the frame-silence watchdog timeout, milliseconds, clamped to
    /// [`MIN_WATCHDOG_TIMEOUT_MS`]..=[`MAX_WATCHDOG_TIMEOUT_MS`]. Overrides the rule derived
    /// from the frame period.
    SetWatchdogTimeout {
        /// Requested timeout, milliseconds.
        ms: u32,
    },
}

code_enum! {
    /// What a head is doing. `as_u8` gives a stable code for telemetry.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    #[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
}

impl Mode {
    /// The mode's code (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency stop).
    pub const fn as_u8(self) -> u8 {
        self as u8
    }
}

// The message layer checks mode codes against MAX_MODE (Heartbeat, CommandAck, Telemetry):
// the modes' codes are exactly 0..=MAX_MODE (each one a mode, and no more modes than that).
const _: () = {
    let mut code = 0;
    while code <= MAX_MODE {
        assert!(Mode::from_u8(code).is_some());
        code += 1;
    }
    assert!(Mode::ALL.len() == MAX_MODE as usize + 1);
};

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
