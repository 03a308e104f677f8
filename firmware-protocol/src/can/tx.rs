//! CAN transport: the 29-bit identifier layout, the tail byte, and segmentation of a message
//! into classic (8-byte) or CAN FD (64-byte) frames (`PROTOCOL.md` §7). Reassembly is in
//! [`crate::can_rx`].
//!
//! The transfer payload is the message exactly as on UDP (header, body, CRC-32C, and the
//! 13-byte signature trailer when signed), so the CRC covers the reassembled message. Each frame ends with a tail byte:
//! bit 7 start of transfer, bit 6 end of transfer, bit 5 toggle (1 in the first frame, then
//! alternating), bits 4..0 transfer id = the message's sequence number mod 32.

use crate::error::{CanError, Error};
use crate::message::Body;
use crate::message::CommandKind;
use crate::message::{MessageType, Packet, flags};
use crate::signing;

/// Tail byte: start of transfer.
pub const TAIL_SOT: u8 = 0x80;
/// Tail byte: end of transfer.
pub const TAIL_EOT: u8 = 0x40;
/// Tail byte: toggle.
pub const TAIL_TOGGLE: u8 = 0x20;
/// Tail byte: transfer id mask.
pub const TAIL_TID: u8 = 0x1F;
/// Lowest (most urgent) priority value.
pub const PRIORITY_HIGHEST: u8 = 0;
/// Highest (least urgent) priority value.
pub const PRIORITY_LOWEST: u8 = 7;

/// The data lengths a CAN FD frame can have.
pub const FD_LENGTHS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// Which CAN flavour a link uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CanKind {
    /// Classic CAN 2.0B: up to 8 data bytes per frame.
    Classic,
    /// CAN FD: up to 64 data bytes per frame, lengths from [`FD_LENGTHS`].
    Fd,
}

impl CanKind {
    /// Largest data field of one frame.
    pub const fn mtu(self) -> usize {
        match self {
            CanKind::Classic => 8,
            CanKind::Fd => 64,
        }
    }

    /// Message bytes one frame carries (the MTU less the tail byte).
    pub const fn payload_per_frame(self) -> usize {
        self.mtu() - 1
    }

    /// Whether a frame may have `len` data bytes.
    pub fn valid_len(self, len: usize) -> bool {
        match self {
            CanKind::Classic => len <= 8,
            CanKind::Fd => FD_LENGTHS.contains(&len),
        }
    }

    /// Data length of a frame that must hold `needed` bytes (rounded up for CAN FD).
    pub fn frame_len(self, needed: usize) -> usize {
        match self {
            CanKind::Classic => needed,
            CanKind::Fd => FD_LENGTHS
                .iter()
                .copied()
                .find(|&l| l >= needed)
                .unwrap_or(64),
        }
    }

    /// Frames a message of `message_len` bytes takes.
    pub const fn frame_count(self, message_len: usize) -> usize {
        if message_len == 0 {
            1
        } else {
            message_len.div_ceil(self.payload_per_frame())
        }
    }

    /// Bytes of a reassembled transfer of a `message_len`-byte message: the message plus
    /// the zero padding of the last CAN FD frame.
    pub fn transfer_len(self, message_len: usize) -> usize {
        let per = self.payload_per_frame();
        let full = self.frame_count(message_len) - 1;
        let last = message_len - full * per;
        full * per + self.frame_len(last + 1) - 1
    }
}

/// The fields of a fapstream 29-bit extended identifier (`PROTOCOL.md` §7.1).
///
/// `priority << 26 | message type << 18 | head id << 10 | from_device << 9 | host node << 2`;
/// bits 1..0 are reserved and zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CanId {
    /// 0 (most urgent) ..= 7.
    pub priority: u8,
    /// The message type byte.
    pub msg_type: u8,
    /// The head id.
    pub head_id: u8,
    /// Set when a device sends.
    pub from_device: bool,
    /// The host's node id, 0..=127: the sending host, or the host a device answers. Two
    /// hosts on one bus use different ids, so their identifiers never collide.
    pub host_node: u8,
}

/// Highest host node id.
pub const MAX_HOST_NODE: u8 = 127;

impl CanId {
    /// The raw 29-bit identifier.
    pub const fn to_raw(self) -> u32 {
        ((self.priority as u32 & 0x7) << 26)
            | ((self.msg_type as u32) << 18)
            | ((self.head_id as u32) << 10)
            | ((self.from_device as u32) << 9)
            | ((self.host_node as u32 & 0x7F) << 2)
    }

    /// Parses a raw identifier; reserved bits or bits above 28 set are an error.
    pub const fn from_raw(raw: u32) -> Result<CanId, CanError> {
        if raw & !0x1FFF_FFFC != 0 {
            return Err(CanError::BadId);
        }
        Ok(CanId {
            priority: (raw >> 26) as u8 & 0x7,
            msg_type: (raw >> 18) as u8,
            head_id: (raw >> 10) as u8,
            from_device: raw & (1 << 9) != 0,
            host_node: (raw >> 2) as u8 & 0x7F,
        })
    }
}

/// The recommended priority of a message (`PROTOCOL.md` §7.1): emergency stop 0, other
/// commands and acknowledgements 1, frames and targets 3, heartbeat 5, hello and telemetry 6.
pub fn default_priority(body: &Body) -> u8 {
    match body {
        Body::Command(c) if c.kind == CommandKind::EmergencyStop => 0,
        Body::Command(_) | Body::CommandAck(_) => 1,
        Body::FapFrame(_) | Body::ChannelTargets(_) => 3,
        Body::Heartbeat(_) | Body::TimeSyncRequest(_) | Body::TimeSyncReply(_) => 5,
        Body::Hello(_) | Body::Telemetry(_) => 6,
    }
}

