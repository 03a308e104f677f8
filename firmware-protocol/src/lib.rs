//! # fapstream-protocol: the wire contract between fapstream and a face's firmware
//!
//! `no_std`, no allocator. Everything a device (a Cortex-M4 driving servos, talking-head
//! firmware) and the host share lives here, so both run the same code. The normative
//! byte-level specification is `PROTOCOL.md` beside this crate's `Cargo.toml`; test vectors
//! for other implementations are in `vectors/`.
//!
//! Layers, in the style of smoltcp's `wire` module (zero-copy views over byte slices plus
//! validated representations; encoders write into the caller's buffer and return the
//! length; decoders never panic and return a typed [`Error`]):
//!
//! - [`fap_set`]: the plain value of one FAP frame (68-bit mask, low-level values, FAP 1
//!   viseme and FAP 2 expression), used by the host's FAP files too.
//! - [`header`]: the 12-byte common header, the CRC-32C trailer ([`crc`]) and the
//!   [`Packet`] view; [`message`]: [`Message`] = header + [`Body`], the bytes every link carries.
//! - Bodies: [`fap_frame`] ([`FapFrame`], bit-packed values, and the zero-copy
//!   [`FapFrameView`]) and [`messages`] ([`Hello`], [`Heartbeat`], [`Command`],
//!   [`ChannelTargets`], [`Telemetry`]).
//! - Links: [`serial`] (COBS framing, [`cobs`], and the resynchronising
//!   [`SerialReceiver`]), [`udp`] (one message per datagram), [`can`] and [`can_rx`]
//!   (29-bit identifiers, Cyphal-style tail bytes, segmentation and [`Reassembler`]).
//! - [`budget`]: bytes per frame and frame rates of each link; [`samples`]: reference frames.
//! - [`device`]: the device core (calibration, slew limits, watchdog); [`device_map`]
//!   converts between its types and the messages.
//! - [`signing`]: MAVLink 2-style message signing (HMAC-SHA256 trailer, replay-checking
//!   [`Verifier`]); [`time_sync`]: the device's estimate of the host clock ([`TimeSync`]);
//!   [`playout`]: frames applied at their intended time ([`PlayoutBuffer`]).
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

pub mod bitpack;
pub mod budget;
pub mod can;
pub mod can_rx;
pub mod cobs;
pub mod crc;
mod cursor;
pub mod device;
pub mod device_map;
pub mod error;
pub mod fap_frame;
pub mod fap_set;
pub mod header;
pub mod message;
pub mod messages;
pub mod playout;
pub mod samples;
pub mod serial;
pub mod signing;
pub mod time_sync;
pub mod udp;

pub use can::{CanFrame, CanId, CanKind, Segmenter};
pub use can_rx::{CanStats, Reassembler};
pub use error::{CanError, Error};
pub use fap_frame::{FapFrame, FapFrameView};
pub use fap_set::{Expression, FAP_COUNT, FapMask, FapValues, Viseme};
pub use header::{
    BROADCAST_HEAD, CRC_LEN, HEADER_LEN, Header, MAX_BODY_LEN, MAX_MESSAGE_LEN, MessageType,
    PROTOCOL_VERSION, Packet, seq_newer,
};
pub use message::{Body, Message};
pub use messages::{
    ChannelTargets, Command, Heartbeat, Hello, MAX_CHANNELS, Telemetry, TelemetryCounters,
};
pub use playout::{PlayoutBuffer, PlayoutConfig, PlayoutCounters, Pushed, Released};
pub use serial::{SerialReceiver, SerialStats};
pub use signing::{
    AuthCounters, AuthError, SIGNED, Signature, Signer, SigningKey, SigningPolicy, Verified,
    Verifier,
};
pub use time_sync::{ClockMap, TimeSync, TimeSyncConfig, TimeSyncReply, TimeSyncRequest};
