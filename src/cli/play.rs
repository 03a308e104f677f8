//! `fapstream play FILE.fap|FILE.fba --to ADDR ...`: relays a recorded FAP file to sinks at
//! its own frame rate (or `--fps`, resampling), with the status line and summary of
//! `stream`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fapstream::engine::{FileSource, Pipeline};
use fapstream::fap::FapValues;
use fapstream::fap::fba::decode_fba;
use fapstream::fap::text::read_fap_file;

use super::stream::{ClockArgs, print_summary, report_thread_setup, run_until_done};

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording: a `.fap` text file or an `.fba` bitstream.
    pub file: PathBuf,
    /// A sink address (repeatable), as for `stream`.
    #[arg(long = "to", required = true)]
    pub to: Vec<String>,
    /// Clock rate; default: the file's own frame rate.
    #[arg(long)]
    pub fps: Option<f64>,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
}

/// The frames of a `.fap` or `.fba` file (full state per frame) and its frame rate.
pub fn read_recording(path: &std::path::Path) -> anyhow::Result<(Vec<FapValues>, f64)> {
    let is_fba = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("fba"));
    if is_fba {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let stream = decode_fba(&bytes).with_context(|| format!("decoding {}", path.display()))?;
        if let Some(e) = &stream.error {
            eprintln!(
                "{}: decoding stopped early ({e}); relaying the {} frames before it",
                path.display(),
                stream.frames.len()
            );
        }
        let frames = stream.frames.iter().map(|f| f.values).collect();
        Ok((frames, stream.fps))
    } else {
        let outcome = read_fap_file(path).with_context(|| format!("reading {}", path.display()))?;
        if !outcome.warnings.is_empty() {
            eprintln!(
                "{}: {} warning(s) from the tolerant reader: {}",
                path.display(),
                outcome.warnings.len(),
                outcome.warning_codes().join(", ")
            );
        }
        // Masked-off FAPs hold their last value: every frame then carries the full state.
        Ok((outcome.file.held(), outcome.file.header.fps))
    }
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (frames, file_fps) = read_recording(&args.file)?;
    if frames.is_empty() {
        bail!("{}: no frames to play", args.file.display());
    }
    let fps = args.fps.unwrap_or(file_fps);
    let n = frames.len();
    let source = FileSource::new(frames, file_fps).map_err(anyhow::Error::msg)?;
    let name = args
        .file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fapstream play".into());
    let cfg = args.clock.config(fps, None, &name);
    if !args.clock.json {
        eprintln!(
            "playing {} ({n} frames at {file_fps} fps, {:.2} s) at {fps} Hz",
            args.file.display(),
            source.duration_ns() as f64 / 1e9
        );
    }
    let registry = fapstream::link::registry();
    let pipeline = Pipeline::start(Box::new(source), &registry, &args.to, &cfg)?;
    report_thread_setup(&pipeline);
    let status = run_until_done(pipeline, || None);
    print_summary(&status, args.clock.json)
}
