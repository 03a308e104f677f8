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

/// The device core's [`Source`](crate::device::Source) of a datagram from `addr` (an
/// IPv4-mapped IPv6 address counts as the IPv4 one).
#[cfg(feature = "std")]
impl From<std::net::SocketAddr> for crate::device::Source {
    fn from(addr: std::net::SocketAddr) -> crate::device::Source {
        match addr {
            std::net::SocketAddr::V4(a) => crate::device::Source::udp_v4(a.ip().octets(), a.port()),
            std::net::SocketAddr::V6(a) => match a.ip().to_ipv4_mapped() {
                Some(v4) => crate::device::Source::udp_v4(v4.octets(), a.port()),
                None => crate::device::Source::Udp {
                    ip: a.ip().octets(),
                    port: a.port(),
                },
            },
        }
    }
}
