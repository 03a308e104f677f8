//! The protocols of method note §6 run on one dataset: (a) training reconstruction with PCA
//! baselines, (b) held-out frames with neighbour interpolation, (c) leave one person out
//! with style from the even frames (c1) or from the first half (c2), estimated by the paper's
//! least squares, the mean style, a person-specific GRBF and the improved estimator.

use faer::Mat;

use super::metrics::ErrorAccumulator;
use super::neighbour;
use super::pca;
use super::regions::RegionMap;
use crate::face::Dataset;
use crate::model::embedding::angles_of;
use crate::model::improved::{ImprovedOptions, StylePrior, fit_corrected};
use crate::model::new_person::{NewPersonOptions, PersonStyle};
use crate::model::synthesis::Style;
use crate::model::{FaceModel, FitConfig, Fitter, ModelError, fit_mapping};

/// What to evaluate and how.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalOptions {
    /// Model settings used by every protocol.
    pub fit: FitConfig,
    /// Hyper-parameters of the improved new-person estimator.
    pub improved: ImprovedOptions,
    /// Components of the small PCA baseline of protocol (a) (method note: 12).
    pub pca_small: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            fit: FitConfig::default(),
            improved: ImprovedOptions::default(),
            pca_small: 12,
        }
    }
}

/// The two ways of splitting a new person's sequence into observed and predicted frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NewPersonSplit {
    /// c1: observe the even frames, predict the odd ones.
    EvenOdd,
    /// c2: observe t < T/2 (neutral -> peak), predict the rest.
    Half,
}

impl NewPersonSplit {
    /// Whether frame t of T is observed.
    pub fn observed(self, t: usize, frames: usize) -> bool {
        match self {
            NewPersonSplit::EvenOdd => t.is_multiple_of(2),
            NewPersonSplit::Half => t < frames / 2,
        }
    }
}

/// The new-person estimators compared in protocol (c). Each accumulator's groups are the
/// folds (one left-out person, all expressions pooled) and its parts the (fold, expression)
/// pairs.
#[derive(Clone, Debug, Default)]
pub struct NewPersonErrors {
    /// The paper's least-squares style (method note §5).
    pub paper: ErrorAccumulator,
    /// The mean training style.
    pub mean_style: ErrorAccumulator,
    /// A GRBF fitted to the person's observed frames alone (no style space).
    pub person_grbf: ErrorAccumulator,
    /// The improved estimator ([`crate::model::fit_corrected`]).
    pub improved: ErrorAccumulator,
}

impl NewPersonErrors {
    /// The four estimators' accumulators, in field order.
    fn all_mut(&mut self) -> [&mut ErrorAccumulator; 4] {
        [
            &mut self.paper,
            &mut self.mean_style,
            &mut self.person_grbf,
            &mut self.improved,
        ]
    }
}

/// Every protocol's errors, before summarising.
#[derive(Clone, Debug, Default)]
pub struct EvalErrors {
    /// (a) the NL model on its own training frames.
    pub train: ErrorAccumulator,
    /// (a) PCA with K matched to the NL model's basis count.
    pub pca_matched: ErrorAccumulator,
    /// The matched K.
    pub pca_matched_k: usize,
    /// (a) PCA with a small K.
    pub pca_small: ErrorAccumulator,
    /// The small K used.
    pub pca_small_k: usize,
    /// (b) the NL model on held-out frames.
    pub heldout: ErrorAccumulator,
    /// (b) neighbour interpolation.
    pub neighbour: ErrorAccumulator,
    /// (c1) even frames observed, odd predicted; None with fewer than 2 people.
    pub even_odd: Option<NewPersonErrors>,
    /// (c2) first half observed, second half predicted; None with fewer than 2 people.
    pub half: Option<NewPersonErrors>,
    /// Stored basis count J_g + E J (N_c + 3) of the full model.
    pub basis_count: usize,
}

/// Number of progress steps [`evaluate`] reports for `data`.
pub fn steps(data: &Dataset) -> usize {
    let p = data.people().len();
    3 + if p >= 2 { p } else { 0 }
}

