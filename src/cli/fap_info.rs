//! `fapstream fap info FILE [--json] [--strict]`: version, frame rate, frame count, FAPs
//! used, value ranges and the deviations the tolerant reader accepted.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use fapstream::fap::FAPS;
use fapstream::fap::fba::decode_fba;
use fapstream::fap::text::{FapFile, Warning, read_fap, read_fap_strict};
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

/// Per-FAP statistics over a file.
#[derive(Debug, Clone, PartialEq)]
pub struct FapRange {
    /// FAP number.
    pub fap: usize,
    /// Frames that set it.
    pub frames: usize,
    /// Smallest and largest value (FAP 1/2: of select1).
    pub min: i64,
    /// Largest value.
    pub max: i64,
}

/// Which FAPs a file uses and their value ranges, in FAP order.
pub fn ranges(file: &FapFile) -> Vec<FapRange> {
    let mut out: Vec<FapRange> = Vec::new();
    for n in 1..=68 {
        let vals: Vec<i64> = file
            .values()
            .filter(|v| v.mask.contains(n))
            .map(|v| match n {
                1 => i64::from(v.viseme.select1),
                2 => i64::from(v.expression.select1),
                _ => i64::from(v.values[n - 1]),
            })
            .collect();
        if let (Some(min), Some(max)) = (vals.iter().min(), vals.iter().max()) {
            out.push(FapRange {
                fap: n,
                frames: vals.len(),
                min: *min,
                max: *max,
            });
        }
    }
    out
}

/// Reads FILE by extension: `.fba` is decoded, anything else read as `.fap` text.
pub fn load(path: &Path) -> anyhow::Result<(FapFile, Vec<Warning>, &'static str)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if is_fba(path) {
        let s = decode_fba(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        if let Some(e) = &s.error {
            eprintln!("warning: {}: decoding stopped early: {e}", path.display());
        }
        let frames = s.frames.iter().map(|f| f.values);
        let mut file = FapFile::from_values(&file_stem(path), s.fps, frames);
        file.header.version = "fba".to_string();
        for (f, d) in file.frames.iter_mut().zip(&s.frames) {
            f.number = i64::try_from(d.number).unwrap_or(i64::MAX);
        }
        Ok((file, Vec::new(), "fba"))
    } else {
        let r = read_fap(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok((r.file, r.warnings, "fap"))
    }
}

/// Whether `path` names an `.fba` file.
pub fn is_fba(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("fba"))
}

fn file_stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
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
