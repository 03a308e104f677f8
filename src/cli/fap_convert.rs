//! `fapstream fap convert IN OUT [--profile xface|greta|visage]`: `.fap` to `.fap` (for a
//! player), `.fap` to `.fba` and `.fba` to `.fap`, chosen by the file extensions.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fapstream::fap::dialect::SourceDialect;
use fapstream::fap::fba::{FbaOptions, encode_fba};
use fapstream::fap::masked::{MaskedPolicy, fill_file};
use fapstream::fap::text::{Profile, WriteOptions, write_fap_file};
use fapstream::fap::xface_fdp_fapu;

use super::info::load;
use fapstream::fap::info::is_fba;

/// Arguments of `fap convert`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input `.fap` or `.fba`.
    pub input: PathBuf,
    /// Output `.fap` or `.fba`.
    pub output: PathBuf,
    /// Target player for `.fap` output (default: the safe subset every reader accepts).
    #[arg(long, value_enum)]
    pub profile: Option<Profile>,
    /// With `--profile xface`: the Xface model's `.fdp`; FAP 19 is rescaled by IRISD0/MNS0
    /// from its `<fapu>` element to undo Xface's scaling of FAP 19 by MNS.
    #[arg(long)]
    pub xface_fdp: Option<PathBuf>,
    /// For `.fba` output: the global FAP quantiser 1..=31.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=31))]
    pub fap_quant: u8,
    /// For `.fba` output: an intra frame at least every N frames (0: only when needed).
    #[arg(long, default_value_t = 25)]
    pub intra_period: u32,
    /// Who wrote the input, as far as its values' meaning goes: `vreng` divides a 2.0
    /// file's values by 20 as VREng plays them; `auto` takes a 2.0 file as VREng's.
    #[arg(long, value_enum, default_value_t = SourceDialect::Auto)]
    pub source: SourceDialect,
    /// What masked-off FAPs are written as: none (the player decides), or a comma list of
    /// mirror (the left/right twin), lip (the inner/outer lip partner) and hold or zero.
    #[arg(long, default_value = "none")]
    pub masked: MaskedPolicy,
}

/// Runs `fap convert`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (mut file, warnings, _) = load(&args.input)?;
    for w in &warnings {
        eprintln!("{}: tolerated {w}", args.input.display());
    }
    if let Some(note) = args.source.to_standard(&mut file) {
        eprintln!("note: {note}");
    }
    let filled = fill_file(args.masked, &mut file);
    if filled > 0 {
        eprintln!("note: masked {}: {filled} FAP values filled", args.masked);
    }
    if is_fba(&args.output) {
        if args.profile.is_some_and(|p| p != Profile::Visage) {
            bail!(".fba output is the visage bitstream; --profile applies to .fap output");
        }
        let opts = FbaOptions {
            fap_quant: args.fap_quant,
            intra_period: args.intra_period,
        };
        let (bytes, report) = encode_fba(&file, &opts);
        std::fs::write(&args.output, &bytes)
            .with_context(|| format!("writing {}", args.output.display()))?;
        eprintln!(
            "wrote {}: {} frames ({} intra), {} bytes",
            args.output.display(),
            report.frames,
            report.intra_frames,
            report.bytes
        );
        if report.clamped > 0 {
            eprintln!(
                "note: {} values clamped to the codable range",
                report.clamped
            );
        }
        return Ok(());
    }
    let profile = args.profile.unwrap_or_default();
    let xface_fapu = match &args.xface_fdp {
        Some(p) if profile == Profile::Xface => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Some(
                xface_fdp_fapu(&text)
                    .with_context(|| format!("{}: no complete <fapu .../> element", p.display()))?,
            )
        }
        Some(_) => bail!("--xface-fdp needs --profile xface"),
        None => None,
    };
    let opts = WriteOptions {
        profile,
        xface_fapu,
    };
    let report = write_fap_file(&args.output, &file, &opts)?;
    eprintln!(
        "wrote {}: {} frames, profile {}",
        args.output.display(),
        report.frames,
        profile.name()
    );
    for n in &report.notes {
        eprintln!("note: {n}");
    }
    Ok(())
}
