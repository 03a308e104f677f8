//! `fapstream fap extract` -> `.fap` -> `fapstream fap apply`, through files.

use std::path::Path;

use crate::cli_support::fapstream_ok;
use fapstream::face::Dataset;
use fapstream::fap::text::read_fap_file;

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 temp path")
}

#[test]
fn dataset_frames_to_fap_and_back() {
    let dir = tempfile::tempdir().unwrap();
    let [data, fap, applied] = ["data", "smile.fap", "applied"].map(|n| dir.path().join(n));
    // A small built-in dataset: its smile sequence becomes FAPs, which then drive the same face.
    fapstream_ok(&["dataset", "builtin", "--people", "1", "--out", p(&data)]);
    let src = Dataset::load(&data).unwrap();
    let seq = &src.sequences[0];
    let expression = seq.expression.clone();
    fapstream_ok(&[
        "fap",
        "extract",
        "--data",
        p(&data),
        "--expression",
        &expression,
        "--out",
        p(&fap),
    ]);
    let read = read_fap_file(&fap).unwrap();
    assert!(read.warnings.is_empty(), "{:?}", read.warnings);
    assert_eq!(read.file.frames.len(), seq.frames.n_frames());
    assert_eq!(read.file.header.fps, src.fps);
    let peak = read
        .file
        .values()
        .map(|v| {
            v.mask
                .iter()
                .filter(|&n| n > 2)
                .map(|n| v.values[n - 1].abs())
                .sum::<i32>()
        })
        .max()
        .unwrap();
    assert!(
        peak > 100,
        "the expression should move the feature points (sum |FAP| = {peak})"
    );

    fapstream_ok(&[
        "fap",
        "apply",
        p(&fap),
        "--out",
        p(&applied),
        "--data",
        p(&data),
    ]);
    let back = Dataset::load(&applied).unwrap();
    let bseq = &back.sequences[0].frames;
    assert_eq!(bseq.n_frames(), seq.frames.n_frames());
    assert_eq!(bseq.n_vertices(), seq.frames.n_vertices());
    // At the feature points, every component a FAP drives is re-synthesised within half a
    // FAPU step (plus the f32 storage of the files); a unidirectional FAP clamped at 0 is
    // skipped.
    let fapu = fapstream::fap::Fapu::from_neutral(seq.frames.neutral(), &src.features).unwrap();
    let mut checked = 0;
    for t in 0..bseq.n_frames() {
        let v = &read.file.frames[t].values;
        for info in fapstream::fap::FAPS.iter() {
            let n = usize::from(info.number);
            if info.motion != fapstream::fap::MotionKind::Translation || (27..=30).contains(&n) {
                continue;
            }
            let (Some(x), Some(vx)) = (
                v.get(n),
                info.feature_point.and_then(|p| src.features.vertex(p)),
            ) else {
                continue;
            };
            if !info.bidirectional && x == 0 {
                continue;
            }
            let k = info.axis.index();
            let (a, b) = (seq.frames.vertex(t, vx)[k], bseq.vertex(t, vx)[k]);
            let tol = 0.5 * fapu.unit(info.unit) + 0.01;
            assert!(
                (a - b).abs() <= tol,
                "frame {t} FAP {n}: {a} vs {b} (tolerance {tol})"
            );
            checked += 1;
        }
    }
    assert!(checked > 40 * bseq.n_frames());
}

