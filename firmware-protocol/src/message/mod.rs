//! Messages: the common 12-byte header, the CRC-32C trailer, the bodies of every message type
//! and [`Message`] = header + [`Body`], the exact bytes every link carries (`PROTOCOL.md`
//! §1-§5).
//!
//! - [`Header`], [`MessageType`], [`flags`], the zero-copy [`Packet`] view and the length
//!   constants;
//! - [`crc32c`], the one checksum;
//! - sequence-number arithmetic ([`seq_order`], [`seq_newer`], [`SeqOrder`]);
//! - the bodies: [`FapFrame`] (bit-packed values, with the zero-copy [`FapFrameView`]),
//!   [`Hello`], [`Heartbeat`], [`Command`], [`CommandAck`], [`ChannelTargets`],
//!   [`Telemetry`].

mod bitpack;
pub(crate) mod code_enum;
mod control;
mod crc;
mod envelope;
mod fap_frame;
mod header;
mod hello;
mod seq;
mod telemetry;

pub use control::{AckResult, Command, CommandAck, CommandKind, Heartbeat, MAX_MODE};
pub use crc::crc32c;
pub use envelope::{Body, Message};
pub use fap_frame::{FapFrame, FapFrameView, ValueIter};
pub use header::{
    BROADCAST_HEAD, CRC_LEN, HEADER_LEN, Header, MAX_BODY_LEN, MAX_MESSAGE_LEN,
    MAX_SIGNED_MESSAGE_LEN, MessageType, PROTOCOL_VERSION, Packet, SIGNATURE_LEN, flags,
};
pub use hello::{Hello, Identity, MAX_REPLAY_FLOOR, capabilities, links};
pub use seq::{SeqOrder, seq_newer, seq_order};
pub use telemetry::{ChannelTargets, MAX_CHANNELS, Telemetry, TelemetryCounters};
