//! Serial framing (`PROTOCOL.md` §6.1): each message is COBS-encoded and followed by `0x00`.
//!
//! [`encode_frame`] produces the bytes to write; [`SerialReceiver`] turns a received byte
//! stream back into messages, resynchronising at the next `0x00` after any damage and
//! counting every frame and byte it threw away.

pub mod cobs;

use crate::error::Error;
use crate::message::Message;
use crate::message::{MAX_MESSAGE_LEN, MAX_SIGNED_MESSAGE_LEN};
use cobs::StreamDecoder;

/// The longest serial frame: COBS of the longest (signed) message plus the delimiter.
pub const MAX_FRAME_LEN: usize = cobs::max_encoded_len(MAX_SIGNED_MESSAGE_LEN) + 1;

/// Frames already-encoded message bytes: COBS, then the `0x00` delimiter. Returns the length.
pub fn frame_bytes(message: &[u8], out: &mut [u8]) -> Result<usize, Error> {
    let n = cobs::encode(message, out)?;
    *out.get_mut(n).ok_or(Error::BufferTooSmall)? = 0;
    Ok(n + 1)
}

/// Encodes `msg` and frames it for a serial link; returns the bytes written to `out`.
pub fn encode_frame(msg: &Message, out: &mut [u8]) -> Result<usize, Error> {
    let mut tmp = [0u8; MAX_MESSAGE_LEN];
    let n = msg.encode(&mut tmp)?;
    frame_bytes(tmp.get(..n).ok_or(Error::BufferTooSmall)?, out)
}

/// Counters of a [`SerialReceiver`] (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct SerialStats {
    /// Messages decoded.
    pub messages: u32,
    /// Frames thrown away for any reason.
    pub frames_discarded: u32,
    /// Bytes of those frames (delimiters not counted).
    pub bytes_discarded: u32,
    /// Of the thrown-away frames, those that failed the CRC.
    pub crc_errors: u32,
    /// Of the thrown-away frames, those with malformed COBS or longer than any message.
    pub framing_errors: u32,
}

/// Decodes messages from a serial byte stream.
#[derive(Clone, Debug, Default)]
pub struct SerialReceiver {
    cobs: StreamDecoder<MAX_SIGNED_MESSAGE_LEN>,
    rejected_frames: u32,
    rejected_bytes: u32,
    crc_errors: u32,
}

impl SerialReceiver {
    /// A receiver waiting for the first frame.
    pub const fn new() -> Self {
        SerialReceiver {
            cobs: StreamDecoder::new(),
            rejected_frames: 0,
            rejected_bytes: 0,
            crc_errors: 0,
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> SerialStats {
        let c = self.cobs.stats();
        SerialStats {
            messages: c.frames.wrapping_sub(self.rejected_frames),
            frames_discarded: c.frames_discarded.wrapping_add(self.rejected_frames),
            bytes_discarded: c.bytes_discarded.wrapping_add(self.rejected_bytes),
            crc_errors: self.crc_errors,
            framing_errors: c.frames_discarded,
        }
    }

    fn judge(&mut self, r: Result<Message, Error>) -> Result<Message, Error> {
        if let Err(e) = &r {
            self.rejected_frames = self.rejected_frames.wrapping_add(1);
            self.rejected_bytes = self
                .rejected_bytes
                .wrapping_add(self.cobs.last_frame_raw_len());
            if *e == Error::BadCrc {
                self.crc_errors = self.crc_errors.wrapping_add(1);
            }
        }
        r
    }

    /// The bytes (header, body, CRC, signature) of the message the last `Some(Ok(..))` of
    /// [`SerialReceiver::feed`] or [`SerialReceiver::push`] returned, for signature
    /// checking; valid until the next byte is fed.
    pub fn last_message_bytes(&self) -> &[u8] {
        self.cobs.last_frame()
    }

    /// Feeds one byte; returns a result when it was a delimiter ending a non-empty frame.
    pub fn push(&mut self, byte: u8) -> Option<Result<Message, Error>> {
        let r = match self.cobs.push(byte)? {
            Ok(frame) => Message::decode(frame),
            Err(e) => return Some(Err(e)),
        };
        Some(self.judge(r))
    }

    /// Feeds bytes until a frame ends or `data` runs out; returns the bytes consumed and the
    /// frame's result, if one ended. Call again with the rest.
    pub fn feed(&mut self, data: &[u8]) -> (usize, Option<Result<Message, Error>>) {
        let (used, got) = self.cobs.feed(data);
        let r = match got {
            None => return (used, None),
            Some(Err(e)) => return (used, Some(Err(e))),
            Some(Ok(frame)) => Message::decode(frame),
        };
        (used, Some(self.judge(r)))
    }
}
