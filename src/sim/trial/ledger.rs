//! The sender's record of what it sent, so that what the head applies can be checked
//! against it: corrupted and stale frames are measured, not assumed.

use std::collections::HashMap;

use fapstream_protocol::message::{Message, MessageType};

/// One sent message.
#[derive(Clone, Debug)]
struct Sent {
    /// Position in the send order (never wraps, unlike `seq`).
    index: u64,
    /// When the host offered it, µs.
    sent_us: u64,
    message: Message,
}

/// What a received message turned out to be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Exactly what was sent under its sequence number; `index` is its place in the send
    /// order, `sent_us` when it was sent.
    Genuine {
        /// Send-order index.
        index: u64,
        /// Send time, µs.
        sent_us: u64,
    },
    /// Nothing like it was sent: damaged on the way, yet it passed the receiver's checks.
    Corrupted,
}

/// Messages by type and sequence number (each type has its own sequence space; the newest
/// message for each number is kept).
#[derive(Clone, Debug, Default)]
pub struct Ledger {
    by_seq: HashMap<(MessageType, u16), Sent>,
    next_index: u64,
}

impl Ledger {
    /// Records `message` as sent at `sent_us`.
    pub fn record(&mut self, message: &Message, sent_us: u64) {
        let sent = Sent {
            index: self.next_index,
            sent_us,
            message: message.clone(),
        };
        self.next_index += 1;
        self.by_seq
            .insert((message.body.msg_type(), message.header.seq), sent);
    }

    /// Compares a received message with what was sent under its sequence number.
    pub fn check(&self, message: &Message) -> Verdict {
        match self
            .by_seq
            .get(&(message.body.msg_type(), message.header.seq))
        {
            Some(s) if s.message == *message => Verdict::Genuine {
                index: s.index,
                sent_us: s.sent_us,
            },
            _ => Verdict::Corrupted,
        }
    }
}
