//! # fapstream-protocol: the wire contract between fapstream and a face's firmware
//!
//! `no_std`, no allocator. Everything a device (a Cortex-M4 driving servos, talking-head
//! firmware) and the host share lives here, so both run the same code. The normative
//! byte-level specification is `PROTOCOL.md` beside this crate's `Cargo.toml`; test vectors
//! for other implementations are in `vectors/`.
//!
//! Every item has exactly one public path. The crate root holds the plain FAP value types
//! (used by the host's FAP files too) and the one error type; everything else is grouped by
//! what it is, each group a module whose internals are private behind a facade of
//! re-exports (in the style of smoltcp's `wire`):
//!
//! - the root: [`FapValues`] (the value of one FAP frame: 68-bit [`FapMask`], low-level
//!   values, FAP 1 [`Viseme`] and FAP 2 [`Expression`]), [`FAP_COUNT`], and [`Error`];
//! - [`message`]: the 12-byte header, the CRC-32C, every message body and
//!   [`message::Message`] (= header + [`message::Body`]), the bytes every link carries;
//! - links: [`serial`] (COBS framing and the resynchronising receiver), [`udp`] (one message
//!   per datagram), [`can`] (29-bit identifiers, segmentation in `can::tx`, reassembly in
//!   `can::rx`);
//! - [`device`]: the device core (calibration, slew limits, watchdog, commands) and
//!   [`device::Device`], the protocol state around it (session, acknowledgements, signing,
//!   time sync, playout);
//! - [`signing`]: MAVLink 2-style message signing (HMAC-SHA256 trailer, replay-checking
//!   [`signing::Verifier`]); [`time_sync`]: the device's estimate of the host clock
//!   ([`time_sync::TimeSync`]); [`playout`]: frames applied at their intended time
//!   ([`playout::PlayoutBuffer`]).
//!
//! Encoders write into the caller's buffer and return the length or an [`Error`]; decoders
//! never panic and return a typed [`Error`].
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs, unreachable_pub)]

#[cfg(feature = "std")]
extern crate std;

mod cursor;
mod error;
mod fap_set;

pub mod can;
pub mod device;
pub mod message;
pub mod playout;
pub mod serial;
pub mod signing;
pub mod time_sync;
pub mod udp;

/// Reference frames and messages for tests, vectors and benches (feature `samples`; not part
/// of the stable API: host code must not depend on it).
#[cfg(any(test, feature = "samples"))]
#[doc(hidden)]
pub mod samples;

/// Link-budget arithmetic (`PROTOCOL.md` §8): what one message costs on each link, the
/// bits of a CAN frame, and the highest message rate a link carries (used by the host's
/// simulated links, the size tests and the vectors).
pub mod budget;

/// The crate README's firmware main loop, run as a doctest by `cargo test`.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctest;

pub use error::Error;
pub use fap_set::{Expression, FAP_COUNT, FapMask, FapValues, Viseme};
