//! Hello (`PROTOCOL.md` §5.1): versions, capabilities, identity and the host session.

use super::fap_frame::{MASK_LEN, decode_mask, encode_mask};
use crate::cursor::{Reader, Writer};
use crate::error::Error;
use crate::fap_set::FapMask;

/// Capability bits of [`Hello::capabilities`]. Receivers ignore bits this version does not
/// define (`PROTOCOL.md` §5.1).
pub mod capabilities {
    /// Accepts (device) or sends (host) FapFrame.
    pub const FAP_FRAMES: u16 = 0x0001;
    /// Accepts or sends ChannelTargets.
    pub const CHANNEL_TARGETS: u16 = 0x0002;
    /// Sends (device) or wants (host) Telemetry.
    pub const TELEMETRY: u16 = 0x0004;
    /// Can use CAN FD frames (64 bytes) rather than classic 8-byte frames.
    pub const CAN_FD: u16 = 0x0008;
    /// Takes part in the time synchronisation exchange (TimeSyncRequest / TimeSyncReply).
    pub const TIME_SYNC: u16 = 0x0010;
    /// Device: can apply frames at their intended time plus a playout delay.
    pub const PLAYOUT: u16 = 0x0020;
    /// Can sign and verify messages (`PROTOCOL.md` §10).
    pub const SIGNING: u16 = 0x0040;
    /// Device: a key is provisioned and unsigned commands and stream messages are rejected.
    pub const SIGNING_REQUIRED: u16 = 0x0080;
}

/// Bits of [`Hello::links`]: the physical links the sender has.
pub mod links {
    /// A point-to-point serial line (UART, USB CDC), COBS-framed (`PROTOCOL.md` §6.1).
    pub const SERIAL: u8 = 0x01;
    /// An RS-485 multi-drop line (§6.1).
    pub const RS485: u8 = 0x02;
    /// UDP (§6.2).
    pub const UDP: u8 = 0x04;
    /// CAN (§7); whether FD frames are used is [`super::capabilities::CAN_FD`].
    pub const CAN: u8 = 0x08;
    /// Every bit this version defines.
    pub const DEFINED: u8 = SERIAL | RS485 | UDP | CAN;
}

/// A device's identity: who made it, what it is, which firmware it runs, and which one it is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Identity {
    /// Vendor id (0 = unassigned; a host sends 0).
    pub vendor_id: u16,
    /// The vendor's model id.
    pub model_id: u16,
    /// Firmware version, major.minor.patch.
    pub firmware: [u8; 3],
    /// A number unique to this unit (e.g. the MCU's unique id folded to 64 bits); 0 = unknown.
    pub unique_id: u64,
}

/// Version, capability and identity announcement, sent by both sides when a link opens
/// (`PROTOCOL.md` §5.1, §9).
///
/// The first 16 bytes of the body are laid out identically in every protocol version.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Hello {
    /// Lowest protocol version the sender speaks (>= 1).
    pub min_version: u8,
    /// Highest protocol version the sender speaks (>= `min_version`).
    pub max_version: u8,
    /// Actuator channels (device) or 0 (host).
    pub channel_count: u8,
    /// Device: highest FapFrame rate it accepts; host: the rate it streams at. 0 = unspecified.
    pub max_rate_hz: u16,
    /// [`capabilities`] bits.
    pub capabilities: u16,
    /// The FAPs the device uses (device) or can send (host).
    pub faps_supported: FapMask,
    /// Host: its session id, chosen anew at every start, never 0. Device: the host session it
    /// has adopted (0 = none yet).
    pub session: u32,
    /// Device: vendor, model, firmware version, unique id. Host: all zero.
    pub identity: Identity,
    /// [`links`] bits.
    pub links: u8,
    /// How often the sender sends Heartbeat, ms (0 = it sends none).
    pub heartbeat_interval_ms: u16,
    /// Device: how often it sends Telemetry, ms (0 = never). Host: how often it wants it.
    pub telemetry_interval_ms: u16,
    /// Host: the playout delay it asks for, ms (0 = apply on arrival). Device: the delay in
    /// force.
    pub playout_delay_ms: u16,
    /// Device: its current stop id, the one a Resume must name (`PROTOCOL.md` §13). Host: 0
    /// (ignored).
    pub stop_id: u32,
    /// Device: its replay floor, the highest signature timestamp it accepted (u48,
    /// `PROTOCOL.md` §10.4 P4), 0 without signing. Host: 0 (ignored).
    pub replay_floor: u64,
}

