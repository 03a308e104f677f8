//! # fapstream-protocol: the wire contract between fapstream and a face's firmware
//!
//! `no_std`, no allocator. Everything a device (a Cortex-M4 driving servos, talking-head
//! firmware) and the host share lives here, so both run the same code:
//!
//! - [`fap_set`]: the plain value of one FAP frame (68-bit mask, low-level values, FAP 1 viseme
//!   and FAP 2 expression), used by the host's FAP files too.
//!
//! The normative byte-level specification is `PROTOCOL.md` beside this crate's `Cargo.toml`.
#![no_std]
#![forbid(unsafe_code)]

#[cfg(feature = "std")]
extern crate std;

pub mod device;
pub mod fap_set;

pub use fap_set::{Expression, FAP_COUNT, FapMask, FapValues, Viseme};
