//! `fapstream fap_extract` (being written).

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`fap_extract` is not implemented yet")
}
