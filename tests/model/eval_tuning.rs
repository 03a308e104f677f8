//! Sensitivity of the improved new-person estimator to its hyper-parameters, on the built-in
//! face and (when ../shared is present) an SFM dataset. A measurement, not a check: it runs
//! only with FAPSTREAM_TUNE=1 (release recommended) and prints one line per setting.

use std::path::Path;

use crate::eval_common;

use faer::Mat;
use fapstream::face::Dataset;
use fapstream::face::builtin::{BuiltinOptions, dataset};
use fapstream::face::import::{FromModelOptions, ModelKind, build_dataset};
use fapstream::fap::FapuLengths;
use fapstream::model::angles_of;
use fapstream::model::eval::NewPersonSplit;
use fapstream::model::eval::vrmse;
use fapstream::model::{FaceModel, FitConfig, NewPersonOptions, PersonStyle};
use fapstream::model::{ImprovedOptions, StylePrior, fit_corrected};

fn grid() -> Vec<ImprovedOptions> {
    let mut v = Vec::new();
    for &style_ridge in &[0.0, 0.03, 0.1, 0.3, 1.0] {
        for &correction in &[0.01, 0.03, 0.1, 0.3, 1.0] {
            for &(unobserved, mirror) in &[
                (0.0, 0.0),
                (10.0, 0.0),
                (0.0, 1.0),
                (10.0, 1.0),
                (0.0, 10.0),
            ] {
                v.push(ImprovedOptions {
                    style_ridge,
                    correction,
                    unobserved,
                    mirror,
                    cv_folds: 0,
                });
            }
        }
    }
    v
}

fn tune(name: &str, data: &Dataset) {
    let cfg = FitConfig::default();
    let opts = grid();
    let splits = [NewPersonSplit::EvenOdd, NewPersonSplit::Half];
    // [split][option] -> sum of per-(fold, expression) vRMSE; plus paper and mean.
    let mut sums = vec![vec![0.0; opts.len() + 2]; 2];
    let mut groups = 0usize;
    for person in data.people() {
        let rest = data.without_person(&person);
        let fold = FaceModel::fit(&rest, &cfg).unwrap();
        let d = 3 * data.n_vertices();
        let mut neutral = vec![0.0; d];
        for e in fold.expressions() {
            let s = data.sequence(&person, e).unwrap();
            for (a, b) in neutral.iter_mut().zip(s.frames.neutral()) {
                *a += b / fold.expressions().len() as f64;
            }
        }
        for (e, expr) in fold.expressions().iter().enumerate() {
            let seq = data.sequence(&person, expr).unwrap().frames.frames();
            let th = angles_of(cfg.embedding, seq);
            let prior = StylePrior::from_motion_basis(fold.motion_basis(e));
            groups += 1;
            for (si, split) in splits.iter().enumerate() {
                let n = seq.len();
                let obs: Vec<usize> = (0..n).filter(|&t| split.observed(t, n)).collect();
                let tgt: Vec<usize> = (0..n).filter(|&t| !split.observed(t, n)).collect();
                let truth: Vec<&[f64]> = tgt.iter().map(|&t| seq[t].as_slice()).collect();
                let observed: Vec<(f64, &[f64])> =
                    obs.iter().map(|&t| (th[t], seq[t].as_slice())).collect();
                let paper = fold
                    .fit_new_person(e, &observed, &neutral, &NewPersonOptions::default())
                    .unwrap();
                let mean = PersonStyle {
                    neutral: neutral.clone(),
                    motion: fold.motion_basis(e).mean.clone(),
                };
                for (k, ps) in [paper, mean].iter().enumerate() {
                    let pred: Vec<Vec<f64>> = tgt
                        .iter()
                        .map(|&t| fold.synthesize_person(e, ps, th[t], 1.0))
                        .collect();
                    let pr: Vec<&[f64]> = pred.iter().map(|p| p.as_slice()).collect();
                    sums[si][opts.len() + k] += vrmse(&pr, &truth);
                }
                let motion = Mat::from_fn(obs.len(), d, |i, j| seq[obs[i]][j] - neutral[j]);
                let obs_th: Vec<f64> = obs.iter().map(|&t| th[t]).collect();
                for (k, o) in opts.iter().enumerate() {
                    let c = fit_corrected(fold.grbf(), &prior, &obs_th, motion.as_ref(), 0.0, o)
                        .unwrap();
                    let pred: Vec<Vec<f64>> = tgt
                        .iter()
                        .map(|&t| c.frame(fold.grbf(), &neutral, th[t]))
                        .collect();
                    let pr: Vec<&[f64]> = pred.iter().map(|p| p.as_slice()).collect();
                    sums[si][k] += vrmse(&pr, &truth);
                }
            }
        }
    }
    let g = groups as f64;
    println!(
        "{name}: paper c1 {:.4} c2 {:.4}; mean c1 {:.4} c2 {:.4}",
        sums[0][opts.len()] / g,
        sums[1][opts.len()] / g,
        sums[0][opts.len() + 1] / g,
        sums[1][opts.len() + 1] / g
    );
    for (k, o) in opts.iter().enumerate() {
        println!(
            "{name}: mu {:<5} kappa {:<5} unobs {:<4} mirror {:<4} -> c1 {:.4} c2 {:.4}",
            o.style_ridge,
            o.correction,
            o.unobserved,
            o.mirror,
            sums[0][k] / g,
            sums[1][k] / g
        );
    }
}

#[test]
fn tune_improved() {
    if std::env::var("FAPSTREAM_TUNE").is_err() {
        eprintln!("SKIPPED: set FAPSTREAM_TUNE=1 to run the hyper-parameter sweep");
        return;
    }
    // FAPSTREAM_TUNE_STEP=k keeps every k-th vertex (for quick sweeps in debug builds).
    let step: usize = std::env::var("FAPSTREAM_TUNE_STEP")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let b = eval_common::subsample(&dataset(&BuiltinOptions::default()), step);
    println!(
        "builtin: {} people, {} expressions, {} vertices",
        b.people().len(),
        b.expressions().len(),
        b.n_vertices()
    );
    tune("builtin", &b);
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/faces/sfm");
    if !Path::new(dir).exists() {
        eprintln!("SKIPPED: ../shared/data/faces/sfm not found");
        return;
    }
    let opts = FromModelOptions {
        people: 6,
        frames: 40,
        expressions: Some(
            ["happiness", "surprise", "anger"]
                .map(String::from)
                .to_vec(),
        ),
        ..FromModelOptions::default()
    };
    let sfm = eval_common::subsample(
        &build_dataset(ModelKind::Sfm, Path::new(dir), &FapuLengths, &opts).unwrap(),
        step,
    );
    println!(
        "sfm: {} people, {:?}, {} vertices",
        sfm.people().len(),
        sfm.expressions(),
        sfm.n_vertices()
    );
    tune("sfm", &sfm);
}
