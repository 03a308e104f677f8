//! CAN transport (`PROTOCOL.md` §7): the 29-bit identifier layout and the tail byte,
//! segmentation of a message into classic (8-byte) or CAN FD (64-byte) frames ([`Segmenter`],
//! in `can::tx`) and reassembly of interleaved transfers ([`Reassembler`], in `can::rx`).

mod rx;
mod tx;

pub use crate::error::CanError;
pub use rx::{CanStats, MIN_SLOTS, Reassembler, TRANSFER_TIMEOUT_US};
pub use tx::{
    CanFrame, CanId, CanKind, FD_LENGTHS, MAX_HOST_NODE, PRIORITY_HIGHEST, PRIORITY_LOWEST,
    Segmenter, TAIL_EOT, TAIL_SOT, TAIL_TID, TAIL_TOGGLE, default_priority,
};
