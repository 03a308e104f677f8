//! UDP transport (`PROTOCOL.md` §6.2): exactly one message per datagram, nothing around it.
//!
//! The datagram is the message as [`Message::encode`] writes it; a datagram with bytes
//! after the message's CRC is rejected ([`Error::BadLength`]). Socket handling stays with
//! the host; these helpers only name the rule.

use crate::error::Error;
use crate::message::{MAX_SIGNED_MESSAGE_LEN, Message};

/// The UDP port a device listens on, unless configured otherwise (`PROTOCOL.md` §6.2).
pub const DEFAULT_PORT: u16 = 47_268;
/// The longest datagram (the longest signed message); receive buffers of this size suffice.
pub const MAX_DATAGRAM_LEN: usize = MAX_SIGNED_MESSAGE_LEN;

/// Encodes `msg` as one datagram into `out`; returns its length.
pub fn encode_datagram(msg: &Message, out: &mut [u8]) -> Result<usize, Error> {
    msg.encode(out)
}

/// Decodes one datagram.
pub fn decode_datagram(datagram: &[u8]) -> Result<Message, Error> {
    Message::decode(datagram)
}
