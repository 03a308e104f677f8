//! `fapstream dataset ...`: build, inspect face datasets.

use clap::Subcommand;

#[path = "dataset_builtin.rs"]
mod builtin;
#[path = "dataset_from_model.rs"]
mod from_model;
#[path = "dataset_info.rs"]
mod info;

/// The dataset subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Writes the built-in procedural face as a dataset.
    Builtin(builtin::Args),
    /// Builds a dataset from a real face model (sfm, ict or candide).
    FromModel(from_model::Args),
    /// Describes a dataset directory.
    Info(info::Args),
}

/// Runs a dataset subcommand.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Builtin(a) => builtin::run(a),
        Command::FromModel(a) => from_model::run(a),
        Command::Info(a) => info::run(a),
    }
}

/// The line saying a dataset of `frames` frames per sequence was written to `out`.
pub fn wrote_line(out: &std::path::Path, data: &fapstream::face::Dataset, frames: usize) -> String {
    format!(
        "wrote {}: {} people x {} expressions, {} frames of {} vertices, {} feature points",
        out.display(),
        data.people().len(),
        data.expressions().len(),
        frames,
        data.n_vertices(),
        data.features.len()
    )
}
