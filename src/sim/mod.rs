//! Hardware-in-the-loop simulation: a link that misbehaves the way real ones do and a head
//! that runs exactly the firmware's device core.
//!
//! - [`link`]: [`link::SimLink`], one direction of a simulated link (bandwidth with real framing
//!   overhead, latency, jitter, loss, bit errors, duplication, reordering, scheduled
//!   disconnects), seeded and reproducible, in virtual or real time; [`link::LinkSpec`] and its
//!   parser (`baud=115200,loss=0.2,ber=1e-4,drop_at=5s,restore_at=7s`).
//! - [`head`]: [`head::SimHead`], the host-side head of [`crate::head`] (the device core of
//!   `fapstream_protocol::device` and the TOML calibration profile) with simulated servos as
//!   its driver, behind the link's real receiver.
//! - [`trial`]: [`trial::run_trial`], a host streaming FapFrames to a head in virtual time, and the
//!   [`trial::TrialSummary`] of what happened, corrupted and stale frames measured against the
//!   sender's ledger.
//! - `plot`: the trial's positions over time as a PNG (cargo feature `plot`, on by default).
//! - [`realtime`]: [`realtime::RealTimeSim`], the same link and head driven by a monotonic clock (the
//!   `loopback` link and the `sim --listen` bridge).
//! - [`listen`]: [`listen::Listener`], the same head on the device end of a real link (UDP,
//!   serial, CAN), for a real host: the library behind `fapstream sim --listen`.
//! - [`loopback`]: [`loopback::attach`] serves a `loopback` link endpoint with a
//!   [`realtime::RealTimeSim`] on a worker thread it owns (the sim layer's one link adapter);
//!   [`loopback::attach_reporting`] also publishes the head's report to the loopback sink
//!   (`sim_head`), and [`loopback::SimHeadAddress`] reads `loopback?profile=` addresses.
//! - `emulators` (Unix): an emulated Pololu Maestro and an emulated Dynamixel bus on real
//!   pseudo-terminals, written from the vendors' manuals, for the servo drivers' tests and
//!   the demo.
//!
//! This module depends on `fapstream-protocol`, [`crate::head`] and (in its two link
//! adapters, [`loopback`] and [`listen`], only) [`crate::link`]: frames come from the caller.
//! The emulators depend on `serialport` only (they are the far end of a serial port, not a
//! use of [`crate::servo`]).

#[cfg(unix)]
pub mod emulators;
pub mod head;
pub mod link;
pub mod listen;
pub mod loopback;
#[cfg(feature = "plot")]
pub mod plot;
pub mod realtime;
pub mod trial;
