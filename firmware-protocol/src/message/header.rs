//! The common 12-byte header, the CRC trailer, and a zero-copy [`Packet`] view over them.
//!
//! Layout (`PROTOCOL.md` §3), all multi-byte fields little-endian:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 1 | protocol version ([`PROTOCOL_VERSION`]) |
//! | 1 | 1 | message type ([`MessageType`]) |
//! | 2 | 1 | flags ([`flags`]) |
//! | 3 | 1 | head id (255 = broadcast) |
//! | 4 | 2 | sequence number (wraps) |
//! | 6 | 4 | sender timestamp, µs (wraps) |
//! | 10 | 2 | body length |
//! | 12 | n | body |
//! | 12 + n | 4 | CRC-32C of bytes 0 .. 12 + n |
//! | 16 + n | 13 | signature, iff flag `SIGNED` (`PROTOCOL.md` §10) |

use super::code_enum::code_enum;
use super::crc::crc32c;
use crate::error::Error;

/// The protocol version this crate speaks (header byte 0).
pub const PROTOCOL_VERSION: u8 = 1;
/// Bytes of the common header.
pub const HEADER_LEN: usize = 12;
/// Bytes of the CRC-32C trailer.
pub const CRC_LEN: usize = 4;
/// The longest body of any message, of any version (a worst-case [`FapFrame`](crate::message::FapFrame)).
pub const MAX_BODY_LEN: usize = 285;
/// The longest message: header, body and CRC.
pub const MAX_MESSAGE_LEN: usize = HEADER_LEN + MAX_BODY_LEN + CRC_LEN;
/// The head id that addresses every head on a link (host to device only).
pub const BROADCAST_HEAD: u8 = 0xFF;
/// Bytes of the signature trailer of a signed message: key id, 48-bit timestamp, 6-byte tag.
pub const SIGNATURE_LEN: usize = 13;
/// The longest signed message: header, body, CRC and signature.
pub const MAX_SIGNED_MESSAGE_LEN: usize = MAX_MESSAGE_LEN + SIGNATURE_LEN;

/// Flag bits of header byte 2.
pub mod flags {
    /// FapFrame only: the mask lists every FAP the sender drives; absent FAPs go to neutral.
    pub const KEY_FRAME: u8 = 0x01;
    /// Set on every message a device sends, clear on every message the host sends.
    pub const FROM_DEVICE: u8 = 0x02;
    /// A 13-byte signature follows the CRC (`PROTOCOL.md` §10).
    pub const SIGNED: u8 = 0x04;
    /// Every bit this version defines; a receiver rejects a message with any other bit set.
    pub const DEFINED: u8 = KEY_FRAME | FROM_DEVICE | SIGNED;
}

code_enum! {
    /// Header byte 1: which message the body holds.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    #[cfg_attr(feature = "defmt", derive(defmt::Format))]
    pub enum MessageType {
        /// Version and capability announcement ([`Hello`](crate::message::Hello)).
        Hello = 0x01,
        /// Liveness and sender state ([`Heartbeat`](crate::message::Heartbeat)).
        Heartbeat = 0x02,
        /// Device to host: start of a clock exchange
        /// ([`TimeSyncRequest`](crate::time_sync::TimeSyncRequest)).
        TimeSyncRequest = 0x03,
        /// Host to device: the host's times for it
        /// ([`TimeSyncReply`](crate::time_sync::TimeSyncReply)).
        TimeSyncReply = 0x04,
        /// One frame of FAP values ([`FapFrame`](crate::message::FapFrame)).
        FapFrame = 0x10,
        /// Calibrated actuator targets ([`ChannelTargets`](crate::message::ChannelTargets)).
        ChannelTargets = 0x11,
        /// A command to a device ([`Command`](crate::message::Command)).
        Command = 0x20,
        /// A device's answer to a command ([`CommandAck`](crate::message::CommandAck)).
        CommandAck = 0x21,
        /// Counters and positions from a device ([`Telemetry`](crate::message::Telemetry)).
        Telemetry = 0x30,
    }
}

impl MessageType {
    /// Whether a device sends it (`Some(true)`), the host (`Some(false)`), or both (`None`).
    pub const fn sent_by_device(self) -> Option<bool> {
        match self {
            MessageType::Hello | MessageType::Heartbeat => None,
            MessageType::FapFrame
            | MessageType::ChannelTargets
            | MessageType::Command
            | MessageType::TimeSyncReply => Some(false),
            MessageType::CommandAck | MessageType::Telemetry | MessageType::TimeSyncRequest => {
                Some(true)
            }
        }
    }

    /// Whether it belongs to the stream (FapFrame, ChannelTargets): the messages that share
    /// one sequence space, get the stale check and feed the watchdog (`PROTOCOL.md` §2).
    pub const fn is_stream(self) -> bool {
        matches!(self, MessageType::FapFrame | MessageType::ChannelTargets)
    }

