//! `fapstream fap ...`: MPEG-4 FAP files.

use clap::Subcommand;

#[path = "fap_convert.rs"]
pub mod convert;
#[path = "fap_info.rs"]
pub mod info;

/// The FAP subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Shows what a .fap or .fba file holds and what its reader had to tolerate.
    Info(info::Args),
    /// Converts .fap to .fap (player profile), .fap to .fba and .fba to .fap.
    Convert(convert::Args),
    /// Synthesises (or takes captured frames), extracts FAPs and writes a .fap file.
    Extract(super::fap_extract::Args),
    /// Drives a face with a FAP file and writes the mesh sequence.
    Apply(super::fap_apply::Args),
}

/// Runs a FAP subcommand.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Extract(a) => super::fap_extract::run(a),
        Command::Apply(a) => super::fap_apply::run(a),
    }
}
