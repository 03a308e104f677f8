//! The new-person figures of `eval` are method note §6's: the mean over the P folds of each
//! fold's vRMSE, the squared errors of all the fold's expressions pooled before the root.
//! Checked against a direct computation of the paper's estimator on every fold.

use fapstream::model::eval::{self, EvalOptions, NewPersonSplit};
use fapstream::model::{FaceModel, FitConfig, NewPersonOptions, angles_of};

use crate::eval_common::small_builtin;

/// (mean over folds of the pooled fold vRMSE, mean over (fold, expression) pairs).
fn direct(data: &fapstream::face::Dataset, split: NewPersonSplit) -> (f64, f64) {
    let cfg = FitConfig::default();
    let (mut folds, mut pairs) = (Vec::new(), Vec::new());
    for person in data.people() {
        let fold = FaceModel::fit(&data.without_person(&person), &cfg).unwrap();
        let exprs = fold.expressions();
        let mut neutral = vec![0.0; 3 * data.n_vertices()];
        for e in exprs {
            let first = data.sequence(&person, e).unwrap().frames.neutral();
            for (a, b) in neutral.iter_mut().zip(first) {
                *a += b;
            }
        }
        neutral.iter_mut().for_each(|a| *a /= exprs.len() as f64);
        let (mut sum, mut count) = (0.0, 0usize);
        for (e, expr) in exprs.iter().enumerate() {
            let seq = data.sequence(&person, expr).unwrap().frames.frames();
            let th = angles_of(cfg.embedding, seq);
            let n = seq.len();
            let observed: Vec<(f64, &[f64])> = (0..n)
                .filter(|&t| split.observed(t, n))
                .map(|t| (th[t], seq[t].as_slice()))
                .collect();
            let style = fold
                .fit_new_person(e, &observed, &neutral, &NewPersonOptions::default())
                .unwrap();
            let (mut s, mut c) = (0.0, 0usize);
            for t in (0..n).filter(|&t| !split.observed(t, n)) {
                let pred = fold.synthesize_person(e, &style, th[t], 1.0);
                for (p, q) in pred.chunks_exact(3).zip(seq[t].chunks_exact(3)) {
                    s += (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    c += 1;
                }
            }
            pairs.push((s / c as f64).sqrt());
            sum += s;
            count += c;
        }
        folds.push((sum / count as f64).sqrt());
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    (mean(&folds), mean(&pairs))
}

#[test]
fn new_person_figures_are_means_over_folds() {
    let data = small_builtin(3, 2, 12, 16);
    let report = eval::run(&data, &EvalOptions::default(), &mut |_, _, _| {}).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-12);
    for (split, got, got_pairs) in [
        (
            NewPersonSplit::EvenOdd,
            report.new_person_even_odd_vrmse_mm,
            report.new_person_even_odd_per_expression_vrmse_mm,
        ),
        (
            NewPersonSplit::Half,
            report.new_person_half_vrmse_mm,
            report.new_person_half_per_expression_vrmse_mm,
        ),
    ] {
        let (folds, pairs) = direct(&data, split);
        // The two averages differ on this data, so the check can tell them apart.
        assert!(!close(folds, pairs), "{split:?}: {folds} vs {pairs}");
        let (got, got_pairs) = (got.unwrap(), got_pairs.unwrap());
        assert!(
            close(got, folds),
            "{split:?}: reported {got}, mean over folds {folds}"
        );
        assert!(
            close(got_pairs, pairs),
            "{split:?}: reported per expression {got_pairs}, direct {pairs}"
        );
    }
}
