//! CAN transport (`PROTOCOL.md` §7): the 29-bit identifier layout and the tail byte,
//! segmentation of a message into classic (8-byte) or CAN FD (64-byte) frames ([`Segmenter`],
//! in `can::tx`) and reassembly of interleaved transfers ([`Reassembler`], in `can::rx`).

mod rx;
mod tx;

pub use crate::error::CanError;
pub use rx::{CanStats, Reassembler};
pub use tx::{
    CanFrame, CanId, CanKind, FD_LENGTHS, PRIORITY_HIGHEST, PRIORITY_LOWEST, Segmenter, TAIL_EOT,
    TAIL_SOT, TAIL_TID, TAIL_TOGGLE, default_priority,
};
