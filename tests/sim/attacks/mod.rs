//! Red team: every attack of issue #17, replayed against the real `fapstream sim --listen
//! udp://` binary, written from `PROTOCOL.md` (§5.5, §9, §10, §13) and not from the code.
//!
//! The "host", the "panel" (a second safety station) and the "attacker" are separate UDP
//! sockets of the test; their bytes are made with the protocol crate's message encoder and
//! signer (or by hand for the broken ones). Each test asserts on what each socket received
//! (acknowledgements, the head's Hello and Telemetry with its counters by reason) and on the
//! JSON summary `sim --listen --json` prints when interrupted.

mod counting;
mod replies;
mod rig;
mod sessions;
mod stops;
