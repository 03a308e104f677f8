//! [`DeviceAuth`]: a device's side of signing (`PROTOCOL.md` §10.3): its keys bound to its
//! identity, the policy for unsigned emergency stops, the signing of everything it sends,
//! and the replay floor it keeps across restarts through a [`FloorStore`].

use super::floor::{FloorLease, FloorStore};
use super::{Signer, SigningKey, Verified, Verifier};
use super::{flags_of, verifier::AuthError, verifier::KeyTableFull, verifier::SigningPolicy};
use crate::error::Error;
use crate::message::flags::SIGNED;
use crate::message::{Body, CommandKind, Message, MessageType};

/// What a device with a key does with an unsigned EmergencyStop (`PROTOCOL.md` §10.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum UnsignedStopPolicy {
    /// Carry it out and count it (the default, fail-safe: a second safety station without
    /// the key still stops the head; an attacker gains nothing by stopping it, and an
    /// unsigned stop never touches the session's command history).
    #[default]
    Accept,
    /// Reject it like any other unsigned message (answered `Unauthenticated`): for an
    /// installation where an unauthenticated stop is itself a hazard (a head in mid-air).
    Reject,
}

/// A device's signing state: up to `K` keys, all bound to the device's identity (its
/// `unique_id`), the [`UnsignedStopPolicy`], the signer for its own messages and the lease
/// rule for its persisted floor. Fixed size, no allocation.
#[derive(Clone, Debug)]
pub struct DeviceAuth<const K: usize> {
    verifier: Verifier<K>,
    identity: u64,
    signer: Option<Signer>,
    unsigned_stop: UnsignedStopPolicy,
    unsigned_stops: u32,
    lease: FloorLease,
}

impl<const K: usize> DeviceAuth<K> {
    /// No keys (everything accepted unsigned), for the device of identity `unique_id`.
    pub fn new(unique_id: u64) -> Self {
        DeviceAuth {
            verifier: Verifier::new(SigningPolicy::OPTIONAL),
            identity: unique_id,
            signer: None,
            unsigned_stop: UnsignedStopPolicy::Accept,
            unsigned_stops: 0,
            lease: FloorLease::new(0),
        }
    }

    /// Provisions `key`, bound to this device's identity, with replay floor `floor` (raised to
    /// a floor loaded before), and requires `policy` from then on. The first key is also the
    /// one the device signs with until a host signs under another.
    pub fn add_key(
        &mut self,
        key: SigningKey,
        floor: u64,
        policy: SigningPolicy,
    ) -> Result<(), KeyTableFull> {
        let key = key.bound(self.identity);
        let floor = floor.max(self.lease.stored());
        self.verifier.add_key(key.clone(), floor)?;
        self.verifier.set_policy(policy);
        match self.signer.as_mut() {
            Some(s) if s.key().id() == key.id() => s.set_key(key),
            Some(_) => {}
            None => self.signer = Some(Signer::new(key, floor)),
        }
        Ok(())
    }

    /// Whether a key is provisioned.
    pub fn keyed(&self) -> bool {
        self.verifier.key_count() > 0
    }

    /// The verifier (its counters, its high-water mark).
    pub fn verifier(&self) -> &Verifier<K> {
        &self.verifier
    }

    /// The policy for unsigned emergency stops in force.
    pub const fn unsigned_stop_policy(&self) -> UnsignedStopPolicy {
        self.unsigned_stop
    }

    /// Sets the policy for unsigned emergency stops.
    pub fn set_unsigned_stop_policy(&mut self, policy: UnsignedStopPolicy) {
        self.unsigned_stop = policy;
    }

    /// Unsigned emergency stops let through by [`UnsignedStopPolicy::Accept`] so far.
    pub const fn unsigned_stops(&self) -> u32 {
        self.unsigned_stops
    }

    /// Checks one received frame ([`Verifier::verify`]); with a key and
    /// [`UnsignedStopPolicy::Accept`], a well-formed unsigned EmergencyStop is let through
    /// as `Verified { signature: None }` (counted in [`DeviceAuth::unsigned_stops`], not
    /// in the verifier's counters). The device then signs its replies with the key id of
    /// the last verified signature.
    pub fn verify<'a>(&mut self, frame: &'a [u8]) -> Result<Verified<'a>, AuthError> {
        if self.keyed()
            && self.unsigned_stop == UnsignedStopPolicy::Accept
            && flags_of(frame) & SIGNED == 0
            && frame.get(1) == Some(&(MessageType::Command as u8))
            && let Ok(Message {
                body: Body::Command(c),
                ..
            }) = Message::decode(frame)
            && c.kind == CommandKind::EmergencyStop
        {
            self.unsigned_stops = self.unsigned_stops.wrapping_add(1);
            return Ok(Verified {
                message: frame,
                signature: None,
            });
        }
        let verified = self.verifier.verify(frame)?;
        if let (Some(sig), Some(signer)) = (verified.signature, self.signer.as_mut())
            && signer.key().id() != sig.key_id
            && let Some(key) = self.verifier.key(sig.key_id)
        {
            signer.set_key(key.clone());
        }
        Ok(verified)
    }

    /// Signs the encoded message `buf[..len]` in place when a key is held (returns the signed
    /// length; `len` unchanged without a key). The timestamp (`PROTOCOL.md` §10.1 S4, a
    /// device without a calendar clock): one above both the last one it signed with and the
    /// highest it accepted ([`Verifier::high_water`], which after a restart is the loaded floor).
    pub fn sign(&mut self, buf: &mut [u8], len: usize) -> Result<usize, Error> {
        match self.signer.as_mut() {
            Some(signer) => {
                signer.advance_past(self.verifier.high_water());
                signer.sign_in_place(buf, len, 0)
            }
            None => Ok(len),
        }
    }

    /// The device's replay floor, announced in its Hello (`PROTOCOL.md` §10.4 P4): the highest
    /// timestamp accepted under any key or signed by the device. A host continues above it.
    pub fn replay_floor(&self) -> u64 {
        let signed = self.signer.as_ref().map_or(0, Signer::last_timestamp);
        self.verifier.high_water().max(signed)
    }

    /// Loads the floor from `store` (at start, before any message): every key, and the
    /// device's own signatures, start above it. Returns it (0 for a store never written).
    pub fn load_floor<S: FloorStore>(&mut self, store: &mut S) -> Result<u64, S::Error> {
        let floor = store.load()?.unwrap_or(0);
        self.lease = FloorLease::new(floor);
        self.verifier.raise_floor(floor);
        if let Some(signer) = self.signer.as_mut() {
            signer.advance_past(floor);
        }
        Ok(floor)
    }

    /// Stores a new floor in `store` if the lease rule asks (the replay floor has passed the
    /// stored mark: store it plus [`super::FLOOR_LEASE`]); true if it wrote. Call after every
    /// message received and every message signed.
    pub fn persist_floor<S: FloorStore>(&mut self, store: &mut S) -> Result<bool, S::Error> {
        let Some(mark) = self.lease.due(self.replay_floor()) else {
            return Ok(false);
        };
        store.store(mark)?;
        self.lease.stored_mark(mark);
        Ok(true)
    }

    /// The mark last stored (or loaded).
    pub const fn stored_floor(&self) -> u64 {
        self.lease.stored()
    }
}
