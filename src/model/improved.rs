//! A new-person estimator beyond the paper: the style space as a prior, the person's own
//! observations for the rest.
//!
//! The paper (method note §5) fits a new person's motion as C(s) = sum_j s_j E_j, a point of
//! the P-dimensional style span; with few training people that span misses most of a new
//! person's motion. Here the coefficients are C = C(s) + Delta, a style plus a
//! person-specific GRBF correction, found jointly:
//!
//! ```text
//! min_{s, C}  sum_t |m_t - C^T psi_t|^2 + |[P_z^T 0] C|^2           (data, soft side conditions)
//!           + mu |s - s_mean|^2                                      (ridge style toward the mean)
//!           + tr((C - C(s))^T R (C - C(s)))                          (correction prior)
//! ```
//!
//! The correction prior R (q x q, q = N_c + 3) is a penalty on the correction as a function of
//! the angle, built from psi on a fine grid of the circle:
//! - `correction` * the mean of |Delta^T psi(theta)|^2 over the circle (shrinks it everywhere);
//! - `unobserved` * the same over grid angles farther than 1.5 observed-frame spacings from
//!   every observed angle (no data there: fall back to the style prior instead of
//!   extrapolating the GRBF, failure mode "extrapolation" of the method note);
//! - `mirror` * the mean of |Delta^T (psi(theta) - psi(-theta))|^2 (a neutral -> peak ->
//!   neutral correction is nearly symmetric in time, so what was seen on the rise carries to
//!   the fall).
//!
//! Each weight is relative to the data term (scaled by the number of observed frames), `mu`
//! relative to the mean curvature of the style term, so the defaults carry across datasets.
//!
//! The style ridge is not fixed: by default each fit chooses it from [`RIDGE_GRID`] by
//! blocked cross-validation on its own observed frames (`cv_folds` contiguous blocks in time
//! order, each predicted from the others), so how far to trust the style space adapts to the
//! dataset and the person (a fixed 0.03 tuned on the built-in face lost to the paper's least
//! squares on SFM's half protocol).
//!
//! Elimination of C gives a closed form. With A = Psi^T Psi + K^T K, B = Psi^T M and
//! W = (A + R)^-1: C = W (B + R C(s)), and s solves the J x J system
//! (<E_j, (R - R W R) E_k> + mu I) s = <E_j, R W B> + mu s_mean. As R -> infinity this is the
//! paper's (ridge) least squares; as R -> 0 it is a GRBF fitted to the person alone.

use faer::{Mat, MatRef, Side};

use super::{Grbf, ModelError};

/// Hyper-parameters of [`fit_corrected`] (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct ImprovedOptions {
    /// Ridge of the style toward the mean style, relative to the mean curvature of the style
    /// term.
    pub style_ridge: f64,
    /// Ridge of the correction over the whole circle, relative to the data term.
    pub correction: f64,
    /// Extra ridge of the correction where no frame was observed.
    pub unobserved: f64,
    /// Penalty on the time-antisymmetric part of the correction.
    pub mirror: f64,
    /// Blocks of the internal cross-validation that chooses the style ridge from
    /// [`RIDGE_GRID`] per fit; 0 or 1 uses `style_ridge` as given (as does a fit with fewer
    /// than 2 frames per block).
    pub cv_folds: usize,
}

/// Defaults measured by `tests/eval_tuning.rs` (leave-one-person-out on the built-in face,
/// 8 people x 4 expressions x 40 frames): style ridge 0.03 and correction 0.1 with the
/// unobserved-angle shrink gave c1 0.059 / c2 0.461 mm against the paper's 0.152 / 0.669 and
/// the mean style's 0.493 / 0.507; a stronger style ridge (0.1-1) or correction ridge (0.3-1)
/// lost on one protocol or both, and the time-mirror prior helped c2 (0.421) but doubled c1,
/// so it is off by default. The fixed ridge lost SFM's c2 to the paper (1.61 vs 1.45 mm), so
/// the ridge is now chosen per fit by 4-block cross-validation (`style_ridge` is the fallback
/// for fits with fewer than 8 frames): built-in c1 0.052 / c2 0.386 mm, SFM 6 people c1 0.158
/// / c2 1.19 mm (paper 0.520 / 1.45, mean style 1.80 / 1.86).
impl Default for ImprovedOptions {
    fn default() -> Self {
        ImprovedOptions {
            style_ridge: 0.03,
            correction: 0.1,
            unobserved: 10.0,
            mirror: 0.0,
            cv_folds: 4,
        }
    }
}

