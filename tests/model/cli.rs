//! `fapstream train` and `fapstream synth` end to end on a small dataset directory.

use crate::cli_support::{fapstream, fapstream_ok, stderr};
use crate::model_support::{Synth, dataset};
use fapstream::face::Dataset;
use fapstream::model::{FaceModel, Style};

#[test]
fn train_then_synth() {
    let dir = tempfile::tempdir().unwrap();
    let data_dir = dir.path().join("data");
    let s = Synth::default();
    dataset(&s).save(&data_dir).expect("save dataset");
    let model_path = dir.path().join("face.model");
    fapstream_ok(&[
        "train",
        "--data",
        data_dir.to_str().unwrap(),
        "--out",
        model_path.to_str().unwrap(),
        "--centres",
        "8",
        "--side",
        "exact",
    ]);
    let model = FaceModel::load(&model_path).expect("model file");
    assert_eq!(model.config().centres, 8);
    assert_eq!(model.people().len(), s.people);

    let synth_dir = dir.path().join("synth");
    fapstream_ok(&[
        "synth",
        "--model",
        model_path.to_str().unwrap(),
        "--expression",
        "e1",
        "--geometry",
        "p0=0.5,p1=0.5",
        "--motion",
        "p2=0.7,p3=0.3",
        "--gamma",
        "1.3",
        "--tau",
        "1.25",
        "--frames",
        "16",
        "--out",
        synth_dir.to_str().unwrap(),
    ]);
    let back = Dataset::load(&synth_dir).expect("synth output");
    assert_eq!(back.sequences.len(), 1);
    let seq = &back.sequences[0];
    assert_eq!(seq.expression, "e1");
    assert_eq!(seq.frames.n_frames(), 16);
    let style = Style::from_weights(
        &model,
        Some(&[("p0".into(), 0.5), ("p1".into(), 0.5)]),
        Some(&[("p2".into(), 0.7), ("p3".into(), 0.3)]),
        1.3,
        1.25,
    )
    .unwrap();
    let want = model.synthesize(1, &style, std::f64::consts::TAU * 5.0 / 16.0);
    let got = seq.frames.frame(5);
    let err = want
        .iter()
        .zip(got)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-3, "frame 5 differs by {err} mm");

    // Errors are reported, not panics.
    let bad = fapstream(&[
        "synth",
        "--model",
        model_path.to_str().unwrap(),
        "--expression",
        "nope",
        "--out",
        synth_dir.to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("nope"));
    std::fs::write(dir.path().join("junk.model"), b"not a model").unwrap();
    let junk = fapstream(&[
        "synth",
        "--model",
        dir.path().join("junk.model").to_str().unwrap(),
        "--out",
        synth_dir.to_str().unwrap(),
    ]);
    assert!(stderr(&junk).contains("not a fapstream model"));
}

#[test]
fn thread_count_gives_the_same_model_file() {
    let dir = tempfile::tempdir().unwrap();
    let data_dir = dir.path().join("data");
    // Enough coordinates for several blocks of the fitting pass.
    let s = Synth {
        vertices: 800,
        ..Synth::default()
    };
    dataset(&s).save(&data_dir).expect("save dataset");
    let train = |threads: &str| {
        let out = dir.path().join(format!("t{threads}.model"));
        let run = fapstream(&[
            "train",
            "--data",
            data_dir.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            threads,
        ]);
        (run, out)
    };
    let (run1, one) = train("1");
    let (run2, two) = train("2");
    assert!(run1.status.success(), "{}", stderr(&run1));
    assert!(run2.status.success(), "{}", stderr(&run2));
    assert_eq!(std::fs::read(one).unwrap(), std::fs::read(two).unwrap());

    let (zero, _) = train("0");
    assert!(!zero.status.success());
    assert!(stderr(&zero).contains("--threads"), "{}", stderr(&zero));
}
