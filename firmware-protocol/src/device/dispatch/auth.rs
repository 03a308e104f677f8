//! The signing hooks of [`Device`] (`PROTOCOL.md` §10.3-§10.4): keys, the unsigned-stop
//! policy, the answers to what fails verification, the signing of what the device sends and
//! its replay floor. The logic is [`DeviceAuth`](crate::signing::DeviceAuth)'s; this is where
//! the device core calls it.

use super::{DEVICE_KEYS, Device, SIGNED_TYPES};
use crate::device::counters::bump;
use crate::device::handled::Handled;
use crate::error::Error;
use crate::message::{AckResult, Body, Message};
use crate::signing::{
    AuthError, DeviceAuth, FloorStore, KeyTableFull, SigningKey, UnsignedStopPolicy,
};

impl<const N: usize, const P: usize> Device<N, P> {
    /// Provisions a signing key (`PROTOCOL.md` §10.4), bound to this device's identity
    /// (`DeviceInfo::identity.unique_id`, §10.1 S3): from now on Hello, FapFrame,
    /// ChannelTargets, Command and TimeSyncReply are accepted only signed and verified (an
    /// unsigned EmergencyStop as the [`UnsignedStopPolicy`] says), with timestamps above
    /// `floor` and above a floor loaded by [`Device::load_floor`]; everything the device
    /// sends is signed ([`Device::encode`]). At most [`DEVICE_KEYS`] keys.
    pub fn add_key(&mut self, key: SigningKey, floor: u64) -> Result<(), KeyTableFull> {
        self.auth.add_key(key, floor, SIGNED_TYPES)
    }

    /// Whether a key is provisioned (and so signing required).
    pub fn requires_signing(&self) -> bool {
        self.auth.keyed()
    }

    /// The highest signature timestamp accepted so far.
    pub fn signature_high_water(&self) -> u64 {
        self.auth.verifier().high_water()
    }

    /// The device's signing state: its verifier's counters, the unsigned stops it let
    /// through, its replay floor (`PROTOCOL.md` §10.4 P4, what its Hello announces).
    pub fn auth(&self) -> &DeviceAuth<DEVICE_KEYS> {
        &self.auth
    }

    /// Sets what a keyed device does with an unsigned EmergencyStop (`PROTOCOL.md` §10.3;
    /// [`UnsignedStopPolicy::Accept`] by default).
    pub fn set_unsigned_stop_policy(&mut self, policy: UnsignedStopPolicy) {
        self.auth.set_unsigned_stop_policy(policy);
    }

    /// Loads the replay floor from non-volatile `store` (`PROTOCOL.md` §10.4 P4): call once at
    /// start, after [`Device::add_key`] and before the first message. Returns the floor.
    pub fn load_floor<S: FloorStore>(&mut self, store: &mut S) -> Result<u64, S::Error> {
        self.auth.load_floor(store)
    }

    /// Writes a new replay floor to `store` when the lease rule of P4 asks (at most once per
    /// [`crate::signing::FLOOR_LEASE`] of signed traffic); true if it wrote. Call after every
    /// [`Device::receive`] and [`Device::encode`].
    pub fn persist_floor<S: FloorStore>(&mut self, store: &mut S) -> Result<bool, S::Error> {
        self.auth.persist_floor(store)
    }

    /// Encodes a message the device sends into `out` and, when it holds a key, signs it
    /// (`PROTOCOL.md` §10.3: the timestamp rule of §10.1 S4 for a device); returns the length.
    /// A CommandAck with result Unauthenticated goes unsigned: it tells a host without the
    /// right key why it is refused, and a keyed host acts on nothing unsigned. `out` must
    /// hold the signed message ([`crate::message::MAX_SIGNED_MESSAGE_LEN`] always does).
    pub fn encode(&mut self, message: &Message, out: &mut [u8]) -> Result<usize, Error> {
        let n = message.encode(out)?;
        match &message.body {
            Body::CommandAck(a) if a.result == AckResult::Unauthenticated => Ok(n),
            _ => self.auth.sign(out, n),
        }
    }

    /// Counts a signature failure; a command addressed here gets an Unauthenticated ack, a
    /// host Hello addressed here the device's own (signed) Hello, adopting nothing: it tells
    /// the host the device's identity and replay floor (`PROTOCOL.md` §10.4 P5).
    pub(super) fn reject(&mut self, msg: Option<&Message>, e: AuthError) -> Handled {
        bump(&mut self.refused.auth_rejected);
        let Some(Message { header, body }) = msg else {
            return Handled::Unauthenticated(e);
        };
        if header.from_device || header.head_id != self.info.head_id {
            return Handled::Unauthenticated(e);
        }
        match body {
            Body::Command(c) => Handled::Command {
                ack: self.ack(header.seq, c, AckResult::Unauthenticated),
                answer: true,
                from_session: false,
            },
            Body::Hello(_) => Handled::HelloUnauthenticated {
                error: e,
                reply: self.hello(),
            },
            _ => Handled::Unauthenticated(e),
        }
    }
}