impl ImprovedOptions {
    /// Checks every weight is finite and non-negative.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, v) in [
            ("style_ridge", self.style_ridge),
            ("correction", self.correction),
            ("unobserved", self.unobserved),
            ("mirror", self.mirror),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ModelError::Config(format!(
                    "improved estimator: {name} must be finite and >= 0, got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// A new person fitted by [`fit_corrected`].
#[derive(Clone, Debug)]
pub struct CorrectedPerson {
    /// The style s (length J).
    pub style: Vec<f64>,
    /// The person's coefficients C = C(s) + Delta, (N_c + 3) x 3N.
    pub coefficients: Mat<f64>,
    /// The relative style ridge used (chosen by cross-validation when enabled).
    pub style_ridge: f64,
}

impl CorrectedPerson {
    /// Motion C^T psi(theta), flat 3N.
    pub fn motion(&self, grbf: &Grbf, theta: f64) -> Vec<f64> {
        let psi = grbf.psi_vec(theta);
        let c = &self.coefficients;
        let mut out = vec![0.0; c.ncols()];
        for (a, &w) in psi.iter().enumerate().take(c.nrows()) {
            if w == 0.0 {
                continue;
            }
            for (j, o) in out.iter_mut().enumerate() {
                *o += w * c[(a, j)];
            }
        }
        out
    }

    /// The frame neutral + C^T psi(theta).
    pub fn frame(&self, grbf: &Grbf, neutral: &[f64], theta: f64) -> Vec<f64> {
        let mut m = self.motion(grbf, theta);
        for (v, n) in m.iter_mut().zip(neutral) {
            *v += n;
        }
        m
    }
}

/// The style basis of one expression unstacked: `basis[j]` is E_j, (N_c + 3) x 3N, and
/// `mean` the mean style s_mean.
#[derive(Clone, Debug)]
pub struct StylePrior {
    /// E_j, one (N_c + 3) x 3N matrix per style dimension.
    pub basis: Vec<Mat<f64>>,
    /// Mean style, length J.
    pub mean: Vec<f64>,
}

impl StylePrior {
    /// Unstacks a model's motion basis (row-major vec of C in each column of E).
    pub fn from_motion_basis(mb: &super::MotionBasis) -> Self {
        let j = mb.e.ncols();
        let basis = (0..j)
            .map(|k| {
                let mut unit = vec![0.0; j];
                unit[k] = 1.0;
                mb.coefficients(&unit)
            })
            .collect();
        StylePrior {
            basis,
            mean: mb.mean.clone(),
        }
    }

    /// Style dimension J.
    pub fn dims(&self) -> usize {
        self.basis.len()
    }

    /// C(s) = sum_j s_j E_j.
    pub fn coefficients(&self, s: &[f64]) -> Mat<f64> {
        let (q, d) = self
            .basis
            .first()
            .map(|e| (e.nrows(), e.ncols()))
            .unwrap_or((0, 0));
        let mut c = Mat::zeros(q, d);
        for (e, &w) in self.basis.iter().zip(s) {
            c += e * w;
        }
        c
    }
}

/// Number of grid angles the priors are integrated over.
const GRID: usize = 360;
/// Grid angles farther than this many observed-frame spacings from every observed angle
/// count as unobserved.
const GAP_SPACINGS: f64 = 1.5;

/// Fits a new person: observed angles `thetas` and motions `motion` (n x 3N, frame minus
/// the person's neutral), with the style prior of the expression; `lambda` is the model's
/// Poggio-Girosi regularisation (added to the data term as in training).
pub fn fit_corrected(
    grbf: &Grbf,
    prior: &StylePrior,
    thetas: &[f64],
    motion: MatRef<'_, f64>,
    lambda: f64,
    opts: &ImprovedOptions,
) -> Result<CorrectedPerson, ModelError> {
    opts.validate()?;
    let n = thetas.len();
    let q = grbf.dim();
    let jd = prior.dims();
    if n == 0 {
        return Err(ModelError::Input(
            "improved estimator: no observed frame".into(),
        ));
    }
    if motion.nrows() != n {
        return Err(ModelError::Input(format!(
            "improved estimator: {} motion rows for {n} angles",
            motion.nrows()
        )));
    }
    if let Some(e) = prior
        .basis
        .iter()
        .find(|e| e.nrows() != q || e.ncols() != motion.ncols())
    {
        return Err(ModelError::Input(format!(
            "improved estimator: basis is {} x {}, expected {q} x {}",
            e.nrows(),
            e.ncols(),
            motion.ncols()
        )));
    }
    if prior.mean.len() != jd {
        return Err(ModelError::Input(format!(
            "improved estimator: mean style has {} entries for {jd} basis vectors",
            prior.mean.len()
        )));
    }
    if thetas.iter().any(|t| !t.is_finite()) || !super::linalg::all_finite(motion) {
        return Err(ModelError::Input(
            "improved estimator: non-finite angle or motion".into(),
        ));
    }

    let fit = Fit {
        grbf,
        prior,
        lambda,
        opts,
    };
    let ridge = if opts.cv_folds >= 2 && n >= 2 * opts.cv_folds {
        select_ridge(&fit, thetas, motion)?
    } else {
        opts.style_ridge
    };
    let sys = StyleSystem::new(&fit, thetas, motion)?;
    let style = sys.style(prior, ridge)?;
    let coefficients = sys.coefficients(prior, &style);
    if !super::linalg::all_finite(coefficients.as_ref()) {
        return Err(ModelError::Numeric(
            "improved estimator produced non-finite coefficients".into(),
        ));
    }
    Ok(CorrectedPerson {
        style,
        coefficients,
        style_ridge: ridge,
    })
}

/// What every fit of one person shares: the model's basis, the expression's style prior,
/// the model's regularisation and the options.
#[derive(Clone, Copy)]
struct Fit<'a> {
    grbf: &'a Grbf,
    prior: &'a StylePrior,
    lambda: f64,
    opts: &'a ImprovedOptions,
}

/// Relative style ridges tried by the internal cross-validation.
pub const RIDGE_GRID: [f64; 7] = [0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0];

/// Chooses the style ridge from [`RIDGE_GRID`] by blocked cross-validation on the observed
/// frames: they are cut, in time order, into `cv_folds` contiguous blocks; each block is
/// predicted by the estimator fitted to the others (so a held-out block is unobserved
/// ground, as the unseen frames will be) and the ridge with the least total squared error
/// wins (ties: the larger ridge).
fn select_ridge(fit: &Fit<'_>, thetas: &[f64], motion: MatRef<'_, f64>) -> Result<f64, ModelError> {
    let (grbf, prior, opts) = (fit.grbf, fit.prior, fit.opts);
    let n = thetas.len();
    let k = opts.cv_folds;
    let mut err = [0.0f64; RIDGE_GRID.len()];
    for f in 0..k {
        let (lo, hi) = (f * n / k, (f + 1) * n / k);
        let train: Vec<usize> = (0..n).filter(|&i| i < lo || i >= hi).collect();
        let tr_th: Vec<f64> = train.iter().map(|&i| thetas[i]).collect();
        let tr_m = Mat::from_fn(train.len(), motion.ncols(), |i, j| motion[(train[i], j)]);
        let sys = StyleSystem::new(fit, &tr_th, tr_m.as_ref())?;
        let held: Vec<f64> = (lo..hi).map(|i| thetas[i]).collect();
        let psi_h = grbf.design(&held);
        // The held-out prediction is affine in s: P0 + sum_j s_j P_j, so its squared error
        // is the quadratic c + 2 g.s + s^T G s.
        let m_h = Mat::from_fn(hi - lo, motion.ncols(), |r, c| motion[(lo + r, c)]);
        let p0 = &psi_h * (&sys.w * &sys.b) - &m_h;
        let hwr = &psi_h * (&sys.w * &sys.r);
        let pj: Vec<Mat<f64>> = prior.basis.iter().map(|e| &hwr * e).collect();
        let jd = pj.len();
        let c0 = inner(p0.as_ref(), p0.as_ref());
        let g: Vec<f64> = pj.iter().map(|p| inner(p.as_ref(), p0.as_ref())).collect();
        let gm = Mat::from_fn(jd, jd, |j, k| inner(pj[j].as_ref(), pj[k].as_ref()));
        for (e, &ridge) in err.iter_mut().zip(&RIDGE_GRID) {
            let s = sys.style(prior, ridge)?;
            let mut v = c0;
            for j in 0..jd {
                v += 2.0 * g[j] * s[j];
                for k in 0..jd {
                    v += s[j] * gm[(j, k)] * s[k];
                }
            }
            *e += v;
        }
    }
    let mut best = RIDGE_GRID.len() - 1;
    for g in (0..RIDGE_GRID.len()).rev() {
        if err[g].is_finite() && err[g] < err[best] {
            best = g;
        }
    }
    Ok(RIDGE_GRID[best])
}

/// The style system of the module documentation for one set of observations, with the
/// correction eliminated; the style ridge is applied at solve time.
struct StyleSystem {
    /// W = (A + R)^-1.
    w: Mat<f64>,
    /// R.
    r: Mat<f64>,
    /// B = Psi^T M.
    b: Mat<f64>,
    /// <E_j, (R - R W R) E_k>.
    qm: Mat<f64>,
    /// <E_j, R W B>.
    rhs: Vec<f64>,
    /// Mean curvature of the unregularised least-squares style term, tr / J.
    curvature: f64,
}

impl StyleSystem {
    fn new(fit: &Fit<'_>, thetas: &[f64], motion: MatRef<'_, f64>) -> Result<Self, ModelError> {
        let (grbf, prior, lambda, opts) = (fit.grbf, fit.prior, fit.lambda, fit.opts);
        let jd = prior.dims();
        let psi = grbf.design(thetas);
        let side = grbf.side_rows();
        let mut a = psi.transpose() * &psi + side.transpose() * &side;
        if lambda > 0.0 {
            a += grbf.penalty() * lambda;
        }
        let b = psi.transpose() * motion;
        let r = prior_matrix(grbf, thetas, opts);
        let w = invert_spd(&(&a + &r))?;
        let rw = &r * &w;
        let r_hat = &r - &rw * &r;
        let mut qm = Mat::<f64>::zeros(jd, jd);
        let mut q_ls_trace = 0.0;
        let mut rhs = vec![0.0; jd];
        let rwb = &rw * &b;
        for j in 0..jd {
            let ej = &prior.basis[j];
            let rh_ej = &r_hat * ej;
            let a_ej = &a * ej;
            q_ls_trace += inner(ej.as_ref(), a_ej.as_ref());
            for k in 0..jd {
                qm[(k, j)] = inner(prior.basis[k].as_ref(), rh_ej.as_ref());
            }
            rhs[j] = inner(ej.as_ref(), rwb.as_ref());
        }
        let curvature = if jd > 0 { q_ls_trace / jd as f64 } else { 0.0 };
        Ok(StyleSystem {
            w,
            r,
            b,
            qm,
            rhs,
            curvature,
        })
    }

    /// The style for a relative ridge toward the mean style.
    fn style(&self, prior: &StylePrior, ridge: f64) -> Result<Vec<f64>, ModelError> {
        let mu = ridge * self.curvature;
        let mut qm = self.qm.clone();
        let mut rhs = self.rhs.clone();
        for j in 0..rhs.len() {
            qm[(j, j)] += mu;
            rhs[j] += mu * prior.mean[j];
        }
        solve_small(&qm, &rhs)
    }

    /// C = W (B + R C(s)).
    fn coefficients(&self, prior: &StylePrior, s: &[f64]) -> Mat<f64> {
        let cs = prior.coefficients(s);
        &self.w * (&self.b + &self.r * &cs)
    }
}

/// R of the module documentation for observations at `thetas`.
fn prior_matrix(grbf: &Grbf, thetas: &[f64], opts: &ImprovedOptions) -> Mat<f64> {
    let q = grbf.dim();
    let n = thetas.len() as f64;
    let scale = n / GRID as f64;
    let gap = GAP_SPACINGS * observed_spacing(thetas);
    let mut r = Mat::<f64>::zeros(q, q);
    let mut p = vec![0.0; q];
    let mut pm = vec![0.0; q];
    for g in 0..GRID {
        let th = std::f64::consts::TAU * g as f64 / GRID as f64;
        grbf.psi(th, &mut p);
        let far = thetas.iter().all(|&t| circ_dist(t, th) > gap);
        let wt = scale * (opts.correction + if far { opts.unobserved } else { 0.0 });
        grbf.psi(-th, &mut pm);
        for i in 0..q {
            for k in 0..q {
                let dm = (p[i] - pm[i]) * (p[k] - pm[k]);
                r[(i, k)] += wt * p[i] * p[k] + scale * opts.mirror * dm;
            }
        }
    }
    // A tiny ridge keeps A + R invertible with very few frames.
    let tr: f64 = (0..q).map(|i| r[(i, i)]).sum::<f64>().max(1.0);
    for i in 0..q {
        r[(i, i)] += 1e-10 * tr;
    }
    r
}

/// Median distance from each observed angle to its nearest other observed angle (2 pi / n
/// for a single frame).
fn observed_spacing(thetas: &[f64]) -> f64 {
    let n = thetas.len();
    if n < 2 {
        return std::f64::consts::TAU / n.max(1) as f64;
    }
    let mut nn: Vec<f64> = thetas
        .iter()
        .enumerate()
        .map(|(i, &a)| {
            thetas
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, &b)| circ_dist(a, b))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    nn.sort_by(f64::total_cmp);
    nn[n / 2]
}

/// Distance of two angles on the circle, in [0, pi].
fn circ_dist(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// Frobenius inner product of two equal-shaped matrices.
fn inner(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for c in 0..x.ncols() {
        for r in 0..x.nrows() {
            s += x[(r, c)] * y[(r, c)];
        }
    }
    s
}

/// Inverse of a symmetric positive definite matrix (Cholesky, falling back to LU).
fn invert_spd(m: &Mat<f64>) -> Result<Mat<f64>, ModelError> {
    let id = Mat::<f64>::identity(m.nrows(), m.ncols());
    let inv = match m.llt(Side::Lower) {
        Ok(llt) => faer::linalg::solvers::Solve::solve(&llt, &id),
        Err(_) => faer::linalg::solvers::Solve::solve(&m.partial_piv_lu(), &id),
    };
    if super::linalg::all_finite(inv.as_ref()) {
        Ok(inv)
    } else {
        Err(ModelError::Numeric(
            "improved estimator: singular prior system".into(),
        ))
    }
}

/// Solves the small symmetric J x J style system.
fn solve_small(q: &Mat<f64>, rhs: &[f64]) -> Result<Vec<f64>, ModelError> {
    if q.nrows() == 0 {
        return Ok(Vec::new());
    }
    let b = Mat::from_fn(rhs.len(), 1, |i, _| rhs[i]);
    let x = match q.llt(Side::Lower) {
        Ok(llt) => faer::linalg::solvers::Solve::solve(&llt, &b),
        Err(_) => faer::linalg::solvers::Solve::solve(&q.partial_piv_lu(), &b),
    };
    let s: Vec<f64> = (0..rhs.len()).map(|i| x[(i, 0)]).collect();
    if s.iter().all(|v| v.is_finite()) {
        Ok(s)
    } else {
        Err(ModelError::Numeric(
            "improved estimator: singular style system".into(),
        ))
    }
}
