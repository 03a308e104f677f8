//! The typed errors of every encoder and decoder in this crate.

use core::fmt;

/// Why a message, a serial frame or a CAN transfer was rejected, or could not be encoded.
///
/// Decoders never panic: every malformed input maps to one of these.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Error {
    /// Fewer bytes than the header (or its `body_len`) says the message has.
    Truncated,
    /// A length that does not fit: bytes after the CRC, a body too long or too short for its
    /// message type, `body_len` above [`MAX_BODY_LEN`](crate::message::MAX_BODY_LEN).
    BadLength,
    /// The CRC-32C trailer does not match the header and body.
    BadCrc,
    /// The header's protocol version is not one this receiver implements.
    UnsupportedVersion(u8),
    /// A flag bit that this version does not define (or that the message type forbids) is set.
    UnsupportedFlags(u8),
    /// The message type byte names no message of this version.
    UnknownType(u8),
    /// A field holds a value out of its range, or a reserved bit is set. Names the field.
    InvalidField(&'static str),
    /// The caller's output buffer is too small for the encoded bytes.
    BufferTooSmall,
    /// Malformed COBS: a block that runs past the end of the frame.
    Cobs,
    /// A serial frame longer than the receiver's buffer (it was skipped up to the next `0x00`).
    FrameTooLong,
    /// A CAN frame or transfer broke the segmentation rules.
    Can(CanError),
}

/// How a CAN frame or a multi-frame transfer broke the rules of `PROTOCOL.md` §7.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum CanError {
    /// A frame with no data, so no tail byte.
    Empty,
    /// The identifier is not a valid fapstream identifier (reserved bits set or above 29 bits).
    BadId,
    /// A data length that CAN FD cannot send, or more than the link's frame carries.
    BadFrameLength,
    /// A frame of a transfer that was never started (no start-of-transfer frame).
    NoStart,
    /// The toggle bit did not alternate (a lost or repeated frame).
    BadToggle,
    /// The transfer id changed inside a transfer, or does not match the message's sequence.
    BadTransferId,
    /// A frame other than the last one was not full.
    ShortFrame,
    /// A new transfer started on the same identifier before the last one ended.
    Interrupted,
    /// All reassembly slots were busy; the oldest partial transfer was dropped.
    Evicted,
    /// The reassembled transfer is longer than any message.
    TooLong,
    /// Padding after the message in the last CAN FD frame is wrong (not zero, or too long).
    BadPadding,
    /// The message's type, head id or direction differ from the identifier's.
    IdMismatch,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Truncated => f.write_str("message truncated"),
            Error::BadLength => f.write_str("bad message length"),
            Error::BadCrc => f.write_str("CRC-32C mismatch"),
            Error::UnsupportedVersion(v) => write!(f, "unsupported protocol version {v}"),
            Error::UnsupportedFlags(x) => write!(f, "unsupported flags 0x{x:02x}"),
            Error::UnknownType(t) => write!(f, "unknown message type 0x{t:02x}"),
            Error::InvalidField(name) => write!(f, "invalid field `{name}`"),
            Error::BufferTooSmall => f.write_str("output buffer too small"),
            Error::Cobs => f.write_str("malformed COBS frame"),
            Error::FrameTooLong => f.write_str("serial frame longer than the receive buffer"),
            Error::Can(e) => write!(f, "CAN: {e}"),
        }
    }
}

impl fmt::Display for CanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CanError::Empty => "frame without a tail byte",
            CanError::BadId => "not a fapstream identifier",
            CanError::BadFrameLength => "invalid frame data length",
            CanError::NoStart => "frame of a transfer that never started",
            CanError::BadToggle => "toggle bit did not alternate",
            CanError::BadTransferId => "transfer id mismatch",
            CanError::ShortFrame => "a frame before the last one was not full",
            CanError::Interrupted => "transfer restarted before it ended",
            CanError::Evicted => "partial transfer evicted (no free reassembly slot)",
            CanError::TooLong => "transfer longer than any message",
            CanError::BadPadding => "bad padding in the last frame",
            CanError::IdMismatch => "message header differs from the CAN identifier",
        })
    }
}

impl From<CanError> for Error {
    fn from(e: CanError) -> Self {
        Error::Can(e)
    }
}

impl core::error::Error for Error {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Error::Can(e) => Some(e),
            _ => None,
        }
    }
}

impl core::error::Error for CanError {}
