//! Message authentication in the manner of MAVLink 2: a 13-byte signature trailer after the
//! CRC of a message whose header carries the [`SIGNED`] flag (`PROTOCOL.md` §10).
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 12 + n + 4 | the message (header with [`SIGNED`] set, body, CRC-32C over both) |
//! | 16 + n | 1 | key id |
//! | 17 + n | 6 | timestamp, u48 little-endian, 10 µs units since 2015-01-01 00:00:00 UTC |
//! | 23 + n | 6 | tag: the first 6 bytes of HMAC-SHA256(key, identity ‖ bytes 0 .. 23 + n) |
//!
//! `identity` is the 8-byte little-endian `unique_id` of the device on the link (§10.1 S3):
//! it is not sent, so a message signed for (or by) one device of a key group does not verify
//! on another. [`SigningKey::bound`] fixes it for a key.
//!
//! [`sign`] / [`sign_in_place`] append the trailer to an encoded message, [`Signer`] keeps the
//! sender's timestamps strictly increasing, [`split`] separates a received frame into message
//! and [`Signature`], and [`Verifier`] (fixed-size, no allocation) accepts or rejects frames and
//! counts every rejection ([`AuthCounters`]). [`DeviceAuth`] is a device's side of it all (its
//! keys, the unsigned-stop policy, the signing of its replies, the replay floor it persists
//! through a [`FloorStore`]).

mod device_auth;
mod floor;
mod verifier;

pub use device_auth::{DeviceAuth, UnsignedStopPolicy};
pub use floor::{FLOOR_LEASE, FloorLease, FloorStore, MemoryFloor};
pub use verifier::{AuthCounters, AuthError, KeyTableFull, SigningPolicy, Verified, Verifier};

use core::fmt;

use hmac::{Hmac, KeyInit, Mac};
use sha2::Sha256;

use crate::error::Error;
use crate::message::flags::SIGNED;
use crate::message::{CRC_LEN, HEADER_LEN, Packet, SIGNATURE_LEN, crc32c};
/// Bytes of the key id.
pub const KEY_ID_LEN: usize = 1;
/// Bytes of the signature timestamp (48 bits).
pub const TIMESTAMP_LEN: usize = 6;
/// Bytes of the truncated HMAC-SHA256 tag.
pub const TAG_LEN: usize = 6;
// The whole trailer is `message::SIGNATURE_LEN` (key id, timestamp and tag).
const _: () = assert!(SIGNATURE_LEN == KEY_ID_LEN + TIMESTAMP_LEN + TAG_LEN);
/// Bytes of a signing key.
pub const KEY_LEN: usize = 32;
/// The largest signature timestamp (2^48 - 1 units of 10 µs, about 89 years).
pub const TIMESTAMP_MAX: u64 = (1 << 48) - 1;
/// The signature timestamp's epoch, 2015-01-01 00:00:00 UTC, in Unix seconds (as MAVLink 2).
pub const EPOCH_UNIX_SECONDS: u64 = 1_420_070_400;
/// Microseconds per signature timestamp unit.
pub const TIMESTAMP_UNIT_US: u64 = 10;
/// How far above the last timestamp accepted under a key id (or its floor) a signed message's
/// timestamp may be and still be accepted: 3 years (365.25-day years) in signature units
/// (`PROTOCOL.md` §10.2 V6). A timestamp further ahead is rejected
/// ([`AuthError::TooFarAhead`]), so one clock fault cannot spend a key id's 89 years at once.
pub const MAX_TIMESTAMP_JUMP: u64 = 3 * 36_525 * 864 * 100_000;

type HmacSha256 = Hmac<Sha256>;

/// The signature timestamp for a Unix time in µs: 10 µs units since [`EPOCH_UNIX_SECONDS`]
/// (0 before the epoch, [`TIMESTAMP_MAX`] past 2104).
pub const fn timestamp_from_unix_us(unix_us: u64) -> u64 {
    let since = unix_us.saturating_sub(EPOCH_UNIX_SECONDS * 1_000_000) / TIMESTAMP_UNIT_US;
    if since > TIMESTAMP_MAX {
        TIMESTAMP_MAX
    } else {
        since
    }
}

