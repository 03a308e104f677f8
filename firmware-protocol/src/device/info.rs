//! [`DeviceInfo`]: what a device announces about itself and how it behaves on its link.

#[cfg(doc)]
use super::Device;
#[cfg(doc)]
use crate::message::BROADCAST_HEAD;
use crate::message::Identity;
#[cfg(doc)]
use crate::message::capabilities;

/// What a device announces about itself in its Hello (`PROTOCOL.md` §5.1) and how it
/// behaves on its link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DeviceInfo {
    /// This head's id on the link (0..=254).
    pub head_id: u8,
    /// Vendor, model, firmware version, unique id.
    pub identity: Identity,
    /// Highest FapFrame rate it accepts, frames per second.
    pub max_rate_hz: u16,
    /// Capability bits beyond the ones the device core implies (e.g.
    /// [`capabilities::CAN_FD`]); FapFrame, ChannelTargets and Telemetry are always set.
    pub capabilities: u16,
    /// [`crate::message::links`] bits.
    pub links: u8,
    /// How often [`Device::poll`] sends a Heartbeat, ms (0 = never).
    pub heartbeat_interval_ms: u16,
    /// How often [`Device::poll`] sends a Telemetry page, ms (0 = only on request: one page
    /// in answer to each Heartbeat addressed to this head, for RS-485 multi-drop).
    pub telemetry_interval_ms: u16,
    /// Whether to answer messages sent to [`BROADCAST_HEAD`] (false on an RS-485 multi-drop
    /// line, where answers to a broadcast would collide; `PROTOCOL.md` §6.1).
    pub answer_broadcast: bool,
}

impl DeviceInfo {
    /// A head with id `head_id`: no identity, 100 frames/s, a 100 ms heartbeat, a 100 ms
    /// telemetry interval, answering broadcasts.
    pub const fn new(head_id: u8) -> DeviceInfo {
        DeviceInfo {
            head_id,
            identity: Identity {
                vendor_id: 0,
                model_id: 0,
                firmware: [0; 3],
                unique_id: 0,
            },
            max_rate_hz: 100,
            capabilities: 0,
            links: 0,
            heartbeat_interval_ms: 100,
            telemetry_interval_ms: 100,
            answer_broadcast: true,
        }
    }
}
