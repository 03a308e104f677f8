//! Everything the link layer takes from `fapstream-protocol`, in one place: the encoded
//! message a link sends ([`OutMessage`]), what it yields ([`Incoming`]), and the encoders
//! and decoders the links and the session call. When the protocol crate's paths change, this
//! file changes.

use fapstream_protocol::can::default_priority;
pub(crate) use fapstream_protocol::can::{CanFrame, CanKind, Reassembler, Segmenter};
pub(crate) use fapstream_protocol::message::{
    AckResult, BROADCAST_HEAD, Body, Command, CommandAck, CommandKind, FapFrame, Header, Heartbeat,
    Hello, Identity, MAX_SIGNED_MESSAGE_LEN, Message, MessageType, PROTOCOL_VERSION, Telemetry,
    capabilities, links,
};
pub(crate) use fapstream_protocol::serial::{
    MAX_FRAME_LEN as MAX_SERIAL_FRAME_LEN, SerialReceiver,
};
pub(crate) use fapstream_protocol::signing::{
    AuthError, Signer, SigningPolicy, Verifier, timestamp_from_unix_us,
};
pub(crate) use fapstream_protocol::time_sync::{TimeSyncReply, TimeSyncRequest};
pub(crate) use fapstream_protocol::{Error as ProtocolError, FapMask, FapValues};

/// One encoded protocol message (header, body, CRC, and the signature trailer when the link
/// signs, `PROTOCOL.md` §10) ready for any link, with the CAN priority its body calls for.
#[derive(Clone)]
pub struct OutMessage {
    buf: [u8; MAX_SIGNED_MESSAGE_LEN],
    len: usize,
    priority: u8,
    msg_type: MessageType,
    key_frame: bool,
    seq: u16,
}

impl std::fmt::Debug for OutMessage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OutMessage")
            .field("type", &self.msg_type)
            .field("len", &self.len)
            .field("priority", &self.priority)
            .field("key_frame", &self.key_frame)
            .field("signed", &self.is_signed())
            .finish()
    }
}

impl OutMessage {
    /// Encodes `message` (`PROTOCOL.md` §2-5).
    pub fn encode(message: &Message) -> Result<OutMessage, ProtocolError> {
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let len = message.encode(&mut buf)?;
        Ok(OutMessage {
            buf,
            len,
            priority: default_priority(&message.body),
            msg_type: message.body.msg_type(),
            key_frame: matches!(&message.body, Body::FapFrame(f) if f.key_frame),
            seq: message.header.seq,
        })
    }

    /// The bytes of one message encoded elsewhere (signature trailer included, as a head
    /// that signs sends them), for a link to frame as they are. Fails if they do not decode.
    pub fn from_bytes(bytes: &[u8]) -> Result<OutMessage, ProtocolError> {
        let message = fapstream_protocol::udp::decode_datagram(bytes)?;
        let mut m = OutMessage::encode(&message)?;
        if bytes.len() > m.buf.len() {
            return Err(ProtocolError::FrameTooLong);
        }
        m.buf[..bytes.len()].copy_from_slice(bytes);
        m.len = bytes.len();
        Ok(m)
    }

    /// Encodes `message` and signs it with `signer` at clock reading `now` (10 µs units
    /// since 2015, [`timestamp_from_unix_us`]): the signed message is 13 bytes longer.
    pub fn encode_signed(
        message: &Message,
        signer: &mut Signer,
        now: u64,
    ) -> Result<OutMessage, ProtocolError> {
        let mut m = OutMessage::encode(message)?;
        m.len = signer.sign_in_place(&mut m.buf, m.len, now)?;
        Ok(m)
    }

    /// Whether the message carries a signature (`SIGNED` flag, `PROTOCOL.md` §10.1).
    pub fn is_signed(&self) -> bool {
        self.len > 2 && self.buf[2] & fapstream_protocol::message::flags::SIGNED != 0
    }

    /// The message's bytes, exactly as a UDP datagram carries them.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    /// The CAN priority (0 most urgent ..= 7), `PROTOCOL.md` §7.1.
    pub fn priority(&self) -> u8 {
        self.priority
    }

    /// The message type.
    pub fn msg_type(&self) -> MessageType {
        self.msg_type
    }

    /// The header's sequence number (in its type's sequence space).
    pub fn seq(&self) -> u16 {
        self.seq
    }

    /// Whether this is a FapFrame.
    pub fn is_frame(&self) -> bool {
        self.msg_type == MessageType::FapFrame
    }

    /// Whether this is a FapFrame with the key-frame flag.
    pub fn is_key_frame(&self) -> bool {
        self.key_frame
    }
}

/// The bytes of one received message as the link delivered them (header, body, CRC and
/// signature trailer if any), kept for signature checking (`PROTOCOL.md` §10.2).
#[derive(Clone, PartialEq, Eq)]
pub struct RawMessage {
    buf: [u8; MAX_SIGNED_MESSAGE_LEN],
    len: usize,
}

impl RawMessage {
    /// A copy of `bytes` (at most the longest signed message; longer input is cut, which the
    /// verifier then rejects as malformed).
    pub fn new(bytes: &[u8]) -> RawMessage {
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let len = bytes.len().min(buf.len());
        buf[..len].copy_from_slice(&bytes[..len]);
        RawMessage { buf, len }
    }

    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl std::fmt::Debug for RawMessage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawMessage")
            .field("len", &self.len)
            .finish()
    }
}

/// What a link yields.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)] // messages are the common case: no allocation per message
pub enum Incoming {
    /// A message that passed every check of `PROTOCOL.md` §4 (and, on CAN, §7.3), without
    /// its bytes: its signature (if any) cannot be checked, so a link with a signing key
    /// rejects it (links that can, yield [`Incoming::Received`]).
    Message(Message),
    /// A message that passed every check of `PROTOCOL.md` §4, with the bytes it arrived as,
    /// so the session can verify its signature (`PROTOCOL.md` §10.2) before acting on it.
    Received(Message, RawMessage),
    /// A message, serial frame or CAN transfer that failed; counted, never applied.
    Rejected(ProtocolError),
    /// Something the link noticed that is not a message (a CAN error frame such as bus-off,
    /// an ICMP port-unreachable): counted as an error with this text.
    Notice(String),
}

impl Incoming {
    /// A decoded message with the bytes it arrived as ([`Incoming::Received`]).
    pub fn received(message: Message, bytes: &[u8]) -> Incoming {
        Incoming::Received(message, RawMessage::new(bytes))
    }
}

/// Decodes one UDP datagram (or loopback message).
pub(crate) fn decode_message(bytes: &[u8]) -> Incoming {
    match fapstream_protocol::udp::decode_datagram(bytes) {
        Ok(m) => Incoming::received(m, bytes),
        Err(e) => Incoming::Rejected(e),
    }
}

/// COBS-frames `message` with its 0x00 delimiter into `out`; returns the length.
pub(crate) fn frame_serial(message: &[u8], out: &mut [u8]) -> Result<usize, ProtocolError> {
    fapstream_protocol::serial::frame_bytes(message, out)
}
