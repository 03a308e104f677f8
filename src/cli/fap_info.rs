//! `fapstream fap info FILE [--json] [--strict]`: version, frame rate, frame count, FAPs
//! used, value ranges and the deviations the tolerant reader accepted.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use fapstream::fap::FAPS;

use fapstream::fap::info::{self, is_fba, ranges};
use fapstream::fap::text::{FapFile, Warning, read_fap_strict};
use serde_json::json;

/// Arguments of `fap info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A `.fap` text file or a `.fba` bitstream.
    pub file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Fail (exit code 1) unless the file keeps to the safe subset; lists every deviation
    /// with its line and column.
    #[arg(long)]
    pub strict: bool,
}

/// Reads FILE by extension (`.fba` decoded, anything else read as `.fap` text), warning on
/// stderr when an `.fba` bitstream's decoding stopped early.
pub fn load(path: &Path) -> anyhow::Result<(FapFile, Vec<Warning>, &'static str)> {
    let loaded = info::load(path)?;
    if let Some(e) = &loaded.stopped_early {
        eprintln!("warning: {}: decoding stopped early: {e}", path.display());
    }
    Ok((loaded.file, loaded.warnings, loaded.format))
}

/// Runs `fap info`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.strict {
        if is_fba(&args.file) {
            bail!("--strict applies to .fap text files");
        }
        let bytes = std::fs::read(&args.file)
            .with_context(|| format!("reading {}", args.file.display()))?;
        if let Err(e) = read_fap_strict(&bytes) {
            bail!("{}: {e}", args.file.display());
        }
    }
    let (file, warnings, format) = load(&args.file)?;
    let r = ranges(&file);
    let h = &file.header;
    if args.json {
        let v = json!({
            "file": args.file.display().to_string(),
            "format": format,
            "version": h.version,
            "name": h.name,
            "fps": h.fps,
            "frames": file.frames.len(),
            "declared_frames": h.declared_frames,
            "first_frame_number": file.frames.first().map(|f| f.number),
            "faps_used": r.iter().map(|x| x.fap).collect::<Vec<_>>(),
            "ranges": r.iter().map(|x| json!({
                "fap": x.fap, "name": FAPS[x.fap - 1].name,
                "frames": x.frames, "min": x.min, "max": x.max,
            })).collect::<Vec<_>>(),
            "warnings": warnings.iter().map(|w| json!({
                "line": w.first.line, "column": w.first.column,
                "code": w.first.deviation.code(),
                "message": w.first.deviation.to_string(),
                "occurrences": w.occurrences,
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("file      {}", args.file.display());
    println!("format    {format}, version {}", h.version);
    println!("name      {:?}", h.name);
    println!("fps       {}", h.fps);
    let declared = h
        .declared_frames
        .map(|d| format!(" (header says {d})"))
        .unwrap_or_default();
    println!("frames    {}{declared}", file.frames.len());
    println!("FAPs used {}", r.len());
    for x in &r {
        println!(
            "  {:>2} {:<22} {:>5} frames  {:>8} .. {:<8}",
            x.fap,
            FAPS[x.fap - 1].name,
            x.frames,
            x.min,
            x.max
        );
    }
    if warnings.is_empty() {
        println!("tolerated nothing: the file keeps to the safe subset");
    } else {
        println!("tolerated:");
        for w in &warnings {
            println!("  {w}");
        }
    }
    Ok(())
}
