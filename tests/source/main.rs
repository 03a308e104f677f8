//! Sources by address: the UDP source on a real socket (garbage counted and dropped,
//! signatures required with a key file, frames handed over whole), and `fapstream relay`
//! through the real binaries (a stream from another process, a recording).

#[path = "../cli_support/mod.rs"]
mod cli_support;

mod relay;
mod udp;
