//! Reassembly of CAN transfers into messages (`PROTOCOL.md` §7.3).
//!
//! Frames of different identifiers may interleave (a command overtakes a FAP frame by
//! priority), so the [`Reassembler`] keeps `SLOTS` (at least [`MIN_SLOTS`]) transfers in
//! progress, one per identifier. A transfer whose next frame does not come within
//! [`TRANSFER_TIMEOUT_US`] is dropped. On an FD link, transfers segmented for classic CAN
//! (8-byte frames, as sent before the peers negotiated FD) are reassembled as well. Every
//! drop is counted in [`CanStats`].

use heapless::Vec;

use super::tx::{CanFrame, CanId, CanKind, TAIL_EOT, TAIL_SOT, TAIL_TID, TAIL_TOGGLE};
use crate::error::{CanError, Error};
use crate::message::{
    CRC_LEN, HEADER_LEN, MAX_MESSAGE_LEN, MAX_SIGNED_MESSAGE_LEN, Message, SIGNATURE_LEN, flags,
};

/// Longest reassembled transfer: the longest signed message plus CAN FD padding.
const MAX_TRANSFER: usize = MAX_SIGNED_MESSAGE_LEN + 64;

/// Fewest transfers a receiver keeps in progress at once (`PROTOCOL.md` §7.3).
pub const MIN_SLOTS: usize = 4;

/// A transfer whose next frame has not arrived this long after the previous one is dropped
/// (`PROTOCOL.md` §7.3), µs.
pub const TRANSFER_TIMEOUT_US: u64 = 500_000;

/// Counters of a [`Reassembler`] (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CanStats {
    /// Frames pushed.
    pub frames: u32,
    /// Frames thrown away on their own (bad identifier or length, no transfer to join).
    pub frames_dropped: u32,
    /// Transfers reassembled and decoded into a message.
    pub transfers: u32,
    /// Transfers started and then dropped (bad toggle or transfer id, short frame,
    /// interrupted, evicted, timed out, too long, or the message failed to decode).
    pub transfers_dropped: u32,
    /// Of the dropped transfers, those whose message failed its CRC.
    pub crc_errors: u32,
    /// Of the dropped transfers, those that timed out.
    pub timeouts: u32,
}

impl CanStats {
    /// Everything thrown away: frames on their own plus dropped transfers (what Telemetry
    /// reports as `link_dropped`).
    pub const fn dropped(&self) -> u32 {
        self.frames_dropped.wrapping_add(self.transfers_dropped)
    }
}

#[derive(Clone, Debug)]
struct Slot {
    id: u32,
    tid: u8,
    next_toggle: bool,
    started: u32,
    last_us: u64,
    framing: CanKind,
    bytes: Vec<u8, MAX_TRANSFER>,
}

/// Reassembles interleaved CAN transfers (up to `SLOTS` at once, at least [`MIN_SLOTS`])
/// into messages.
#[derive(Clone, Debug)]
pub struct Reassembler<const SLOTS: usize = MIN_SLOTS> {
    kind: CanKind,
    slots: [Option<Slot>; SLOTS],
    starts: u32,
    last: Vec<u8, MAX_TRANSFER>,
    last_len: usize,
    stats: CanStats,
}

fn bump(c: &mut u32) {
    *c = c.wrapping_add(1);
}

impl<const SLOTS: usize> Reassembler<SLOTS> {
    const ENOUGH_SLOTS: () = assert!(SLOTS >= MIN_SLOTS, "a reassembler needs 4 slots");

