//! The receiver's side: which message types must be signed, the key table with one replay
//! window per key id, and the counters of every rejection (`PROTOCOL.md` §10.2, rules V1-V7).

use core::fmt;

use super::{MAX_TIMESTAMP_JUMP, Signature, SigningKey, TAG_LEN, TIMESTAMP_MAX, split};
use crate::error::Error;
use crate::message::Packet;

/// Which message types a receiver accepts only when signed, as a set of type bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SigningPolicy {
    required: [u32; 8],
}

impl SigningPolicy {
    /// Unsigned messages of every type are accepted (signed ones are still verified).
    pub const OPTIONAL: SigningPolicy = SigningPolicy { required: [0; 8] };
    /// Every message must be signed.
    pub const REQUIRED: SigningPolicy = SigningPolicy {
        required: [u32::MAX; 8],
    };

    /// This policy with messages of type byte `ty` required to be signed.
    pub const fn require(mut self, ty: u8) -> SigningPolicy {
        self.required[(ty >> 5) as usize] |= 1 << (ty & 31);
        self
    }

    /// This policy with messages of type byte `ty` accepted unsigned.
    pub const fn allow_unsigned(mut self, ty: u8) -> SigningPolicy {
        self.required[(ty >> 5) as usize] &= !(1 << (ty & 31));
        self
    }

    /// True if a message of type byte `ty` must be signed.
    pub const fn requires(&self, ty: u8) -> bool {
        self.required[(ty >> 5) as usize] & (1 << (ty & 31)) != 0
    }
}

impl Default for SigningPolicy {
    /// [`SigningPolicy::OPTIONAL`]: unsigned operation is the default.
    fn default() -> Self {
        SigningPolicy::OPTIONAL
    }
}

/// Why [`Verifier::verify`] rejected a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum AuthError {
    /// Not a well-formed message: lengths ([`Error::Truncated`], [`Error::BadLength`]) or the
    /// CRC ([`Error::BadCrc`]). A transmission error, not an authentication failure: the link
    /// counts it, [`AuthCounters`] does not.
    Message(Error),
    /// An unsigned message of a type the policy requires to be signed.
    Unsigned,
    /// A signature under a key id the receiver has no key for.
    UnknownKey(u8),
    /// A signature whose timestamp is not greater than the last one accepted under its key
    /// id: a replay, or a message overtaken by a newer one.
    Replayed,
    /// A signature whose timestamp is more than [`MAX_TIMESTAMP_JUMP`] above the last one
    /// accepted under its key id: a sender's clock fault (or a forgery), refused so that one
    /// timestamp cannot use up the key id.
    TooFarAhead,
    /// A signature whose tag does not match: a forged or altered message, a wrong key, or a
    /// message signed for another device of the key group (its identity, `PROTOCOL.md` §10.1).
    BadTag,
}

impl fmt::Display for AuthError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AuthError::Message(e) => write!(f, "{e}"),
            AuthError::Unsigned => f.write_str("unsigned message where a signature is required"),
            AuthError::UnknownKey(id) => write!(f, "signature under unknown key id {id}"),
            AuthError::Replayed => f.write_str("signature timestamp not newer (replay)"),
            AuthError::TooFarAhead => f.write_str("signature timestamp too far ahead"),
            AuthError::BadTag => f.write_str("signature tag mismatch"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for AuthError {}

/// [`Verifier::add_key`] found every key slot taken by another key id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct KeyTableFull;

/// Counts of accepted and rejected frames (u32, wrapping; take differences with wrapping
/// subtraction).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AuthCounters {
    /// Signed frames accepted.
    pub accepted_signed: u32,
    /// Unsigned frames accepted (their type does not require a signature).
    pub accepted_unsigned: u32,
    /// Unsigned frames rejected ([`AuthError::Unsigned`]).
    pub unsigned_rejected: u32,
    /// Frames signed under an unknown key id ([`AuthError::UnknownKey`]).
    pub unknown_key: u32,
    /// Frames with a stale timestamp ([`AuthError::Replayed`]).
    pub replayed: u32,
    /// Frames with a timestamp too far ahead ([`AuthError::TooFarAhead`]).
    pub too_far_ahead: u32,
    /// Frames with a wrong tag ([`AuthError::BadTag`]).
    pub bad_tag: u32,
}

