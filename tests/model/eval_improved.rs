//! The improved new-person estimator beats the paper's least squares and the mean style on
//! both new-person protocols: on a reduced built-in face, and on an SFM dataset when
//! ../shared is present.

use crate::eval_common;

use std::path::Path;

use fapstream::face::Dataset;
use fapstream::face::import::{FromModelOptions, ModelKind, build_dataset};
use fapstream::fap::FapuLengths;
use fapstream::model::eval::{self, EvalOptions, EvalReport};

fn check(name: &str, r: &EvalReport) {
    let get = |x: Option<f64>, what: &str| x.unwrap_or_else(|| panic!("{name}: no {what}"));
    let protocols = [
        (
            "even_odd",
            r.improved.new_person_even_odd_vrmse_mm,
            r.new_person_even_odd_vrmse_mm,
            r.baselines.mean_style_even_odd_vrmse_mm,
        ),
        (
            "half",
            r.improved.new_person_half_vrmse_mm,
            r.new_person_half_vrmse_mm,
            r.baselines.mean_style_half_vrmse_mm,
        ),
    ];
    for (proto, imp, paper, mean) in protocols {
        let (imp, paper, mean) = (
            get(imp, "improved"),
            get(paper, "paper"),
            get(mean, "mean style"),
        );
        eprintln!("{name} {proto}: improved {imp:.4} paper {paper:.4} mean style {mean:.4}");
        assert!(
            imp < paper,
            "{name} {proto}: improved {imp} >= paper {paper}"
        );
        assert!(
            imp < mean,
            "{name} {proto}: improved {imp} >= mean style {mean}"
        );
    }
}

fn run(data: &Dataset) -> EvalReport {
    eval::run(data, &EvalOptions::default(), &mut |_, _, _| {}).unwrap()
}

#[test]
fn improved_beats_paper_and_mean_on_builtin() {
    // The default 8 people x 40 frames with 2 of the 4 expressions and every 16th vertex plus
    // the feature points: the default model settings and estimator. (With 5 people x 24
    // frames the half protocol is a near tie with the mean style: 0.873 vs 0.855 mm.)
    let data = eval_common::small_builtin(8, 2, 40, 16);
    check("builtin", &run(&data));
}

#[test]
fn improved_beats_paper_and_mean_on_sfm() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/faces/sfm");
    if !Path::new(dir).exists() {
        eprintln!("SKIPPED: ../shared/data/faces/sfm not found");
        return;
    }
    let opts = FromModelOptions {
        people: 5,
        frames: 24,
        expressions: Some(vec!["happiness".into(), "surprise".into()]),
        ..FromModelOptions::default()
    };
    let full = build_dataset(ModelKind::Sfm, Path::new(dir), &FapuLengths, &opts).unwrap();
    let data = eval_common::subsample(&full, 8);
    check("sfm", &run(&data));
}
