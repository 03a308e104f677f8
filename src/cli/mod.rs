//! One module per subcommand. Each parses its arguments, calls the library and prints.

pub mod args;
pub mod control;
pub mod dataset;
pub mod dataset_builtin;
pub mod demo;
pub mod eval;
pub mod fap;
pub mod fap_apply;
pub mod fap_extract;
pub mod fit_args;
pub mod keygen;
pub mod loopback_heads;
pub mod play;
pub mod ports;
pub mod relay;
pub mod render;
pub mod sim;
pub mod stream;
pub mod style_args;
pub mod synth;
pub mod train;
pub mod trial;
pub mod view;
#[cfg(feature = "zenoh")]
pub mod zenoh_router;
