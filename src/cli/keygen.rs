//! `fapstream keygen PATH`: a new signing key file (PROTOCOL.md §10.4) for `?keyfile=PATH`
//! addresses and `sim --listen --keyfile PATH`.

use std::path::PathBuf;

use anyhow::Context;
use fapstream::link::keyfile;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The key file to create (refused if it exists); written with mode 0600.
    pub path: PathBuf,
    /// The key id the signatures carry (0..=255; one per link signed with this key).
    #[arg(long, default_value_t = 1)]
    pub key_id: u8,
    /// The unique id of the device the key is for (exactly 16 hex digits, as in the key
    /// file, from its Hello), checked
    /// when the device answers.
    #[arg(long, value_parser = keyfile::parse_device_id)]
    pub device: Option<u64>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let key =
        keyfile::generate(&args.path, args.key_id, args.device).context("creating the key file")?;
    println!(
        "wrote {} (key id {}, mode 0600): copy it to the device's maintenance path \
         (PROTOCOL.md §10.4) and use it as ?keyfile={}",
        args.path.display(),
        key.key_id,
        args.path.display()
    );
    Ok(())
}
