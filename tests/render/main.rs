//! Integration tests of the software renderer (`fapstream::render`) and the `render` command.
//! One test crate, one module per topic.

#[path = "../cli_support/mod.rs"]
mod cli_support;

mod cli;
mod labels;
mod look;
mod raster;