/// A 32-byte HMAC-SHA256 key, the id that names it on the wire and the device identity its
/// tags cover (`PROTOCOL.md` §10.1 S3).
///
/// The HMAC key schedule (the inner and outer padded blocks) is computed once here, so each
/// signature costs only the hash of the message. `Debug` shows the id and identity, never the
/// key.
#[derive(Clone)]
pub struct SigningKey {
    id: u8,
    identity: u64,
    mac: HmacSha256,
}

impl SigningKey {
    /// The key `secret` under key id `id`, bound to identity 0 (no particular device: a
    /// device without a `unique_id`, or a host that does not know it yet). Use
    /// [`SigningKey::bound`] for a device's identity.
    pub fn new(id: u8, secret: &[u8; KEY_LEN]) -> SigningKey {
        // HMAC pads a key shorter than the hash's 64-byte block with zeros (RFC 2104), so
        // the padded block is the same key; this constructor cannot fail.
        let mut block = [0u8; 64];
        if let Some(head) = block.first_chunk_mut::<KEY_LEN>() {
            *head = *secret;
        }
        SigningKey {
            id,
            identity: 0,
            mac: HmacSha256::new(&block.into()),
        }
    }

    /// The same key, its tags covering the device identity `unique_id` (the `unique_id` of
    /// the device's Hello) instead.
    pub fn bound(&self, unique_id: u64) -> SigningKey {
        SigningKey {
            identity: unique_id,
            ..self.clone()
        }
    }

    /// The key id sent in every signature made with this key.
    pub const fn id(&self) -> u8 {
        self.id
    }

    /// The device identity (`unique_id`) its tags cover.
    pub const fn identity(&self) -> u64 {
        self.identity
    }

    /// The keyed hash with the identity absorbed: what every tag continues from.
    fn keyed(&self) -> HmacSha256 {
        self.mac.clone().chain_update(self.identity.to_le_bytes())
    }

    /// The full 6-byte tag of `signed_part` (message and the trailer's id and timestamp).
    fn tag(&self, signed_part: &[u8]) -> [u8; TAG_LEN] {
        let full = self
            .keyed()
            .chain_update(signed_part)
            .finalize()
            .into_bytes();
        let mut tag = [0u8; TAG_LEN];
        if let Some(head) = full.first_chunk::<TAG_LEN>() {
            tag = *head;
        }
        tag
    }

    /// True if `tag` is the tag of `signed_part`, compared in constant time (the hmac crate's
    /// `verify_truncated_left`).
    fn verify(&self, signed_part: &[u8], tag: &[u8; TAG_LEN]) -> bool {
        self.keyed()
            .chain_update(signed_part)
            .verify_truncated_left(tag)
            .is_ok()
    }
}

impl fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SigningKey")
            .field("id", &self.id)
            .field("identity", &self.identity)
            .finish_non_exhaustive()
    }
}

/// The trailer of a signed message as received.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Signature {
    /// The key id.
    pub key_id: u8,
    /// The timestamp, 10 µs units since [`EPOCH_UNIX_SECONDS`].
    pub timestamp: u64,
    /// The truncated tag.
    pub tag: [u8; TAG_LEN],
}

impl Signature {
    fn parse(trailer: &[u8; SIGNATURE_LEN]) -> Signature {
        let [key_id, t0, t1, t2, t3, t4, t5, g0, g1, g2, g3, g4, g5] = *trailer;
        Signature {
            key_id,
            timestamp: u64::from_le_bytes([t0, t1, t2, t3, t4, t5, 0, 0]),
            tag: [g0, g1, g2, g3, g4, g5],
        }
    }
}

