//! The link layer and the sink interface against real parts: UDP sockets on 127.0.0.1, a
//! pseudo-terminal pair, a CAN bus double and a real vcan bus inside a throw-away VM, real
//! files read back by the FAP layer's readers, and the in-process loopback.

mod address;
mod can;
#[path = "../can_vm/mod.rs"]
mod can_vm;
#[path = "../cli_support/mod.rs"]
mod cli_support;
mod common;
mod device_state;
mod exit_codes;
mod file;
mod loopback;
mod pty;
mod retries;
mod serial;
mod session;
mod signing;
mod udp;
#[cfg(feature = "can")]
mod vcan;
