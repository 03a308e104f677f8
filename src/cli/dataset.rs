//! `fapstream dataset ...`: build, inspect face datasets.

use clap::Subcommand;

/// The dataset subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Writes the built-in procedural face as a dataset.
    Builtin(super::dataset_builtin::Args),
}

/// Runs a dataset subcommand.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Builtin(a) => super::dataset_builtin::run(a),
    }
}
