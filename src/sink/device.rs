//! What a device told the host about itself: [`DeviceReport`] (its Hello, Telemetry,
//! Heartbeat, acknowledgements and rejection counts, serialised plainly for `--json`) and the
//! verdict judged from it ([`DeviceState`]).

use std::time::Instant;

use fapstream_protocol::message::{CommandAck, Hello, Telemetry};
use serde::{Serialize, Serializer};
use serde_json::json;

mod device_state;

pub use device_state::{
    AckRefusal, DeviceIdentity, DeviceState, LinkEvidence, Refusal, Silence, StopMode,
};

/// What a device reported about itself: its Hello reply (identity and capabilities), its
/// latest Telemetry and Heartbeat.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DeviceReport {
    /// The device's latest Hello (its answer to ours, or its own after a restart).
    pub hello: Option<Hello>,
    /// When that Hello arrived.
    pub hello_at: Option<Instant>,
    /// The latest Telemetry.
    pub telemetry: Option<Telemetry>,
    /// When that Telemetry arrived.
    pub telemetry_at: Option<Instant>,
    /// The latest Heartbeat: the device's mode code and uptime in ms.
    pub heartbeat: Option<(u8, u32)>,
    /// The device's answer to the latest command.
    pub last_ack: Option<CommandAck>,
    /// Commands sent that the device has not acknowledged (yet).
    pub commands_unacknowledged: u64,
    /// A human-readable identity: a protocol device's Hello identity (vendor, model,
    /// firmware, unique id), a controller's name, a player's version.
    pub identity: Option<String>,
    /// Messages received from the device and accepted.
    pub messages: u64,
    /// Messages (or frames) from the device rejected by the link layer (bad CRC, bad framing,
    /// a message type a device must not send).
    pub rejected: u64,
    /// Messages from the device rejected by signature checking (`PROTOCOL.md` §10.2), by
    /// reason; also counted in `rejected`, never acted on.
    pub auth: AuthRejections,
    /// CommandAcks with result Unauthenticated: the device refused a command as not (or not
    /// correctly) signed.
    pub unauthenticated_acks: u64,
    /// What a protocol link saw of its device (for [`DeviceState`]); `None` for sinks that
    /// are not protocol links.
    pub link: Option<LinkEvidence>,
}

/// Device messages a host link rejected by signature checking, by reason (`PROTOCOL.md`
/// §10.2, V1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct AuthRejections {
    /// Unsigned where the link's key requires a signature.
    pub unsigned: u64,
    /// Signed under a key id the link does not hold (or signed while the link has no key).
    pub unknown_key: u64,
    /// Timestamp not newer than the last accepted: a replay.
    pub replayed: u64,
    /// Wrong tag: a forged or altered message, or another key.
    pub bad_tag: u64,
    /// Received through a link that cannot hand the session a message's bytes.
    pub unverifiable: u64,
}

impl AuthRejections {
    /// All of them.
    pub fn total(&self) -> u64 {
        self.unsigned + self.unknown_key + self.replayed + self.bad_tag + self.unverifiable
    }
}

impl Serialize for DeviceReport {
    /// Plain fields: the Hello's versions, channels, rate and capabilities; the latest
    /// Telemetry's mode and counters; the latest Heartbeat; the message and rejection counts.
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let hello = self.hello.as_ref().map(|h| {
            json!({
                "min_version": h.min_version,
                "max_version": h.max_version,
                "channels": h.channel_count,
                "max_rate_hz": h.max_rate_hz,
                "capabilities": h.capabilities,
                "faps_supported": h.faps_supported.count(),
                "playout_delay_ms": h.playout_delay_ms,
            })
        });
        let telemetry = self.telemetry.as_ref().map(|t| {
            let c = &t.counters;
            json!({
                "mode": t.mode,
                "last_applied_seq": t.last_applied_seq,
                "frames_received": c.frames_received,
                "frames_applied": c.frames_applied,
                "stale_dropped": c.stale_dropped,
                "duplicates_dropped": c.duplicates_dropped,
                "frames_missed": c.frames_missed,
                "crc_errors": c.crc_errors,
                "watchdog_trips": c.watchdog_trips,
                "positions": t.positions.iter().copied().collect::<Vec<f32>>(),
            })
        });
        json!({
            "hello": hello,
            "telemetry": telemetry,
            "heartbeat": self.heartbeat,
            "messages": self.messages,
            "rejected": self.rejected,
            "auth": self.auth,
            "unauthenticated_acks": self.unauthenticated_acks,
            "late_for_playout": self.link.as_ref().map_or(0, |l| l.late_for_playout),
            "max_send_lag_us": self.link.as_ref().map_or(0, |l| l.max_send_lag_us),
        })
        .serialize(serializer)
    }
}
