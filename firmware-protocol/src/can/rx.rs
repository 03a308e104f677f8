//! Reassembly of CAN transfers into messages (`PROTOCOL.md` §7.4).
//!
//! Frames of different identifiers may interleave (a command overtakes a FAP frame by
//! priority), so the [`Reassembler`] keeps `SLOTS` transfers in progress, one per identifier.
//! A bad frame drops its transfer; every drop is counted in [`CanStats`].

use heapless::Vec;

use crate::can::{CanFrame, CanId, CanKind, TAIL_EOT, TAIL_SOT, TAIL_TID, TAIL_TOGGLE};
use crate::error::{CanError, Error};
use crate::message::Message;
use crate::message::{CRC_LEN, HEADER_LEN, MAX_MESSAGE_LEN};

/// Longest reassembled transfer: the longest message plus CAN FD padding.
const MAX_TRANSFER: usize = MAX_MESSAGE_LEN + 64;

/// Counters of a [`Reassembler`] (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct CanStats {
    /// Frames pushed.
    pub frames: u32,
    /// Frames thrown away on their own (bad identifier or length, no transfer to join).
    pub frames_dropped: u32,
    /// Transfers reassembled and decoded into a message.
    pub transfers: u32,
    /// Transfers started and then dropped (bad toggle or transfer id, short frame,
    /// interrupted, evicted, too long, or the message failed to decode).
    pub transfers_dropped: u32,
    /// Of the dropped transfers, those whose message failed its CRC.
    pub crc_errors: u32,
}

#[derive(Clone, Debug)]
struct Slot {
    id: u32,
    tid: u8,
    next_toggle: bool,
    started: u32,
    bytes: Vec<u8, MAX_TRANSFER>,
}

/// Reassembles interleaved CAN transfers (up to `SLOTS` at once) into messages.
#[derive(Clone, Debug)]
pub struct Reassembler<const SLOTS: usize = 4> {
    kind: CanKind,
    slots: [Option<Slot>; SLOTS],
    starts: u32,
    stats: CanStats,
}

fn bump(c: &mut u32) {
    *c = c.wrapping_add(1);
}