/// The body length a header announces (0 if `frame` is shorter than a header).
fn body_len_of(frame: &[u8]) -> usize {
    frame
        .get(10..12)
        .and_then(|b| b.first_chunk::<2>())
        .map_or(0, |b| usize::from(u16::from_le_bytes(*b)))
}

/// The flags byte of a header (0 if `frame` is shorter than a header).
fn flags_of(frame: &[u8]) -> u8 {
    frame.get(2).copied().unwrap_or(0)
}

/// Separates a received frame into the message (header, body, CRC) and its signature, if
/// the header's [`SIGNED`] flag is set. Checks lengths only: at least a header and CRC,
/// `body_len` within bounds and exactly `16 + body_len` bytes, plus [`SIGNATURE_LEN`] when
/// signed ([`Error::Truncated`] if fewer, [`Error::BadLength`] if more). The CRC, the tag and
/// everything else are left to the caller ([`Verifier::verify`] checks them).
pub fn split(frame: &[u8]) -> Result<(&[u8], Option<Signature>), Error> {
    if frame.len() < HEADER_LEN + CRC_LEN {
        return Err(Error::Truncated);
    }
    if flags_of(frame) & SIGNED == 0 {
        return Packet::new_checked(frame).map(|_| (frame, None));
    }
    let message_len = HEADER_LEN + body_len_of(frame) + CRC_LEN;
    let (message, trailer) = frame
        .split_at_checked(message_len)
        .ok_or(Error::Truncated)?;
    Packet::new_checked(message)?;
    let trailer: &[u8; SIGNATURE_LEN] = match trailer.len() {
        SIGNATURE_LEN => trailer.first_chunk().ok_or(Error::Truncated)?,
        n if n < SIGNATURE_LEN => return Err(Error::Truncated),
        _ => return Err(Error::BadLength),
    };
    Ok((message, Some(Signature::parse(trailer))))
}

/// Signs the encoded message `buf[..message_len]` in place: sets [`SIGNED`] in its header,
/// rewrites its CRC and appends the trailer at `buf[message_len..]`; returns the signed
/// length, `message_len + 13`.
///
/// Errors: `message_len` is beyond `buf` ([`Error::BufferTooSmall`]), the message's lengths
/// are inconsistent ([`Error::Truncated`], [`Error::BadLength`]),
/// it is already signed ([`Error::UnsupportedFlags`]), `timestamp` is 0 or above
/// [`TIMESTAMP_MAX`] ([`Error::InvalidField`] `"signature.timestamp"`), or `buf` has no room
/// for the trailer ([`Error::BufferTooSmall`]). On error `buf` is unchanged.
pub fn sign_in_place(
    buf: &mut [u8],
    message_len: usize,
    key: &SigningKey,
    timestamp: u64,
) -> Result<usize, Error> {
    let message = buf.get(..message_len).ok_or(Error::BufferTooSmall)?;
    Packet::new_checked(message)?;
    let flags = flags_of(message);
    if flags & SIGNED != 0 {
        return Err(Error::UnsupportedFlags(flags));
    }
    if timestamp == 0 || timestamp > TIMESTAMP_MAX {
        return Err(Error::InvalidField("signature.timestamp"));
    }
    let total = message_len + SIGNATURE_LEN;
    let out = buf.get_mut(..total).ok_or(Error::BufferTooSmall)?;
    if let Some(f) = out.get_mut(2) {
        *f = flags | SIGNED;
    }
    let crc_at = message_len.saturating_sub(CRC_LEN);
    let crc = crc32c(out.get(..crc_at).unwrap_or(&[]));
    let (signed_part, tag_out) = out
        .split_at_mut_checked(message_len + KEY_ID_LEN + TIMESTAMP_LEN)
        .ok_or(Error::BufferTooSmall)?;
    let (crc_and_id, stamp) = signed_part
        .split_at_mut_checked(message_len + KEY_ID_LEN)
        .ok_or(Error::BufferTooSmall)?;
    if let Some(c) = crc_and_id
        .get_mut(crc_at..)
        .and_then(|c| c.first_chunk_mut::<CRC_LEN>())
    {
        *c = crc.to_le_bytes();
    }
    if let Some(id) = crc_and_id.last_mut() {
        *id = key.id();
    }
    if let (Some((t, _)), Some(s)) = (
        timestamp.to_le_bytes().split_first_chunk::<TIMESTAMP_LEN>(),
        stamp.first_chunk_mut::<TIMESTAMP_LEN>(),
    ) {
        *s = *t;
    }
    let tag = key.tag(signed_part);
    if let Some(t) = tag_out.first_chunk_mut::<TAG_LEN>() {
        *t = tag;
    }
    Ok(total)
}