/// One CAN frame: identifier and up to 64 data bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CanFrame {
    /// The 29-bit extended identifier.
    pub id: u32,
    len: u8,
    data: [u8; 64],
}

impl CanFrame {
    /// A frame from an identifier and data; `None` if `data` is longer than 64 bytes.
    pub fn new(id: u32, data: &[u8]) -> Option<CanFrame> {
        let mut buf = [0u8; 64];
        buf.get_mut(..data.len())?.copy_from_slice(data);
        Some(CanFrame {
            id,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// The data bytes.
    pub fn data(&self) -> &[u8] {
        self.data.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// Mutable data bytes (for fault injection in tests and simulators).
    pub fn data_mut(&mut self) -> &mut [u8] {
        self.data
            .get_mut(..usize::from(self.len))
            .unwrap_or(&mut [])
    }
}

/// Splits one encoded message into CAN frames (an iterator of [`CanFrame`]).
#[derive(Clone, Debug)]
pub struct Segmenter<'a> {
    message: &'a [u8],
    pos: usize,
    id: u32,
    tid: u8,
    toggle: bool,
    kind: CanKind,
    done: bool,
}

impl<'a> Segmenter<'a> {
    /// Segments `message` (the bytes of [`Message::encode`](crate::message::Message::encode),
    /// signed or not) at `priority` (0..=7) for host node `host_node` (0..=127). The
    /// identifier's type, head id and direction come from the header.
    ///
    /// Errors: the lengths do not add up ([`Error::Truncated`], [`Error::BadLength`]; a
    /// signed message must be exactly header, body, CRC and the 13-byte trailer, as
    /// [`signing::split`] checks), an unknown type ([`Error::UnknownType`]), or `priority` or
    /// `host_node` out of range ([`Error::InvalidField`]).
    pub fn new(
        message: &'a [u8],
        priority: u8,
        host_node: u8,
        kind: CanKind,
    ) -> Result<Self, Error> {
        if priority > PRIORITY_LOWEST {
            return Err(Error::InvalidField("can priority"));
        }
        if host_node > MAX_HOST_NODE {
            return Err(Error::InvalidField("can host_node"));
        }
        // A signed message is the message plus its trailer (PROTOCOL.md §10); the header,
        // body and CRC are checked on their own and the trailer must be exactly 13 bytes.
        let (unsigned, _) = signing::split(message)?;
        let p = Packet::new_checked(unsigned)?;
        if MessageType::from_u8(p.msg_type_byte()).is_none() {
            return Err(Error::UnknownType(p.msg_type_byte()));
        }
        let id = CanId {
            priority,
            msg_type: p.msg_type_byte(),
            head_id: p.head_id(),
            from_device: p.flags() & flags::FROM_DEVICE != 0,
            host_node,
        };
        Ok(Segmenter {
            message,
            pos: 0,
            id: id.to_raw(),
            tid: (p.seq() as u8) & TAIL_TID,
            toggle: true,
            kind,
            done: false,
        })
    }

    /// The identifier of every frame.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Frames this message takes.
    pub fn frame_count(&self) -> usize {
        self.kind.frame_count(self.message.len())
    }
}

impl Iterator for Segmenter<'_> {
    type Item = CanFrame;

    fn next(&mut self) -> Option<CanFrame> {
        if self.done {
            return None;
        }
        let per = self.kind.payload_per_frame();
        let left = self.message.len() - self.pos;
        let take = left.min(per);
        let chunk = &self.message[self.pos..self.pos + take];
        let sot = self.pos == 0;
        let eot = left <= per;
        let len = if eot {
            self.kind.frame_len(take + 1)
        } else {
            per + 1
        };
        let mut data = [0u8; 64];
        data[..take].copy_from_slice(chunk);
        let mut tail = self.tid;
        if sot {
            tail |= TAIL_SOT;
        }
        if eot {
            tail |= TAIL_EOT;
            self.done = true;
        }
        if self.toggle {
            tail |= TAIL_TOGGLE;
        }
        data[len - 1] = tail;
        self.toggle = !self.toggle;
        self.pos += take;
        Some(CanFrame {
            id: self.id,
            len: len as u8,
            data,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_layout() {
        let id = CanId {
            priority: 3,
            msg_type: 0x10,
            head_id: 0xA5,
            from_device: true,
            host_node: 0x55,
        };
        assert_eq!(
            id.to_raw(),
            3 << 26 | 0x10 << 18 | 0xA5 << 10 | 1 << 9 | 0x55 << 2
        );
        assert_eq!(CanId::from_raw(id.to_raw()), Ok(id));
        assert_eq!(CanId::from_raw(id.to_raw() | 1), Err(CanError::BadId));
        assert_eq!(CanId::from_raw(1 << 29), Err(CanError::BadId));
    }

    #[test]
    fn fd_lengths() {
        assert_eq!(CanKind::Fd.frame_len(9), 12);
        assert_eq!(CanKind::Fd.frame_len(64), 64);
        assert_eq!(CanKind::Fd.transfer_len(63), 63);
        assert_eq!(CanKind::Fd.transfer_len(64), 63 + 1);
        assert_eq!(CanKind::Fd.transfer_len(66), 63 + 3);
        assert_eq!(CanKind::Fd.transfer_len(72), 63 + 11);
        assert_eq!(CanKind::Classic.transfer_len(20), 20);
        assert_eq!(CanKind::Classic.frame_count(21), 3);
    }
}