impl AuthCounters {
    /// Every rejection for authentication reasons.
    pub const fn rejected(&self) -> u32 {
        self.unsigned_rejected
            .wrapping_add(self.unknown_key)
            .wrapping_add(self.replayed)
            .wrapping_add(self.too_far_ahead)
            .wrapping_add(self.bad_tag)
    }
}

/// A frame that [`Verifier::verify`] accepted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Verified<'a> {
    /// The message without the trailer: header (with the signed flag as sent), body and CRC,
    /// exactly `16 + body_len` bytes, ready for the message decoder.
    pub message: &'a [u8],
    /// The signature it carried, `None` for an accepted unsigned message.
    pub signature: Option<Signature>,
}

#[derive(Clone, Debug)]
struct KeySlot {
    key: SigningKey,
    last: u64,
}

/// The receiving side of signing: up to `K` keys, each with the last timestamp accepted under
/// its key id, a [`SigningPolicy`] and [`AuthCounters`]. Fixed size, no allocation.
///
/// The replay rule (`PROTOCOL.md` §10.2, V5): one stream per key id; a signed frame is accepted
/// only if its timestamp is strictly greater than the last accepted under that key id (or the
/// floor the key was added with). A key id not in the table is rejected, never given a slot,
/// so a flood of unknown ids cannot push a real stream's replay state out.
#[derive(Clone, Debug)]
pub struct Verifier<const K: usize> {
    slots: [Option<KeySlot>; K],
    policy: SigningPolicy,
    counters: AuthCounters,
    max_jump: u64,
}

impl<const K: usize> Verifier<K> {
    /// A verifier with no keys and the given policy (jump bound [`MAX_TIMESTAMP_JUMP`]).
    pub fn new(policy: SigningPolicy) -> Self {
        Verifier {
            slots: core::array::from_fn(|_| None),
            policy,
            counters: AuthCounters::default(),
            max_jump: MAX_TIMESTAMP_JUMP,
        }
    }

    /// Sets how far above a key id's last timestamp a new one may be (`PROTOCOL.md` §10.2
    /// V6; `u64::MAX`: no bound, for a receiver with a calendar clock that bounds timestamps
    /// by its clock instead, as a host does).
    pub fn set_max_jump(&mut self, units: u64) {
        self.max_jump = units;
    }

    /// Adds `key`, or replaces the key of the same id, accepting only timestamps above
    /// `floor` under it (the persisted high-water mark, `PROTOCOL.md` §10.4, P4; a replaced key
    /// keeps the higher of its old last timestamp and `floor`).
    pub fn add_key(&mut self, key: SigningKey, floor: u64) -> Result<(), KeyTableFull> {
        let floor = floor.min(TIMESTAMP_MAX);
        if let Some(slot) = self.slot_mut(key.id()) {
            slot.last = slot.last.max(floor);
            slot.key = key;
            return Ok(());
        }
        let free = self
            .slots
            .iter_mut()
            .find(|s| s.is_none())
            .ok_or(KeyTableFull)?;
        *free = Some(KeySlot { key, last: floor });
        Ok(())
    }

    /// Binds every key to the device identity `unique_id` (a host that learnt the device's
    /// identity from its Hello, `PROTOCOL.md` §10.1 S3); replay state is kept.
    pub fn bind(&mut self, unique_id: u64) {
        for slot in self.slots.iter_mut().flatten() {
            slot.key = slot.key.bound(unique_id);
        }
    }

    /// Raises every key's floor to at least `floor` (a persisted mark loaded after the keys,
    /// `PROTOCOL.md` §10.4 P4).
    pub fn raise_floor(&mut self, floor: u64) {
        let floor = floor.min(TIMESTAMP_MAX);
        for slot in self.slots.iter_mut().flatten() {
            slot.last = slot.last.max(floor);
        }
    }

    /// Removes the key of id `id`; false if there was none.
    pub fn remove_key(&mut self, id: u8) -> bool {
        match self
            .slots
            .iter_mut()
            .find(|s| s.as_ref().is_some_and(|k| k.key.id() == id))
        {
            Some(s) => {
                *s = None;
                true
            }
            None => false,
        }
    }

    /// The number of keys in the table.
    pub fn key_count(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }

