//! The evaluation report: the JSON object of `fapstream eval --json` and the readable table.

use std::fmt::Write as _;

use serde::Serialize;

use super::metrics::{ErrorAccumulator, Summary};
use super::protocols::{EvalErrors, EvalOptions, NewPersonErrors};
use super::regions::RegionMap;
use crate::face::Dataset;

/// The whole report. Field order is the JSON key order; every figure is in mm.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    /// (a) NL model fitted on all frames, reconstructing all frames.
    pub train_vrmse_mm: f64,
    /// (b) frames with t mod 4 == 2 left out of the fit, predicted at their theta.
    pub heldout_vrmse_mm: f64,
    /// (c1) leave one person out, style from the even frames, odd frames predicted (paper's
    /// least squares): the mean over the P folds of each fold's vRMSE (the squared errors of
    /// all its expressions pooled), as method note §6 reports it. Null with fewer than 2
    /// people.
    pub new_person_even_odd_vrmse_mm: Option<f64>,
    /// (c2) leave one person out, style from t < T/2, the rest predicted (paper's least
    /// squares); mean over folds as for (c1). Null with fewer than 2 people.
    pub new_person_half_vrmse_mm: Option<f64>,
    /// (c1) the mean over (fold, expression) pairs of each pair's vRMSE instead.
    pub new_person_even_odd_per_expression_vrmse_mm: Option<f64>,
    /// (c2) the mean over (fold, expression) pairs of each pair's vRMSE instead.
    pub new_person_half_per_expression_vrmse_mm: Option<f64>,
    /// Baselines of every protocol.
    pub baselines: Baselines,
    /// The improved new-person estimator on (c1) and (c2).
    pub improved: Improved,
    /// Model settings and dataset size.
    pub config: ConfigReport,
    /// Per protocol and method: the distribution of per-vertex errors, overall and per
    /// region, in table order.
    pub details: Vec<Detail>,
}

/// Baseline figures.
#[derive(Clone, Debug, Serialize)]
pub struct Baselines {
    /// PCA of all frames with K = J_g + E J (N_c + 3) - 1 (capped at frames - 1).
    pub pca_matched_train_vrmse_mm: f64,
    /// That K.
    pub pca_matched_k: usize,
    /// PCA with a small K (12 by default).
    pub pca_small_train_vrmse_mm: f64,
    /// That K.
    pub pca_small_k: usize,
    /// Held-out frames predicted as the mean of their two neighbours.
    pub neighbour_interp_heldout_vrmse_mm: f64,
    /// (c1) with the mean training style.
    pub mean_style_even_odd_vrmse_mm: Option<f64>,
    /// (c2) with the mean training style.
    pub mean_style_half_vrmse_mm: Option<f64>,
    /// (c1) with a GRBF fitted to the person's observed frames alone.
    pub person_grbf_even_odd_vrmse_mm: Option<f64>,
    /// (c2) with a GRBF fitted to the person's observed frames alone.
    pub person_grbf_half_vrmse_mm: Option<f64>,
}

/// Improved-estimator figures and its settings.
#[derive(Clone, Debug, Serialize)]
pub struct Improved {
    /// (c1), mean over folds of each fold's vRMSE.
    pub new_person_even_odd_vrmse_mm: Option<f64>,
    /// (c2), mean over folds of each fold's vRMSE.
    pub new_person_half_vrmse_mm: Option<f64>,
    /// (c1), mean over (fold, expression) pairs.
    pub new_person_even_odd_per_expression_vrmse_mm: Option<f64>,
    /// (c2), mean over (fold, expression) pairs.
    pub new_person_half_per_expression_vrmse_mm: Option<f64>,
    /// Ridge of the style toward the mean style (relative); used as given only when
    /// `cv_folds` < 2.
    pub style_ridge: f64,
    /// Blocks of the internal cross-validation choosing the style ridge per fit (0: off).
    pub cv_folds: usize,
    /// Ridge of the correction over the circle (relative).
    pub correction: f64,
    /// Extra ridge of the correction where nothing was observed (relative).
    pub unobserved: f64,
    /// Penalty on the time-antisymmetric part of the correction (relative).
    pub mirror: f64,
}

