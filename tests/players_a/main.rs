//! Issue 24 part A: fapstream's player sinks and sources against stand-ins written from each
//! player's documented protocol (Xface's task protocol, VREng's VAPS control and datagram
//! parser, the FBA bitstream), over real sockets on 127.0.0.1.

#[path = "../cli_support/mod.rs"]
mod cli_support;

mod all;
mod common;
mod fba;
mod relay;
mod vaps;
mod xface;