/// Runs every protocol. `progress(done, total, what)` is called after each step.
/// Long (about 115 lines): the evaluation protocols in sequence, each step a few lines sharing
/// the progress counter and one `Fitter` whose memory each fit hands to the next.
pub fn evaluate(
    data: &Dataset,
    opts: &EvalOptions,
    regions: &RegionMap,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<EvalErrors, ModelError> {
    opts.improved.validate()?;
    let total = steps(data);
    let mut done = 0;
    let mut step = |what: &str, progress: &mut dyn FnMut(usize, usize, &str)| {
        done += 1;
        progress(done, total, what);
    };
    let mut out = EvalErrors::default();
    // One fitter for every fit: each model's memory goes to the next fit once it is done.
    let mut fitter = Fitter::new();

    // (a) Training reconstruction.
    let model = fitter.fit(data, &opts.fit)?;
    let people = model.people().to_vec();
    let np = people.len();
    let mut all_frames: Vec<&[f64]> = Vec::new();
    for (p, name) in people.iter().enumerate() {
        let style = Style::person(np, p);
        for (e, expr) in model.expressions().iter().enumerate() {
            let seq = sequence(data, name, expr)?;
            let th = model.thetas(p, e);
            for (t, frame) in seq.iter().enumerate() {
                let pred = model.synthesize(e, &style, th[t]);
                out.train.add_frame(&pred, frame, regions);
                all_frames.push(frame);
            }
            out.train.end_group();
        }
    }
    step("training reconstruction", progress);

    let jg = model.geometry_basis().d.ncols();
    let ne = model.expressions().len();
    let jm = (0..ne)
        .map(|e| model.motion_basis(e).e.ncols())
        .max()
        .unwrap_or(0);
    out.basis_count = jg + ne * jm * model.grbf().dim();
    out.pca_matched_k = pca::matched_components(jg, ne, jm, opts.fit.centres, all_frames.len());
    out.pca_small_k = opts.pca_small.min(all_frames.len().saturating_sub(1));
    for (k, acc) in [
        (out.pca_matched_k, &mut out.pca_matched),
        (out.pca_small_k, &mut out.pca_small),
    ] {
        let recon = pca::reconstruct_training(&all_frames, k)?;
        for (r, f) in recon.iter().zip(&all_frames) {
            acc.add_frame(r, f, regions);
        }
        acc.end_group();
    }
    drop(all_frames);
    fitter.recycle(model);
    step("PCA baselines", progress);

    // (b) Held-out frames.
    let keep = |t: usize, n: usize| !neighbour::is_heldout(t, n);
    let held = fitter.fit_with_frames(data, &opts.fit, &keep)?;
    for (p, name) in people.iter().enumerate() {
        let style = Style::person(np, p);
        for (e, expr) in held.expressions().iter().enumerate() {
            let seq = sequence(data, name, expr)?;
            let th = held.thetas(p, e);
            for t in (0..seq.len()).filter(|&t| neighbour::is_heldout(t, seq.len())) {
                let pred = held.synthesize(e, &style, th[t]);
                out.heldout.add_frame(&pred, &seq[t], regions);
                let nb = neighbour::interpolate(seq, t);
                out.neighbour.add_frame(&nb, &seq[t], regions);
            }
            out.heldout.end_group();
            out.neighbour.end_group();
        }
    }
    fitter.recycle(held);
    step("held-out frames", progress);

    // (c) Leave one person out.
    if np >= 2 {
        let mut c1 = NewPersonErrors::default();
        let mut c2 = NewPersonErrors::default();
        for name in &people {
            let rest = data.without_person(name);
            let fold = fitter.fit(&rest, &opts.fit)?;
            let neutral = person_neutral(data, name, fold.expressions())?;
            for (e, expr) in fold.expressions().iter().enumerate() {
                let seq = sequence(data, name, expr)?;
                let th = angles_of(opts.fit.embedding, seq);
                let prior = StylePrior::from_motion_basis(fold.motion_basis(e));
                for (split, acc) in [
                    (NewPersonSplit::EvenOdd, &mut c1),
                    (NewPersonSplit::Half, &mut c2),
                ] {
                    new_person_fold(
                        &fold, e, seq, &th, &neutral, &prior, split, opts, regions, acc,
                    )?;
                }
            }
            // Method note §6: a fold's vRMSE pools the squared errors of all its
            // expressions; the figure reported is the mean over folds.
            for a in c1.all_mut().into_iter().chain(c2.all_mut()) {
                a.end_group();
            }
            fitter.recycle(fold);
            step(&format!("leave out {name}"), progress);
        }
        out.even_odd = Some(c1);
        out.half = Some(c2);
    }
    Ok(out)
}

/// One fold and expression of protocol (c): every estimator on one split.
#[allow(clippy::too_many_arguments)]
fn new_person_fold(
    fold: &FaceModel,
    e: usize,
    seq: &[Vec<f64>],
    th: &[f64],
    neutral: &[f64],
    prior: &StylePrior,
    split: NewPersonSplit,
    opts: &EvalOptions,
    regions: &RegionMap,
    acc: &mut NewPersonErrors,
) -> Result<(), ModelError> {
    let t_len = seq.len();
    let obs: Vec<usize> = (0..t_len).filter(|&t| split.observed(t, t_len)).collect();
    let targets: Vec<usize> = (0..t_len).filter(|&t| !split.observed(t, t_len)).collect();
    if obs.is_empty() || targets.is_empty() {
        return Ok(());
    }
    let observed: Vec<(f64, &[f64])> = obs.iter().map(|&t| (th[t], seq[t].as_slice())).collect();
    let paper = fold.fit_new_person(e, &observed, neutral, &NewPersonOptions::default())?;
    let mean = PersonStyle {
        neutral: neutral.to_vec(),
        motion: fold.motion_basis(e).mean.clone(),
    };
    let d = neutral.len();
    let motion = Mat::from_fn(obs.len(), d, |i, j| seq[obs[i]][j] - neutral[j]);
    let obs_th: Vec<f64> = obs.iter().map(|&t| th[t]).collect();
    let own = fit_mapping(
        fold.grbf(),
        &obs_th,
        motion.as_ref(),
        opts.fit.side,
        opts.fit.lambda,
    )?;
    let improved = fit_corrected(
        fold.grbf(),
        prior,
        &obs_th,
        motion.as_ref(),
        opts.fit.lambda,
        &opts.improved,
    )?;
    for &t in &targets {
        let truth = &seq[t];
        let p = fold.synthesize_person(e, &paper, th[t], 1.0);
        acc.paper.add_frame(&p, truth, regions);
        let m = fold.synthesize_person(e, &mean, th[t], 1.0);
        acc.mean_style.add_frame(&m, truth, regions);
        let g = frame_from(fold, &own, neutral, th[t]);
        acc.person_grbf.add_frame(&g, truth, regions);
        let i = improved.frame(fold.grbf(), neutral, th[t]);
        acc.improved.add_frame(&i, truth, regions);
    }
    for a in acc.all_mut() {
        a.end_part();
    }
    Ok(())
}

/// neutral + C^T psi(theta) for coefficients C ((N_c + 3) x 3N).
fn frame_from(model: &FaceModel, c: &Mat<f64>, neutral: &[f64], theta: f64) -> Vec<f64> {
    let psi = model.grbf().psi_vec(theta);
    let mut v = neutral.to_vec();
    for (a, &w) in psi.iter().enumerate().take(c.nrows()) {
        for (j, o) in v.iter_mut().enumerate().take(c.ncols()) {
            *o += w * c[(a, j)];
        }
    }
    v
}

/// The frames of `person` performing `expression`.
fn sequence<'a>(
    data: &'a Dataset,
    person: &str,
    expression: &str,
) -> Result<&'a [Vec<f64>], ModelError> {
    data.sequence(person, expression)
        .map(|s| s.frames.frames())
        .ok_or_else(|| {
            ModelError::Data(format!(
                "no sequence of person {person} performing {expression}"
            ))
        })
}

/// A left-out person's geometry: the mean over expressions of their first (neutral) frames,
/// as in training (method note §0).
fn person_neutral(
    data: &Dataset,
    person: &str,
    expressions: &[String],
) -> Result<Vec<f64>, ModelError> {
    let d = 3 * data.n_vertices();
    let mut g = vec![0.0; d];
    for expr in expressions {
        let seq = sequence(data, person, expr)?;
        let first = seq
            .first()
            .ok_or_else(|| ModelError::Data(format!("sequence {person}/{expr} has no frames")))?;
        for (a, b) in g.iter_mut().zip(first) {
            *a += b;
        }
    }
    let n = expressions.len().max(1) as f64;
    g.iter_mut().for_each(|a| *a /= n);
    Ok(g)
}
