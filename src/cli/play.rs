//! `fapstream play FILE.fap|FILE.fba --to ADDR ...`: relays a recorded FAP file to sinks at
//! its own frame rate (or `--fps`, resampling), with the status line and summary of
//! `stream`.

use std::path::PathBuf;

use anyhow::bail;
use fapstream::engine::{PackedRecording, Pipeline};

use super::destinations::Destinations;
use super::run::{
    ClockArgs, check_device_links, print_summary, report_thread_setup, run_until_done,
};

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording: a `.fap` text file or an `.fba` bitstream.
    pub file: PathBuf,
    /// A sink address (repeatable), as for `stream`.
    #[arg(long = "to", required = true)]
    pub to: Vec<String>,
    /// Clock rate, a whole number of frames per second 1..=10000; default: the file's own
    /// frame rate.
    #[arg(long, value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: Option<super::args::Fps>,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
    /// The live view in the browser (`--view ADDR`).
    #[command(flatten)]
    pub view: super::view_args::ViewArgs,
}

/// The frames of a `.fap` or `.fba` file (full state per frame) at the file's frame rate,
/// delta-encoded in memory ([`PackedRecording`]): the library's reader
/// ([`fapstream::source::file::read_recording`]), its note (warnings, a stream cut short)
/// printed.
pub fn read_recording(path: &std::path::Path) -> anyhow::Result<PackedRecording> {
    let is_fba = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("fba"));
    let recording = fapstream::source::file::read_recording(path, is_fba)?;
    if let Some(note) = &recording.note {
        eprintln!("{}: {note}", path.display());
    }
    Ok(recording.frames)
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let plan = super::destinations::check(&args.to)?;
    let source = read_recording(&args.file)?;
    if source.is_empty() {
        bail!("{}: no frames to play", args.file.display());
    }
    let file_fps = source.fps();
    let fps = args.fps.map_or(file_fps, super::args::Fps::hz);
    let n = source.len();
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
    let mut to = Destinations::open(plan, &args.view, None)?;
    let heads = to.attach_heads()?;
    let pipeline = Pipeline::start(Box::new(source), &to.registry, &to.addresses, &cfg)?;
    report_thread_setup(&pipeline);
    to.view.show(&pipeline, None);
    let status = run_until_done(pipeline, || None);
    heads.finish();
    print_summary(&status, args.clock.json)?;
    check_device_links(&status, args.clock.one_way)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fapstream::fap::FapValues;
    use fapstream::fap::text::read_fap_file;

    /// Every sample `.fap` file: the packed recording gives back exactly `FapFile::held`'s
    /// frames (all fields, bit for bit), at the file's rate.
    #[test]
    fn packed_frames_equal_the_held_frames_of_real_files() {
        let dir =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/fap-samples");
        let Ok(entries) = std::fs::read_dir(&dir) else {
            println!("SKIPPED: {} not found", dir.display());
            return;
        };
        let mut files = 0;
        for entry in entries {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "fap") {
                continue;
            }
            let want = read_fap_file(&path).unwrap();
            let mut got = read_recording(&path).unwrap();
            let held = want.file.held();
            assert_eq!(got.len(), held.len(), "{}", path.display());
            assert_eq!(got.fps(), want.file.header.fps);
            let mut out = FapValues::default();
            for (i, w) in held.iter().enumerate() {
                assert!(got.get(i, &mut out));
                assert_eq!(&out, w, "{} frame {i}", path.display());
            }
            files += 1;
        }
        assert!(files >= 3, "{files} sample files in {}", dir.display());
    }
}
