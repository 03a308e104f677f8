//! Integration tests of the model layer (`fapstream::model`): fitting, synthesis, the model
//! file, thread-count independence, the evaluation protocols and the improved new-person
//! estimator, and the `train`/`synth`/`eval` commands. One test crate for the layer, one module
//! per topic.

#[path = "../cli_support/mod.rs"]
mod cli_support;
mod eval_common;
mod model_support;

mod cli;
mod eval_cli;
mod eval_folds;
mod eval_improved;
mod eval_metrics;
mod eval_protocols;
mod eval_tuning;
mod file;
mod fit;
mod synthesis;
mod threads;
