//! [`Message`]: a validated header plus one body, encoded to and decoded from the exact
//! bytes that every link carries (the UDP datagram; the COBS and CAN payloads).

use super::control::{Command, CommandAck, Heartbeat};
use super::fap_frame::FapFrame;
use super::header::{
    BROADCAST_HEAD, CRC_LEN, HEADER_LEN, Header, MAX_BODY_LEN, MessageType, Packet, emit_crc,
    emit_header, flags,
};
use super::hello::Hello;
use super::telemetry::{ChannelTargets, Telemetry};
use crate::error::Error;
use crate::time_sync::{TimeSyncReply, TimeSyncRequest};

/// The body of a message, one variant per [`MessageType`].
#[derive(Clone, Debug, PartialEq)]
pub enum Body {
    /// [`MessageType::Hello`].
    Hello(Hello),
    /// [`MessageType::Heartbeat`].
    Heartbeat(Heartbeat),
    /// [`MessageType::TimeSyncRequest`].
    TimeSyncRequest(TimeSyncRequest),
    /// [`MessageType::TimeSyncReply`].
    TimeSyncReply(TimeSyncReply),
    /// [`MessageType::FapFrame`].
    FapFrame(FapFrame),
    /// [`MessageType::ChannelTargets`].
    ChannelTargets(ChannelTargets),
    /// [`MessageType::Command`].
    Command(Command),
    /// [`MessageType::CommandAck`].
    CommandAck(CommandAck),
    /// [`MessageType::Telemetry`].
    Telemetry(Telemetry),
}

impl Body {
    /// The message type of this body.
    pub const fn msg_type(&self) -> MessageType {
        match self {
            Body::Hello(_) => MessageType::Hello,
            Body::Heartbeat(_) => MessageType::Heartbeat,
            Body::TimeSyncRequest(_) => MessageType::TimeSyncRequest,
            Body::TimeSyncReply(_) => MessageType::TimeSyncReply,
            Body::FapFrame(_) => MessageType::FapFrame,
            Body::ChannelTargets(_) => MessageType::ChannelTargets,
            Body::Command(_) => MessageType::Command,
            Body::CommandAck(_) => MessageType::CommandAck,
            Body::Telemetry(_) => MessageType::Telemetry,
        }
    }

    /// The body's bytes when encoded.
    pub fn len(&self) -> usize {
        match self {
            Body::Hello(_) => Hello::BODY_LEN,
            Body::Heartbeat(_) => Heartbeat::BODY_LEN,
            Body::TimeSyncRequest(_) => TimeSyncRequest::BODY_LEN,
            Body::TimeSyncReply(_) => TimeSyncReply::BODY_LEN,
            Body::FapFrame(f) => f.body_len(),
            Body::ChannelTargets(t) => t.body_len(),
            Body::Command(_) => Command::BODY_LEN,
            Body::CommandAck(_) => CommandAck::BODY_LEN,
            Body::Telemetry(t) => t.body_len(),
        }
    }

    /// Always false: every body has at least one byte (kept for clippy's `len` rule).
    pub fn is_empty(&self) -> bool {
        false
    }

    fn type_flags(&self) -> u8 {
        match self {
            Body::FapFrame(f) if f.key_frame => flags::KEY_FRAME,
            _ => 0,
        }
    }
}

/// One message: the header fields and the body.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// Head id, sequence number, timestamp, direction.
    pub header: Header,
    /// The body.
    pub body: Body,
}

impl Message {
    /// A message with the given header and body.
    pub const fn new(header: Header, body: Body) -> Message {
        Message { header, body }
    }

    /// Total encoded bytes: header, body and CRC.
    pub fn encoded_len(&self) -> usize {
        HEADER_LEN + self.body.len() + CRC_LEN
    }