/// Copies the encoded, unsigned `message` into `out` and signs it there ([`sign_in_place`]);
/// returns the signed length, `message.len() + 13`.
pub fn sign(
    message: &[u8],
    key: &SigningKey,
    timestamp: u64,
    out: &mut [u8],
) -> Result<usize, Error> {
    Packet::new_checked(message)?;
    let total = message.len() + SIGNATURE_LEN;
    if out.len() < total {
        return Err(Error::BufferTooSmall);
    }
    for (o, i) in out.iter_mut().zip(message) {
        *o = *i;
    }
    sign_in_place(out, message.len(), key, timestamp)
}

/// A sender's signing state: its key and the last timestamp it used, so every signature it
/// makes carries a strictly greater timestamp than the one before (`PROTOCOL.md` §10.1, rule S4).
#[derive(Clone, Debug)]
pub struct Signer {
    key: SigningKey,
    last: u64,
}

impl Signer {
    /// A signer whose first timestamp will be above `floor` (0 for a fresh key; a persisted
    /// or peer-announced high-water mark otherwise).
    pub fn new(key: SigningKey, floor: u64) -> Signer {
        Signer {
            key,
            last: floor.min(TIMESTAMP_MAX),
        }
    }

    /// The key this signer uses.
    pub fn key(&self) -> &SigningKey {
        &self.key
    }

    /// Signs with `key` from now on, keeping the timestamps increasing (a key rotation, or
    /// the same key bound to a device identity just learnt).
    pub fn set_key(&mut self, key: SigningKey) {
        self.key = key;
    }

    /// The last timestamp used (or the floor it started from).
    pub const fn last_timestamp(&self) -> u64 {
        self.last
    }

    /// Makes every later timestamp greater than `timestamp` (a receiver's announced
    /// high-water mark, after a restart of this sender).
    pub fn advance_past(&mut self, timestamp: u64) {
        self.last = self.last.max(timestamp.min(TIMESTAMP_MAX));
    }

    /// The timestamp for the next signature at clock reading `now` (10 µs units since the
    /// epoch, [`timestamp_from_unix_us`]): `now`, or one more than the last if the clock has
    /// not advanced. Does not consume it; [`Signer::sign_in_place`] does.
    pub fn next_timestamp(&self, now: u64) -> Result<u64, Error> {
        let next = now.max(self.last.saturating_add(1));
        if next > TIMESTAMP_MAX {
            Err(Error::InvalidField("signature.timestamp"))
        } else {
            Ok(next)
        }
    }

    /// Signs `buf[..message_len]` in place with the next timestamp ([`sign_in_place`]).
    pub fn sign_in_place(
        &mut self,
        buf: &mut [u8],
        message_len: usize,
        now: u64,
    ) -> Result<usize, Error> {
        let ts = self.next_timestamp(now)?;
        let n = sign_in_place(buf, message_len, &self.key, ts)?;
        self.last = ts;
        Ok(n)
    }

    /// Copies `message` into `out` and signs it with the next timestamp ([`sign`]).
    pub fn sign(&mut self, message: &[u8], out: &mut [u8], now: u64) -> Result<usize, Error> {
        let ts = self.next_timestamp(now)?;
        let n = sign(message, &self.key, ts, out)?;
        self.last = ts;
        Ok(n)
    }
}

#[cfg(test)]
mod tests;