/// Settings and sizes.
#[derive(Clone, Debug, Serialize)]
pub struct ConfigReport {
    /// GRBF centres N_c.
    pub centres: usize,
    /// Kernel: "tps" or "gauss".
    pub kernel: String,
    /// Regularisation lambda.
    pub lambda: f64,
    /// Side conditions: "soft" or "exact".
    pub side: String,
    /// Embedding: "uniform", "arclength" or "peak".
    pub embedding: String,
    /// Number of people P.
    pub people: usize,
    /// Number of expressions E.
    pub expressions: usize,
    /// Vertices per frame N.
    pub vertices: usize,
    /// Frames in the dataset (all sequences).
    pub frames: usize,
    /// Shortest and longest sequence, in frames.
    pub sequence_frames: [usize; 2],
    /// Length-3N vectors the NL model stores: J_g + E J (N_c + 3).
    pub basis_vectors: usize,
    /// Vertices in each region (mouth, eyes, brows, rest).
    pub region_vertices: RegionCounts,
}

/// Vertex counts per region.
#[derive(Clone, Debug, Serialize)]
pub struct RegionCounts {
    /// Mouth.
    pub mouth: usize,
    /// Eyes.
    pub eyes: usize,
    /// Brows.
    pub brows: usize,
    /// Everything else.
    pub rest: usize,
}

/// One row of the table: a protocol and method.
#[derive(Clone, Debug, Serialize)]
pub struct Detail {
    /// Protocol: "train", "heldout", "even_odd" or "half".
    pub protocol: String,
    /// Method, e.g. "nl", "pca_matched", "paper", "improved".
    pub method: String,
    /// The headline figure: pooled vRMSE for (a)/(b), mean over folds of each fold's
    /// vRMSE for (c).
    pub vrmse_mm: f64,
    /// For (c): the mean over (fold, expression) pairs of each pair's vRMSE; null for
    /// (a)/(b).
    pub per_expression_vrmse_mm: Option<f64>,
    /// Pooled distribution of per-vertex errors.
    pub all: Summary,
    /// Per region: mouth, eyes, brows, rest.
    pub regions: RegionSummaries,
}

/// Summaries per region.
#[derive(Clone, Debug, Serialize)]
pub struct RegionSummaries {
    /// Mouth.
    pub mouth: Summary,
    /// Eyes.
    pub eyes: Summary,
    /// Brows.
    pub brows: Summary,
    /// Everything else.
    pub rest: Summary,
}

fn detail(protocol: &str, method: &str, acc: &ErrorAccumulator, fold_mean: bool) -> Detail {
    let all = acc.summary();
    let r = acc.region_summaries();
    let vrmse_mm = if fold_mean {
        acc.mean_group_vrmse().unwrap_or(all.vrmse)
    } else {
        all.vrmse
    };
    Detail {
        protocol: protocol.into(),
        method: method.into(),
        vrmse_mm,
        per_expression_vrmse_mm: if fold_mean {
            acc.mean_part_vrmse()
        } else {
            None
        },
        all,
        regions: RegionSummaries {
            mouth: r[0].1.clone(),
            eyes: r[1].1.clone(),
            brows: r[2].1.clone(),
            rest: r[3].1.clone(),
        },
    }
}