    /// A reassembler for a classic or an FD link.
    pub fn new(kind: CanKind) -> Self {
        let () = Self::ENOUGH_SLOTS;
        Reassembler {
            kind,
            slots: core::array::from_fn(|_| None),
            starts: 0,
            last: Vec::new(),
            last_len: 0,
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

    /// The bytes (header, body, CRC and signature, without padding) of the message the last
    /// `Some(Ok(..))` of [`Reassembler::push`] returned, for signature checking; empty before
    /// the first. Valid until the next push.
    pub fn last_message_bytes(&self) -> &[u8] {
        self.last.get(..self.last_len).unwrap_or(&[])
    }

    fn drop_frame(&mut self, e: CanError) -> Option<Result<Message, Error>> {
        bump(&mut self.stats.frames_dropped);
        Some(Err(Error::Can(e)))
    }

    fn drop_transfer(&mut self, i: usize, e: Error) -> Option<Result<Message, Error>> {
        if let Some(slot) = self.slots.get_mut(i) {
            *slot = None;
        }
        bump(&mut self.stats.transfers_dropped);
        if e == Error::BadCrc {
            bump(&mut self.stats.crc_errors);
        }
        Some(Err(e))
    }

    /// Drops the transfers whose last frame came more than [`TRANSFER_TIMEOUT_US`] before
    /// `now_us`.
    fn expire(&mut self, now_us: u64) {
        for slot in self.slots.iter_mut() {
            if slot
                .as_ref()
                .is_some_and(|s| now_us.saturating_sub(s.last_us) > TRANSFER_TIMEOUT_US)
            {
                *slot = None;
                bump(&mut self.stats.transfers_dropped);
                bump(&mut self.stats.timeouts);
            }
        }
    }

    /// Feeds one frame received at `now_us` (the receiver's monotonic clock). Returns
    /// `Some(Ok(message))` when it completed a valid transfer, `Some(Err(..))` when it (or
    /// the transfer it belonged to) was dropped, and `None` when it was accepted into a
    /// transfer still in progress.
    pub fn push(&mut self, frame: &CanFrame, now_us: u64) -> Option<Result<Message, Error>> {
        bump(&mut self.stats.frames);
        self.expire(now_us);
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
        let tail = Tail::parse(tail);
        let current = self
            .slots
            .iter()
            .position(|s| s.as_ref().is_some_and(|s| s.id == frame.id));
        let index = if tail.sot {
            match self.start(frame.id, tail, data.len(), current, now_us) {
                Ok(Some(i)) => i,
                Ok(None) => return None,
                Err(e) => return self.drop_frame(e),
            }
        } else {
            let Some(i) = current else {
                return self.drop_frame(CanError::NoStart);
            };
            i
        };
        let Tail {
            eot, toggle, tid, ..
        } = tail;
        let check = match self.slots.get(index)?.as_ref() {
            Some(slot) if slot.tid != tid => Err(CanError::BadTransferId),
            Some(slot) if slot.next_toggle != toggle => Err(CanError::BadToggle),
            Some(slot) if !eot && data.len() != slot.framing.mtu() => Err(CanError::ShortFrame),
            Some(slot) if data.len() > slot.framing.mtu() => Err(CanError::BadFrameLength),
            Some(_) => Ok(()),
            None => return None,
        };
        if let Err(e) = check {
            return self.drop_transfer(index, Error::Can(e));
        }
        let appended = match self.slots.get_mut(index)?.as_mut() {
            Some(slot) => {
                slot.next_toggle = !toggle;
                slot.last_us = now_us;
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
        match finish(&slot, id) {
            Ok((m, len)) => {
                bump(&mut self.stats.transfers);
                self.last = slot.bytes;
                self.last_len = len;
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

    /// Opens a slot for a start-of-transfer frame of `len` bytes: a transfer of the same id
    /// still in progress (`current`) is dropped, and the oldest one when every slot is busy.
    /// `Err` when the first frame itself is bad; `Ok(None)` only if a slot vanished (never).
    fn start(
        &mut self,
        frame_id: u32,
        tail: Tail,
        len: usize,
        current: Option<usize>,
        now_us: u64,
    ) -> Result<Option<usize>, CanError> {
        if let Some(slot) = current.and_then(|i| self.slots.get_mut(i)) {
            *slot = None;
            bump(&mut self.stats.transfers_dropped);
        }
        if !tail.toggle {
            return Err(CanError::BadToggle);
        }
        // The first frame tells the framing: a full 8-byte frame that does not end the
        // transfer is classic segmentation, also on an FD link (PROTOCOL.md §7.2).
        let framing = if len <= CanKind::Classic.mtu() && !tail.eot {
            CanKind::Classic
        } else {
            self.kind
        };
        if !tail.eot && len != framing.mtu() {
            return Err(CanError::ShortFrame);
        }
        let i = match self.slots.iter().position(Option::is_none) {
            Some(i) => i,
            None => {
                let Some(oldest) = self.oldest() else {
                    return Ok(None);
                };
                if let Some(slot) = self.slots.get_mut(oldest) {
                    *slot = None;
                }
                bump(&mut self.stats.transfers_dropped);
                oldest
            }
        };
        self.starts = self.starts.wrapping_add(1);
        let Some(slot) = self.slots.get_mut(i) else {
            return Ok(None);
        };
        *slot = Some(Slot {
            id: frame_id,
            tid: tail.tid,
            next_toggle: true,
            started: self.starts,
            last_us: now_us,
            framing,
            bytes: Vec::new(),
        });
        Ok(Some(i))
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
}

/// Strips and checks the padding, decodes the message, checks it against the identifier;
/// returns it and its length in bytes.
fn finish(slot: &Slot, id: CanId) -> Result<(Message, usize), Error> {
    let bytes = slot.bytes.as_slice();
    let head = bytes.first_chunk::<HEADER_LEN>().ok_or(Error::Truncated)?;
    let signature = if head[2] & flags::SIGNED != 0 {
        SIGNATURE_LEN
    } else {
        0
    };
    let body_len = usize::from(u16::from_le_bytes([
        head[HEADER_LEN - 2],
        head[HEADER_LEN - 1],
    ]));
    let msg_len = HEADER_LEN + CRC_LEN + body_len + signature;
    if msg_len > bytes.len() {
        return Err(Error::Truncated);
    }
    if msg_len > MAX_MESSAGE_LEN + signature || slot.framing.transfer_len(msg_len) != bytes.len() {
        return Err(match slot.framing {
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
    if ty != id.msg_type || m.header.head_id != id.head_id || m.header.from_device != id.from_device
    {
        return Err(Error::Can(CanError::IdMismatch));
    }
    if (m.header.seq as u8) & TAIL_TID != slot.tid {
        return Err(Error::Can(CanError::BadTransferId));
    }
    Ok((m, msg_len))
}

/// The tail byte of a transfer's frame (PROTOCOL.md §7.2), split into its fields.
#[derive(Clone, Copy, Debug)]
struct Tail {
    /// Start of transfer.
    sot: bool,
    /// End of transfer.
    eot: bool,
    /// The toggle bit, alternating from 1 on the first frame.
    toggle: bool,
    /// The transfer id.
    tid: u8,
}

impl Tail {
    fn parse(byte: u8) -> Tail {
        Tail {
            sot: byte & TAIL_SOT != 0,
            eot: byte & TAIL_EOT != 0,
            toggle: byte & TAIL_TOGGLE != 0,
            tid: byte & TAIL_TID,
        }
    }
}
