//! `fapstream fap ...`: MPEG-4 FAP files.

use clap::Subcommand;

/// The FAP subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Synthesises (or takes captured frames), extracts FAPs and writes a .fap file.
    Extract(super::fap_extract::Args),
    /// Drives a face with a FAP file and writes the mesh sequence.
    Apply(super::fap_apply::Args),
}

/// Runs a FAP subcommand.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Extract(a) => super::fap_extract::run(a),
        Command::Apply(a) => super::fap_apply::run(a),
    }
}