/// Largest value of [`Hello::replay_floor`] (48 bits).
pub const MAX_REPLAY_FLOOR: u64 = (1 << 48) - 1;

impl Hello {
    /// Body bytes of a Hello of this version.
    pub const BODY_LEN: usize = 52;
    /// Body bytes whose layout every version keeps.
    pub const FROZEN_LEN: usize = 7 + MASK_LEN;

    pub(crate) fn encode_body(&self, out: &mut [u8], from_device: bool) -> Result<usize, Error> {
        self.validate(from_device)?;
        let mut w = Writer::new(out);
        w.u8(self.min_version)?;
        w.u8(self.max_version)?;
        w.u8(self.channel_count)?;
        w.u16(self.max_rate_hz)?;
        w.u16(self.capabilities)?;
        let mut mask = [0u8; MASK_LEN];
        encode_mask(self.faps_supported, &mut mask)?;
        w.put(&mask)?;
        w.u32(self.session)?;
        w.u16(self.identity.vendor_id)?;
        w.u16(self.identity.model_id)?;
        w.put(&self.identity.firmware)?;
        w.put(&self.identity.unique_id.to_le_bytes())?;
        w.u8(self.links)?;
        w.u16(self.heartbeat_interval_ms)?;
        w.u16(self.telemetry_interval_ms)?;
        w.u16(self.playout_delay_ms)?;
        w.u32(self.stop_id)?;
        w.put(&self.replay_floor.to_le_bytes()[..6])?;
        Ok(w.len())
    }

    /// Decodes a body. A Hello whose `max_version` is above 1 may carry bytes after the ones
    /// this version defines (a later version's additions); they are ignored.
    pub(crate) fn decode_body(body: &[u8], from_device: bool) -> Result<Hello, Error> {
        let known = body.get(..Self::BODY_LEN).ok_or(Error::BadLength)?;
        let later = body.get(1).is_some_and(|&max| max > 1);
        if !later && body.len() != Self::BODY_LEN {
            return Err(Error::BadLength);
        }
        let mut r = Reader::new(known);
        let h = Hello {
            min_version: r.u8()?,
            max_version: r.u8()?,
            channel_count: r.u8()?,
            max_rate_hz: r.u16()?,
            capabilities: r.u16()?,
            faps_supported: decode_mask(&r.take::<MASK_LEN>()?)?,
            session: r.u32()?,
            identity: Identity {
                vendor_id: r.u16()?,
                model_id: r.u16()?,
                firmware: r.take()?,
                unique_id: u64::from_le_bytes(r.take()?),
            },
            links: r.u8()?,
            heartbeat_interval_ms: r.u16()?,
            telemetry_interval_ms: r.u16()?,
            playout_delay_ms: r.u16()?,
            stop_id: r.u32()?,
            replay_floor: {
                let b: [u8; 6] = r.take()?;
                u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], 0, 0])
            },
        };
        h.validate(from_device)?;
        Ok(h)
    }

    /// The field checks of `PROTOCOL.md` §4 step 7, in the order of the fields' offsets.
    fn validate(&self, from_device: bool) -> Result<(), Error> {
        if self.min_version == 0 {
            return Err(Error::InvalidField("hello.min_version"));
        }
        if self.max_version < self.min_version {
            return Err(Error::InvalidField("hello.max_version"));
        }
        if !from_device && self.session == 0 {
            return Err(Error::InvalidField("hello.session"));
        }
        if self.links & !links::DEFINED != 0 && self.max_version == 1 {
            return Err(Error::InvalidField("hello.links reserved bits"));
        }
        if self.replay_floor > MAX_REPLAY_FLOOR {
            return Err(Error::InvalidField("hello.replay_floor"));
        }
        Ok(())
    }
}
