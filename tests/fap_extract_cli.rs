//! `fapstream fap extract` -> `.fap` -> `fapstream fap apply`, through files.

use std::path::Path;
use std::process::Command;

use fapstream::face::Dataset;
use fapstream::fap::text::read_fap_file;

fn fapstream(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(args)
        .output()
        .expect("run fapstream");
    assert!(
        out.status.success(),
        "fapstream {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 temp path")
}

#[test]
fn dataset_frames_to_fap_and_back() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let fap = dir.path().join("smile.fap");
    let applied = dir.path().join("applied");
    // A small built-in dataset: its smile sequence becomes FAPs, which then drive the same face.
    fapstream(&["dataset", "builtin", "--people", "1", "--out", p(&data)]);
    let src = Dataset::load(&data).unwrap();
    let seq = &src.sequences[0];
    let expression = seq.expression.clone();
    fapstream(&[
        "fap", "extract", "--data", p(&data), "--expression", &expression, "--out", p(&fap),
    ]);
    let read = read_fap_file(&fap).unwrap();
    assert!(read.warnings.is_empty(), "{:?}", read.warnings);
    assert_eq!(read.file.frames.len(), seq.frames.n_frames());
    assert_eq!(read.file.header.fps, src.fps);
    let peak = read
        .file
        .values()
        .map(|v| v.mask.iter().filter(|&n| n > 2).map(|n| v.values[n - 1].abs()).sum::<i32>())
        .max()
        .unwrap();
    assert!(peak > 100, "the expression should move the feature points (sum |FAP| = {peak})");

    fapstream(&["fap", "apply", p(&fap), "--out", p(&applied), "--data", p(&data)]);
    let back = Dataset::load(&applied).unwrap();
    let bseq = &back.sequences[0].frames;
    assert_eq!(bseq.n_frames(), seq.frames.n_frames());
    assert_eq!(bseq.n_vertices(), seq.frames.n_vertices());
    // At the feature points the re-synthesis follows the capture (loosely: f32 files and
    // undriven components).
    let mut worst = 0.0f64;
    for t in 0..bseq.n_frames() {
        for (_, fv) in src.features.iter() {
            let a = seq.frames.vertex(t, fv.vertex);
            let b = bseq.vertex(t, fv.vertex);
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            worst = worst.max(d);
        }
    }
    assert!(worst < 6.0, "feature point off by {worst} mm after the round trip");
}

#[test]
fn model_extract_then_apply_with_png() {
    let dir = tempfile::tempdir().unwrap();
    let fap = dir.path().join("surprise.fap");
    let out = dir.path().join("applied");
    let run = fapstream(&[
        "fap", "extract", "--expression", "surprise", "--fps", "10", "--frames", "8", "--out",
        p(&fap),
    ]);
    assert!(String::from_utf8_lossy(&run.stderr).contains("training"));
    let read = read_fap_file(&fap).unwrap();
    assert_eq!(read.file.frames.len(), 8);
    assert_eq!(read.file.header.fps, 10.0);
    fapstream(&["fap", "apply", p(&fap), "--out", p(&out), "--png"]);
    let back = Dataset::load(&out).unwrap();
    assert_eq!(back.sequences[0].frames.n_frames(), 8);
    assert!(out.join("png").join("frame_00000.png").is_file());
    assert!(out.join("png").join("frame_00007.png").is_file());
}