    /// Encodes into `buf`; returns the bytes written. Errors: [`Error::BufferTooSmall`], or
    /// [`Error::InvalidField`] for a value the wire cannot carry (nothing is half-written
    /// that a receiver could take for a message: the CRC is written last).
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, Error> {
        let ty = self.body.msg_type();
        let from_device = self.header.from_device;
        if ty.sent_by_device().is_some_and(|d| d != from_device) {
            return Err(Error::InvalidField("flags.from_device"));
        }
        if from_device && self.header.head_id == BROADCAST_HEAD {
            return Err(Error::InvalidField("head_id"));
        }
        if buf.len() < HEADER_LEN + CRC_LEN {
            return Err(Error::BufferTooSmall);
        }
        let body_area_end = (buf.len() - CRC_LEN).min(HEADER_LEN + MAX_BODY_LEN);
        let body_out = &mut buf[HEADER_LEN..body_area_end];
        let n = match &self.body {
            Body::Hello(h) => h.encode_body(body_out, from_device)?,
            Body::Heartbeat(h) => h.encode_body(body_out)?,
            Body::TimeSyncRequest(t) => t.encode_body(body_out)?,
            Body::TimeSyncReply(t) => t.encode_body(body_out)?,
            Body::FapFrame(f) => f.encode_body(body_out)?,
            Body::ChannelTargets(t) => t.encode_body(body_out)?,
            Body::Command(c) => c.encode_body(body_out)?,
            Body::CommandAck(a) => a.encode_body(body_out)?,
            Body::Telemetry(t) => t.encode_body(body_out)?,
        };
        let header = emit_header(ty, self.body.type_flags(), &self.header, n);
        buf.first_chunk_mut::<HEADER_LEN>()
            .ok_or(Error::BufferTooSmall)?
            .copy_from_slice(&header);
        emit_crc(buf, HEADER_LEN + n)
    }

    /// Decodes exactly one message from `bytes` (no bytes before or after it).
    ///
    /// Checks in the order of `PROTOCOL.md` §4: lengths ([`Error::Truncated`],
    /// [`Error::BadLength`]), the CRC ([`Error::BadCrc`]), the version
    /// ([`Error::UnsupportedVersion`]), the flags ([`Error::UnsupportedFlags`]), the type
    /// ([`Error::UnknownType`]), the direction, then the body. A signature trailer is
    /// length-checked but not verified here (the device's verifier does that on the bytes).
    /// Never panics.
    pub fn decode(bytes: &[u8]) -> Result<Message, Error> {
        let (message, _signature) = crate::signing::split(bytes)?;
        let packet = Packet::new_checked(message)?;
        Self::from_packet(&packet)
    }

    /// Decodes from a length-checked [`Packet`] view (see [`Message::decode`]).
    pub fn from_packet<T: AsRef<[u8]>>(packet: &Packet<T>) -> Result<Message, Error> {
        let ty = packet.verify()?;
        let header = packet.header();
        let body = packet.body();
        let body = match ty {
            MessageType::Hello => Body::Hello(Hello::decode_body(body, header.from_device)?),
            MessageType::Heartbeat => Body::Heartbeat(Heartbeat::decode_body(body)?),
            MessageType::TimeSyncRequest => {
                Body::TimeSyncRequest(TimeSyncRequest::decode_body(body)?)
            }
            MessageType::TimeSyncReply => Body::TimeSyncReply(TimeSyncReply::decode_body(body)?),
            MessageType::FapFrame => {
                let key_frame = packet.flags() & flags::KEY_FRAME != 0;
                Body::FapFrame(FapFrame::decode_body(body, key_frame)?)
            }
            MessageType::ChannelTargets => Body::ChannelTargets(ChannelTargets::decode_body(body)?),
            MessageType::Command => Body::Command(Command::decode_body(body)?),
            MessageType::CommandAck => Body::CommandAck(CommandAck::decode_body(body)?),
            MessageType::Telemetry => Body::Telemetry(Telemetry::decode_body(body)?),
        };
        Ok(Message { header, body })
    }
}