#[test]
fn model_extract_then_apply_with_png() {
    use fapstream::face::builtin::{BuiltinOptions, try_dataset};
    use fapstream::model::{FaceModel, FitConfig};
    let dir = tempfile::tempdir().unwrap();
    let [model_path, fap, out] =
        ["small.model", "surprise.fap", "applied"].map(|n| dir.path().join(n));
    // A small model (2 people, one expression) keeps the debug-build test quick.
    let data = try_dataset(&BuiltinOptions {
        people: 2,
        frames: 12,
        expressions: vec!["surprise".into()],
        ..Default::default()
    })
    .unwrap();
    FaceModel::fit(&data, &FitConfig::default())
        .unwrap()
        .save(&model_path)
        .unwrap();
    fapstream_ok(&[
        "fap",
        "extract",
        "--model",
        p(&model_path),
        "--expression",
        "surprise",
        "--tau",
        "1.2",
        "--fps",
        "10",
        "--frames",
        "8",
        "--out",
        p(&fap),
    ]);
    let read = read_fap_file(&fap).unwrap();
    assert_eq!(read.file.frames.len(), 8);
    assert_eq!(read.file.header.fps, 10.0);
    // Half-way through the cycle the jaw is open.
    let mid = &read.file.frames[4].values;
    assert!(
        mid.get(3).unwrap() > 100,
        "open_jaw at the peak: {:?}",
        mid.get(3)
    );
    fapstream_ok(&["fap", "apply", p(&fap), "--out", p(&out), "--png"]);
    let back = Dataset::load(&out).unwrap();
    assert_eq!(back.sequences[0].frames.n_frames(), 8);
    assert!(out.join("png").join("frame_00000.png").is_file());
    assert!(out.join("png").join("frame_00007.png").is_file());
}

/// `fap extract --data DATA --expression surprise --out OUT`, with `--lip-reference MODE`
/// when given.
fn surprise_args<'a>(data: &'a Path, mode: Option<&'a str>, out: &'a Path) -> Vec<&'a str> {
    let mut args = vec![
        "fap",
        "extract",
        "--data",
        p(data),
        "--expression",
        "surprise",
    ];
    if let Some(m) = mode {
        args.extend(["--lip-reference", m]);
    }
    args.extend(["--out", p(out)]);
    args
}

/// `fap extract --lip-reference`: `neutral` reads the lower lip's ride on the opening jaw
/// into the lip FAPs, `jaw` (the default) does not; frames with the jaw closed are the same
/// either way, and an unknown mode is a clear error.
#[test]
fn lip_reference_switch() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    fapstream_ok(&["dataset", "builtin", "--people", "1", "--out", p(&data)]);
    let extract = |mode: Option<&str>, out: &Path| {
        fapstream_ok(&surprise_args(&data, mode, out));
        read_fap_file(out).unwrap().file
    };
    let default = extract(None, &dir.path().join("default.fap"));
    let jaw = extract(Some("jaw"), &dir.path().join("jaw.fap"));
    let neutral = extract(Some("neutral"), &dir.path().join("neutral.fap"));
    assert_eq!(default.frames, jaw.frames, "jaw is the default");
    let (mut open_frames, mut lip_differs) = (0, 0);
    for (a, b) in jaw.values().zip(neutral.values()) {
        if a.get(3).unwrap_or(0) == 0 {
            assert_eq!(a, b, "with the jaw closed both modes read the same");
            continue;
        }
        open_frames += 1;
        assert_eq!(a.get(3), b.get(3), "open_jaw is read the same way");
        for n in (4..=68).filter(|&n| a.get(n) != b.get(n)) {
            let point = fapstream::fap::FAPS[n - 1].feature_point.unwrap();
            assert!(
                matches!(point.group, 2 | 6 | 8),
                "FAP {n} at {point} is not on the mouth, chin or jaw"
            );
        }
        // raise_b_midlip: the lower lip follows the jaw down.
        if b.get(5).unwrap_or(0) < a.get(5).unwrap_or(0) - 20 {
            lip_differs += 1;
        }
    }
    assert!(open_frames > 0, "surprise opens the jaw");
    assert!(lip_differs > 0, "no frame reads the lip's ride on the jaw");
    let bad_out = dir.path().join("bad.fap");
    let bad = crate::cli_support::fapstream(&surprise_args(&data, Some("chin"), &bad_out));
    assert!(!bad.status.success());
    let msg = crate::cli_support::stderr(&bad);
    assert!(msg.contains("expected jaw or neutral"), "{msg}");
}
