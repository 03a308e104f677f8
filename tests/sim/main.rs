//! The simulator layer: the simulated link, the simulated head and its profiles, trials in
//! virtual time, the `trial` command and the `sim --listen` bridge.

#[path = "../can_vm/mod.rs"]
mod can_vm;
#[path = "../cli_support/mod.rs"]
mod cli_support;

mod attacks;
mod bridge;
mod common;
mod floor;
mod head_driver;
mod keygen;
mod link_model;
mod listen;
mod listen_binding;
#[cfg(feature = "can")]
mod listen_can;
mod listen_end;
mod loopback;
mod loopback_cli;
mod profiles;
mod signing;
mod spec_parser;
#[cfg(feature = "plot")] // it draws a plot
mod trial_cli;
#[cfg(feature = "plot")]
mod trial_plot;
mod trial_programme;
mod trials;