    /// The last timestamp accepted under key id `id` (its floor before any), `None` if the
    /// verifier has no such key.
    pub fn last_timestamp(&self, id: u8) -> Option<u64> {
        self.slot(id).map(|s| s.last)
    }

    /// The highest timestamp accepted under any key (or the highest floor): what a device
    /// persists and announces so neither a reboot nor a host restart reopens old timestamps.
    pub fn high_water(&self) -> u64 {
        self.slots
            .iter()
            .flatten()
            .map(|s| s.last)
            .max()
            .unwrap_or(0)
    }

    /// The policy in force.
    pub const fn policy(&self) -> SigningPolicy {
        self.policy
    }

    /// Changes the policy.
    pub fn set_policy(&mut self, policy: SigningPolicy) {
        self.policy = policy;
    }

    /// The counters so far.
    pub const fn counters(&self) -> AuthCounters {
        self.counters
    }

    /// The key of id `id`, if held.
    pub(super) fn key(&self, id: u8) -> Option<&SigningKey> {
        self.slot(id).map(|s| &s.key)
    }

    fn slot(&self, id: u8) -> Option<&KeySlot> {
        self.slots.iter().flatten().find(|s| s.key.id() == id)
    }

    fn slot_mut(&mut self, id: u8) -> Option<&mut KeySlot> {
        self.slots.iter_mut().flatten().find(|s| s.key.id() == id)
    }

    /// Checks one received frame (message plus trailer if signed), in this order: lengths,
    /// CRC ([`AuthError::Message`]); unsigned: whether its type may be unsigned
    /// ([`AuthError::Unsigned`]); signed: the key id ([`AuthError::UnknownKey`]), the
    /// timestamp ([`AuthError::Replayed`], then [`AuthError::TooFarAhead`] past
    /// [`MAX_TIMESTAMP_JUMP`]), the tag ([`AuthError::BadTag`]). Only a frame that
    /// passes every check moves its key's last timestamp. Never panics.
    ///
    /// The timestamp is checked before the tag so a flood of stale frames costs no hash; a
    /// forged frame with a stale timestamp is therefore counted as replayed, not as bad tag.
    pub fn verify<'a>(&mut self, frame: &'a [u8]) -> Result<Verified<'a>, AuthError> {
        let (message, signature) = split(frame).map_err(AuthError::Message)?;
        let packet = Packet::new_checked(message).map_err(AuthError::Message)?;
        if packet.crc() != packet.compute_crc() {
            return Err(AuthError::Message(Error::BadCrc));
        }
        let Some(signature) = signature else {
            if self.policy.requires(packet.msg_type_byte()) {
                self.counters.unsigned_rejected = self.counters.unsigned_rejected.wrapping_add(1);
                return Err(AuthError::Unsigned);
            }
            self.counters.accepted_unsigned = self.counters.accepted_unsigned.wrapping_add(1);
            return Ok(Verified {
                message,
                signature: None,
            });
        };
        let counters = &mut self.counters;
        let Some(slot) = self
            .slots
            .iter_mut()
            .flatten()
            .find(|s| s.key.id() == signature.key_id)
        else {
            counters.unknown_key = counters.unknown_key.wrapping_add(1);
            return Err(AuthError::UnknownKey(signature.key_id));
        };
        if signature.timestamp <= slot.last {
            counters.replayed = counters.replayed.wrapping_add(1);
            return Err(AuthError::Replayed);
        }
        // A key still at floor 0 is unanchored (never used, provisioned without a floor): its
        // first timestamp sets the stream (PROTOCOL.md §10.2 V6).
        if slot.last != 0 && signature.timestamp - slot.last > self.max_jump {
            counters.too_far_ahead = counters.too_far_ahead.wrapping_add(1);
            return Err(AuthError::TooFarAhead);
        }
        let signed_part = frame
            .get(..frame.len().saturating_sub(TAG_LEN))
            .unwrap_or(&[]);
        if !slot.key.verify(signed_part, &signature.tag) {
            counters.bad_tag = counters.bad_tag.wrapping_add(1);
            return Err(AuthError::BadTag);
        }
        slot.last = signature.timestamp;
        counters.accepted_signed = counters.accepted_signed.wrapping_add(1);
        Ok(Verified {
            message,
            signature: Some(signature),
        })
    }
}