impl EvalReport {
    /// Builds the report from the protocols' errors.
    pub fn new(
        data: &Dataset,
        opts: &EvalOptions,
        regions: &RegionMap,
        errors: &EvalErrors,
    ) -> Self {
        let lens: Vec<usize> = data.sequences.iter().map(|s| s.frames.n_frames()).collect();
        let counts = regions.counts();
        let fold = |n: &Option<NewPersonErrors>, f: fn(&NewPersonErrors) -> &ErrorAccumulator| {
            n.as_ref().and_then(|n| f(n).mean_group_vrmse())
        };
        let pair = |n: &Option<NewPersonErrors>, f: fn(&NewPersonErrors) -> &ErrorAccumulator| {
            n.as_ref().and_then(|n| f(n).mean_part_vrmse())
        };
        let mut details = vec![
            detail("train", "nl", &errors.train, false),
            detail("train", "pca_matched", &errors.pca_matched, false),
            detail("train", "pca_small", &errors.pca_small, false),
            detail("heldout", "nl", &errors.heldout, false),
            detail("heldout", "neighbour_interp", &errors.neighbour, false),
        ];
        for (name, np) in [("even_odd", &errors.even_odd), ("half", &errors.half)] {
            if let Some(np) = np {
                details.push(detail(name, "paper", &np.paper, true));
                details.push(detail(name, "mean_style", &np.mean_style, true));
                details.push(detail(name, "person_grbf", &np.person_grbf, true));
                details.push(detail(name, "improved", &np.improved, true));
            }
        }
        EvalReport {
            train_vrmse_mm: errors.train.summary().vrmse,
            heldout_vrmse_mm: errors.heldout.summary().vrmse,
            new_person_even_odd_vrmse_mm: fold(&errors.even_odd, |n| &n.paper),
            new_person_half_vrmse_mm: fold(&errors.half, |n| &n.paper),
            new_person_even_odd_per_expression_vrmse_mm: pair(&errors.even_odd, |n| &n.paper),
            new_person_half_per_expression_vrmse_mm: pair(&errors.half, |n| &n.paper),
            baselines: Baselines {
                pca_matched_train_vrmse_mm: errors.pca_matched.summary().vrmse,
                pca_matched_k: errors.pca_matched_k,
                pca_small_train_vrmse_mm: errors.pca_small.summary().vrmse,
                pca_small_k: errors.pca_small_k,
                neighbour_interp_heldout_vrmse_mm: errors.neighbour.summary().vrmse,
                mean_style_even_odd_vrmse_mm: fold(&errors.even_odd, |n| &n.mean_style),
                mean_style_half_vrmse_mm: fold(&errors.half, |n| &n.mean_style),
                person_grbf_even_odd_vrmse_mm: fold(&errors.even_odd, |n| &n.person_grbf),
                person_grbf_half_vrmse_mm: fold(&errors.half, |n| &n.person_grbf),
            },
            improved: Improved {
                new_person_even_odd_vrmse_mm: fold(&errors.even_odd, |n| &n.improved),
                new_person_half_vrmse_mm: fold(&errors.half, |n| &n.improved),
                new_person_even_odd_per_expression_vrmse_mm: pair(&errors.even_odd, |n| {
                    &n.improved
                }),
                new_person_half_per_expression_vrmse_mm: pair(&errors.half, |n| &n.improved),
                style_ridge: opts.improved.style_ridge,
                cv_folds: opts.improved.cv_folds,
                correction: opts.improved.correction,
                unobserved: opts.improved.unobserved,
                mirror: opts.improved.mirror,
            },
            config: ConfigReport {
                centres: opts.fit.centres,
                kernel: opts.fit.kernel.as_str().into(),
                lambda: opts.fit.lambda,
                side: opts.fit.side.as_str().into(),
                embedding: opts.fit.embedding.as_str().into(),
                people: data.people().len(),
                expressions: data.expressions().len(),
                vertices: data.n_vertices(),
                frames: lens.iter().sum(),
                sequence_frames: [
                    lens.iter().copied().min().unwrap_or(0),
                    lens.iter().copied().max().unwrap_or(0),
                ],
                basis_vectors: errors.basis_count,
                region_vertices: RegionCounts {
                    mouth: counts[0],
                    eyes: counts[1],
                    brows: counts[2],
                    rest: counts[3],
                },
            },
            details,
        }
    }

    /// The report as one pretty-printed JSON object.
    pub fn to_json(&self) -> String {
        // Serialising plain structs of numbers and strings cannot fail; NaN becomes null.
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }

    /// A readable table: one row per protocol and method.
    pub fn to_table(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "dataset: {} people x {} expressions, {} vertices, {} frames; model: {} centres, {}, lambda {}, {} side conditions, {} embedding",
            c.people,
            c.expressions,
            c.vertices,
            c.frames,
            c.centres,
            c.kernel,
            c.lambda,
            c.side,
            c.embedding
        );
        let _ = writeln!(
            s,
            "regions (vertices): mouth {}, eyes {}, brows {}, rest {}; errors in mm; vRMSE of (c) = mean over folds of each fold's vRMSE (all its expressions pooled)",
            c.region_vertices.mouth,
            c.region_vertices.eyes,
            c.region_vertices.brows,
            c.region_vertices.rest
        );
        let _ = writeln!(
            s,
            "{:<9} {:<17} {:>8} {:>7} {:>7} {:>7} {:>7} | {:>6} {:>6} {:>6} {:>6}",
            "protocol",
            "method",
            "vRMSE",
            "mean",
            "median",
            "p95",
            "max",
            "mouth",
            "eyes",
            "brows",
            "rest"
        );
        let _ = writeln!(s, "{}", "-".repeat(104));
        for d in &self.details {
            let r = &d.regions;
            let _ = writeln!(
                s,
                "{:<9} {:<17} {:>8.4} {:>7.4} {:>7.4} {:>7.4} {:>7.3} | {:>6.3} {:>6.3} {:>6.3} {:>6.3}",
                d.protocol,
                d.method,
                d.vrmse_mm,
                d.all.mean,
                d.all.median,
                d.all.p95,
                d.all.max,
                r.mouth.vrmse,
                r.eyes.vrmse,
                r.brows.vrmse,
                r.rest.vrmse
            );
        }
        let _ = writeln!(
            s,
            "region columns: vRMSE per region. pca_matched K = {}, pca_small K = {}",
            self.baselines.pca_matched_k, self.baselines.pca_small_k
        );
        s
    }
}
