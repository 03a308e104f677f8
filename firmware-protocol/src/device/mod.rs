//! The device core: what a head's firmware (and fapstream's simulated head) runs between
//! the decoded frames and the actuators.
//!
//! - calibration: per-channel mapping from FAPs to a device position (one FAP or a
//!   weighted sum of up to [`MAX_TERMS`], gain, offset, inversion about neutral, clamping to
//!   min / max) and its validation with typed errors;
//! - the follower ([`follow`]): the slew-limited follower (velocity and acceleration limits, exact for
//!   any tick interval, stops on the target);
//! - the watchdog: the frame-silence timeout rule;
//! - [`Head`]: all of it together, with [`DeviceCommand`]s and [`Counters`] for telemetry.
//!
//! # Semantics
//!
//! - **Hold.** The head keeps the last received value of every FAP 3..=68. A frame sets
//!   the FAPs in its mask; a FAP outside the mask keeps its last value, so a sender may
//!   send only what changed (with periodic key frames). A channel none of whose FAPs has
//!   been received since the last reset rests at neutral; in a weighted sum, terms not yet
//!   received count as 0. A watchdog trip, "go to neutral" and Resume reset the held
//!   values; a watchdog trip and a new session also the sequence history (after a stop
//!   nothing older than what was seen applies, `PROTOCOL.md` §13.6).
//! - **Sequence numbers.** A frame is applied only if its 16-bit number is newer than the
//!   last applied one (serial-number arithmetic); duplicates and older frames are dropped
//!   and counted. After a reset any number is accepted. FapFrame and ChannelTargets share
//!   the stream's sequence space and every other type has its own (`PROTOCOL.md` §2), so
//!   gap counting sees only lost or late stream messages.
//! - **Channel targets** ([`Head::apply_targets`]) set calibrated positions directly, for
//!   links too narrow for FAPs, under the same rules; the next FAP frame recomputes all.
//! - **Watchdog.** While following, a silence (no *applied* frame) longer than
//!   `max(3 frame periods, 100 ms)` — or the timeout a command set, 100 ms..=60 s — sends
//!   every channel to neutral within its slew limits and counts a trip. The frame period
//!   is the host's announced stream rate (its Hello), 40 ms until then. The next applied
//!   frame resumes following.
//! - **Commands** reach the head through [`Device`], which orders them per host session,
//!   acknowledges every one, gives the emergency stop priority and releases a stop only by
//!   a Resume naming its stop id (`PROTOCOL.md` §5.5, §13). The session is ordered and
//!   bound to the [`Source`] of the Hello that adopted it ([`Device::receive_from`]).
//! - **Emergency stop** freezes every channel where it is commanded at that instant and
//!   holds it, whatever arrives, until Resume; frames meanwhile are counted and not
//!   applied. Resume itself moves nothing: the head holds the frozen pose, follows the
//!   next frame, and falls back to neutral through the watchdog if none comes.
//!   **Go to neutral** parks the head at neutral (ramped) until Resume.
//! - **Playout delay** (optional, [`Device::with_playout`], `PROTOCOL.md` §11.2): stream
//!   messages wait in a fixed buffer of `P` and reach the head at the device time their
//!   timestamp maps to (the clock exchange, §11.1) plus the delay, released by
//!   [`Device::poll`]; everything above then applies at that time, the watchdog included.
//! - **Time** is the caller's monotonic µs clock; motion is integrated exactly between
//!   calls, so the result does not depend on how often [`Head::tick`] runs.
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

mod calibration;
mod command;
mod convert;
mod counters;
mod dispatch;
mod follower;
mod handled;
mod head;
mod info;
mod outgoing;
mod playout;
mod session;
mod source;
mod watchdog;

pub use calibration::{
    CalibrationError, ChannelConfig, ChannelError, FIRST_CHANNEL_FAP, FapTerm, FapTerms, Field,
    LAST_CHANNEL_FAP, MAX_TERMS, TravelRange, validate_table,
};
pub use command::{
    ApplyOutcome, DeviceCommand, MAX_WATCHDOG_TIMEOUT_MS, MIN_WATCHDOG_TIMEOUT_MS, Mode,
};
pub use convert::head_values;
pub use counters::Counters;
pub use dispatch::{
    DEVICE_KEYS, Device, SIGNED_TYPES, TIME_SYNC_FAST_INTERVAL_US, TIME_SYNC_FAST_SAMPLES,
    TIME_SYNC_INTERVAL_US, TIME_SYNC_SAMPLES,
};
pub use follower::{Motion, SlewLimits, follow};
pub use handled::Handled;
pub use head::{Channel, Head, HeadConfig, Status};
pub use info::DeviceInfo;
pub use playout::{MAX_PLAYOUT_DELAY_US, PlayoutDrop, PlayoutError};
pub use session::session_newer;
pub use source::Source;
pub use watchdog::{
    DEFAULT_FRAME_PERIOD_US, WATCHDOG_FRAME_PERIODS, clamp_timeout_ms, period_for_rate_hz,
    timeout_us,
};