    /// The sequence space of this type (`PROTOCOL.md` §2): the stream types share one, every
    /// other type has its own. Equal for two types iff they share a counter.
    pub const fn sequence_space(self) -> u8 {
        if self.is_stream() {
            MessageType::FapFrame as u8
        } else {
            self as u8
        }
    }
}

/// The validated header fields a sender chooses (version, type, body length and the
/// message-specific flags follow from the message itself).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Header {
    /// Target head (host to device) or sending head (device to host); 255 = broadcast.
    pub head_id: u8,
    /// Sequence number in the message type's sequence space (`PROTOCOL.md` §2); wraps.
    pub seq: u16,
    /// Sender's monotonic clock in microseconds (mod 2^32, wraps after ~71.6 min).
    pub timestamp_us: u32,
    /// True on messages a device sends.
    pub from_device: bool,
}

mod field {
    pub(super) const VERSION: usize = 0;
    pub(super) const TYPE: usize = 1;
    pub(super) const FLAGS: usize = 2;
    pub(super) const HEAD: usize = 3;
    pub(super) const SEQ: usize = 4;
    pub(super) const TIME: usize = 6;
    pub(super) const BODY_LEN: usize = 10;
}

/// A zero-copy view of one message (header, body, CRC) in a byte buffer.
///
/// Built only by [`Packet::new_checked`], which checks the lengths, so every accessor is
/// infallible. None can panic even if `T`'s `AsRef` misbehaves: they read through fixed-size
/// chunks of the buffer (zeros if it were ever shorter), so the compiler keeps no bounds check.
/// [`Packet::verify`] then checks the CRC, the version, the flags and the type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Packet<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Packet<T> {
    /// Wraps `buffer` after checking that it holds exactly one message without its signature
    /// trailer (split a signed frame first with [`crate::signing::split`]): at least a
    /// header and CRC, `body_len` at most [`MAX_BODY_LEN`], and exactly `12 + body_len + 4`
    /// bytes [`Error::Truncated`] if fewer, [`Error::BadLength`] if more or `body_len` too
    /// large (`PROTOCOL.md` §4 step 1).
    pub fn new_checked(buffer: T) -> Result<Packet<T>, Error> {
        let b = buffer.as_ref();
        let Some(head) = b.first_chunk::<HEADER_LEN>() else {
            return Err(Error::Truncated);
        };
        if b.len() < HEADER_LEN + CRC_LEN {
            return Err(Error::Truncated);
        }
        let body_len = usize::from(u16::from_le_bytes([
            head[field::BODY_LEN],
            head[field::BODY_LEN + 1],
        ]));
        if body_len > MAX_BODY_LEN {
            return Err(Error::BadLength);
        }
        let want = HEADER_LEN + body_len + CRC_LEN;
        if b.len() < want {
            return Err(Error::Truncated);
        }
        if b.len() > want {
            return Err(Error::BadLength);
        }
        Ok(Packet { buffer })
    }

    /// Checks, in this order (`PROTOCOL.md` §4 steps 2-6): the CRC [`Error::BadCrc`]; the
    /// version, exactly [`PROTOCOL_VERSION`] for every type, Hello included
    /// [`Error::UnsupportedVersion`]; the reserved flag bits [`Error::UnsupportedFlags`]; the
    /// type [`Error::UnknownType`]; the direction (`FROM_DEVICE` as the type requires, and no
    /// device message from head 255) [`Error::InvalidField`]`("flags.from_device")` /
    /// `("head_id")`; `KEY_FRAME` only on FapFrame [`Error::UnsupportedFlags`].
    pub fn verify(&self) -> Result<MessageType, Error> {
        if self.crc() != self.compute_crc() {
            return Err(Error::BadCrc);
        }
        let version = self.version();
        if version != PROTOCOL_VERSION {
            return Err(Error::UnsupportedVersion(version));
        }
        let f = self.flags();
        if f & !flags::DEFINED != 0 {
            return Err(Error::UnsupportedFlags(f));
        }
        let byte = self.msg_type_byte();
        let ty = MessageType::from_u8(byte).ok_or(Error::UnknownType(byte))?;
        let from_device = f & flags::FROM_DEVICE != 0;
        if ty.sent_by_device().is_some_and(|d| d != from_device) {
            return Err(Error::InvalidField("flags.from_device"));
        }
        if from_device && self.head_id() == BROADCAST_HEAD {
            return Err(Error::InvalidField("head_id"));
        }
        if f & flags::KEY_FRAME != 0 && ty != MessageType::FapFrame {
            return Err(Error::UnsupportedFlags(f));
        }
        Ok(ty)
    }

    /// Whether the sender signed it (flag `SIGNED`; the trailer is not part of the packet).
    pub fn is_signed(&self) -> bool {
        self.flags() & flags::SIGNED != 0
    }

    /// The whole message.
    pub fn as_bytes(&self) -> &[u8] {
        self.buffer.as_ref()
    }

    /// The header bytes (all zero if the buffer were shorter, which `new_checked` rules out).
    fn header_bytes(&self) -> [u8; HEADER_LEN] {
        self.as_bytes()
            .first_chunk::<HEADER_LEN>()
            .copied()
            .unwrap_or([0; HEADER_LEN])
    }

    /// Header byte 0: the protocol version.
    pub fn version(&self) -> u8 {
        self.header_bytes()[field::VERSION]
    }

    /// Header byte 1: the raw message type.
    pub fn msg_type_byte(&self) -> u8 {
        self.header_bytes()[field::TYPE]
    }

    /// Header byte 2: the raw flags.
    pub fn flags(&self) -> u8 {
        self.header_bytes()[field::FLAGS]
    }

    /// Header byte 3: the head id.
    pub fn head_id(&self) -> u8 {
        self.header_bytes()[field::HEAD]
    }

    /// The sequence number.
    pub fn seq(&self) -> u16 {
        let b = self.header_bytes();
        u16::from_le_bytes([b[field::SEQ], b[field::SEQ + 1]])
    }

    /// The sender timestamp in µs.
    pub fn timestamp_us(&self) -> u32 {
        let b = self.header_bytes();
        u32::from_le_bytes([
            b[field::TIME],
            b[field::TIME + 1],
            b[field::TIME + 2],
            b[field::TIME + 3],
        ])
    }

    /// The body length from the header (equal to `body().len()`).
    pub fn body_len(&self) -> usize {
        self.body().len()
    }

    /// The body bytes.
    pub fn body(&self) -> &[u8] {
        let b = self.as_bytes();
        b.get(HEADER_LEN..b.len().saturating_sub(CRC_LEN))
            .unwrap_or(&[])
    }

    /// The CRC trailer as sent.
    pub fn crc(&self) -> u32 {
        u32::from_le_bytes(
            self.as_bytes()
                .last_chunk::<CRC_LEN>()
                .copied()
                .unwrap_or([0; CRC_LEN]),
        )
    }

    /// The CRC-32C of the header and body.
    pub fn compute_crc(&self) -> u32 {
        let b = self.as_bytes();
        crc32c(b.get(..b.len().saturating_sub(CRC_LEN)).unwrap_or(&[]))
    }

    /// The header fields as a [`Header`].
    pub fn header(&self) -> Header {
        Header {
            head_id: self.head_id(),
            seq: self.seq(),
            timestamp_us: self.timestamp_us(),
            from_device: self.flags() & flags::FROM_DEVICE != 0,
        }
    }
}

