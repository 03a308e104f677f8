//! Issue 24 part A: fapstream's player sinks and sources against stand-ins written from each
//! player's documented protocol (Xface's task protocol, VREng's VAPS control and datagram
//! parser, the FBA bitstream, Greta's `FAPReceiver` on a real ActiveMQ broker), over real sockets on 127.0.0.1.

#[path = "../cli_support/mod.rs"]
mod cli_support;

// The broker and the Greta stand-in of `tests/players_b` (one copy serves both binaries).
#[allow(dead_code)]
#[path = "../players_b/broker.rs"]
mod broker;
#[allow(dead_code)]
#[path = "../players_b/greta_peer.rs"]
mod greta_peer;

mod all;
mod common;
mod fba;
mod masked;
mod relay;
mod vaps;
mod xface;