impl<const SLOTS: usize> Reassembler<SLOTS> {
    /// A reassembler for a classic or an FD link.
    pub fn new(kind: CanKind) -> Self {
        Reassembler {
            kind,
            slots: core::array::from_fn(|_| None),
            starts: 0,
            stats: CanStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> CanStats {
        self.stats
    }

    /// Transfers currently in progress.
    pub fn in_progress(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }

    fn drop_frame(&mut self, e: CanError) -> Option<Result<Message, Error>> {
        bump(&mut self.stats.frames_dropped);
        Some(Err(Error::Can(e)))
    }

    fn drop_transfer(&mut self, i: usize, e: Error) -> Option<Result<Message, Error>> {
        self.slots[i] = None;
        bump(&mut self.stats.transfers_dropped);
        if e == Error::BadCrc {
            bump(&mut self.stats.crc_errors);
        }
        Some(Err(e))
    }

    /// Feeds one received frame. Returns `Some(Ok(message))` when it completed a valid
    /// transfer, `Some(Err(..))` when it (or the transfer it belonged to) was dropped, and
    /// `None` when it was accepted into a transfer still in progress.
    pub fn push(&mut self, frame: &CanFrame) -> Option<Result<Message, Error>> {
        bump(&mut self.stats.frames);
        let id = match CanId::from_raw(frame.id) {
            Ok(id) => id,
            Err(e) => return self.drop_frame(e),
        };
        let data = frame.data();
        let Some((&tail, payload)) = data.split_last() else {
            return self.drop_frame(CanError::Empty);
        };
        if !self.kind.valid_len(data.len()) {
            return self.drop_frame(CanError::BadFrameLength);
        }
        let sot = tail & TAIL_SOT != 0;
        let eot = tail & TAIL_EOT != 0;
        let toggle = tail & TAIL_TOGGLE != 0;
        let tid = tail & TAIL_TID;
        let full = data.len() == self.kind.mtu();
        let current = self
            .slots
            .iter()
            .position(|s| s.as_ref().is_some_and(|s| s.id == frame.id));

        let index = if sot {
            if let Some(slot) = current.and_then(|i| self.slots.get_mut(i)) {
                *slot = None;
                bump(&mut self.stats.transfers_dropped);
            }
            if !toggle {
                return self.drop_frame(CanError::BadToggle);
            }
            if !eot && !full {
                return self.drop_frame(CanError::ShortFrame);
            }
            let i = match self.slots.iter().position(Option::is_none) {
                Some(i) => i,
                None => {
                    let oldest = self.oldest()?;
                    *self.slots.get_mut(oldest)? = None;
                    bump(&mut self.stats.transfers_dropped);
                    oldest
                }
            };
            self.starts = self.starts.wrapping_add(1);
            *self.slots.get_mut(i)? = Some(Slot {
                id: frame.id,
                tid,
                next_toggle: true,
                started: self.starts,
                bytes: Vec::new(),
            });
            i
        } else {
            let Some(i) = current else {
                return self.drop_frame(CanError::NoStart);
            };
            i
        };
        let check = match self.slots.get(index)?.as_ref() {
            Some(slot) if slot.tid != tid => Err(CanError::BadTransferId),
            Some(slot) if slot.next_toggle != toggle => Err(CanError::BadToggle),
            Some(_) if !eot && !full => Err(CanError::ShortFrame),
            Some(_) => Ok(()),
            None => return None,
        };
        if let Err(e) = check {
            return self.drop_transfer(index, Error::Can(e));
        }
        let appended = match self.slots.get_mut(index)?.as_mut() {
            Some(slot) => {
                slot.next_toggle = !toggle;
                slot.bytes.extend_from_slice(payload).is_ok()
            }
            None => return None,
        };
        if !appended {
            return self.drop_transfer(index, Error::Can(CanError::TooLong));
        }
        if !eot {
            return None;
        }
        let slot = self.slots.get_mut(index)?.take()?;
        match self.finish(&slot, id) {
            Ok(m) => {
                bump(&mut self.stats.transfers);
                Some(Ok(m))
            }
            Err(e) => {
                bump(&mut self.stats.transfers_dropped);
                if e == Error::BadCrc {
                    bump(&mut self.stats.crc_errors);
                }
                Some(Err(e))
            }
        }
    }

    fn oldest(&self) -> Option<usize> {
        let mut best: Option<(usize, u32)> = None;
        for (i, s) in self.slots.iter().enumerate() {
            if let Some(s) = s {
                let age = self.starts.wrapping_sub(s.started);
                if best.is_none_or(|(_, a)| age > a) {
                    best = Some((i, age));
                }
            }
        }
        best.map(|(i, _)| i)
    }

    /// Strips and checks the padding, decodes the message, checks it against the identifier.
    fn finish(&self, slot: &Slot, id: CanId) -> Result<Message, Error> {
        let bytes = slot.bytes.as_slice();
        let len_field = bytes
            .get(HEADER_LEN - 2..HEADER_LEN)
            .ok_or(Error::Truncated)?;
        let msg_len =
            HEADER_LEN + CRC_LEN + usize::from(u16::from_le_bytes([len_field[0], len_field[1]]));
        if msg_len > bytes.len() {
            return Err(Error::Truncated);
        }
        if msg_len > MAX_MESSAGE_LEN || self.kind.transfer_len(msg_len) != bytes.len() {
            return Err(match self.kind {
                CanKind::Classic => Error::BadLength,
                CanKind::Fd => Error::Can(CanError::BadPadding),
            });
        }
        let (message, padding) = bytes.split_at(msg_len);
        if padding.iter().any(|&b| b != 0) {
            return Err(Error::Can(CanError::BadPadding));
        }
        let m = Message::decode(message)?;
        let ty = m.body.msg_type() as u8;
        if ty != id.msg_type
            || m.header.head_id != id.head_id
            || m.header.from_device != id.from_device
        {
            return Err(Error::Can(CanError::IdMismatch));
        }
        if (m.header.seq as u8) & TAIL_TID != slot.tid {
            return Err(Error::Can(CanError::BadTransferId));
        }
        Ok(m)
    }
}