/// The header for a body of `body_len` bytes (at most [`MAX_BODY_LEN`], checked by the
/// caller). `flag_bits` are the type's flags (`KEY_FRAME`, `SIGNED`).
pub(crate) fn emit_header(
    ty: MessageType,
    flag_bits: u8,
    h: &Header,
    body_len: usize,
) -> [u8; HEADER_LEN] {
    let flag_bits = flag_bits | if h.from_device { flags::FROM_DEVICE } else { 0 };
    let mut out = [0; HEADER_LEN];
    out[field::VERSION] = PROTOCOL_VERSION;
    out[field::TYPE] = ty as u8;
    out[field::FLAGS] = flag_bits;
    out[field::HEAD] = h.head_id;
    let [s0, s1] = h.seq.to_le_bytes();
    (out[field::SEQ], out[field::SEQ + 1]) = (s0, s1);
    let [t0, t1, t2, t3] = h.timestamp_us.to_le_bytes();
    (
        out[field::TIME],
        out[field::TIME + 1],
        out[field::TIME + 2],
        out[field::TIME + 3],
    ) = (t0, t1, t2, t3);
    let [l0, l1] = (body_len as u16).to_le_bytes();
    (out[field::BODY_LEN], out[field::BODY_LEN + 1]) = (l0, l1);
    out
}

/// Appends the CRC of `buf[..len]` at `buf[len..len + 4]`; returns `len + 4`, or
/// [`Error::BufferTooSmall`] if `buf` is shorter than that.
pub(crate) fn emit_crc(buf: &mut [u8], len: usize) -> Result<usize, Error> {
    let end = len.checked_add(CRC_LEN).ok_or(Error::BufferTooSmall)?;
    let (message, rest) = buf.split_at_mut_checked(len).ok_or(Error::BufferTooSmall)?;
    let crc = crc32c(message);
    rest.first_chunk_mut::<CRC_LEN>()
        .ok_or(Error::BufferTooSmall)?
        .copy_from_slice(&crc.to_le_bytes());
    Ok(end)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_checked() {
        assert_eq!(Packet::new_checked(&[0u8; 15][..]), Err(Error::Truncated));
        let mut b = [0u8; 16];
        assert!(Packet::new_checked(&b[..]).is_ok());
        b[10] = 1;
        assert_eq!(Packet::new_checked(&b[..]), Err(Error::Truncated));
        assert_eq!(Packet::new_checked(&[0u8; 17][..]), Err(Error::BadLength));
        let mut big = [0u8; 16];
        big[10..12].copy_from_slice(&(MAX_BODY_LEN as u16 + 1).to_le_bytes());
        assert_eq!(Packet::new_checked(&big[..]), Err(Error::BadLength));
    }
}
