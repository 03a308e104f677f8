//! Generalised radial basis function mapping from the unit circle to motion (method note §2).

use faer::{Mat, MatRef};

use super::ModelError;
use super::linalg::pinv;

/// Radial kernel phi(r).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Kernel {
    /// Thin-plate spline r^2 ln r with phi(0) = 0 (the default).
    #[default]
    ThinPlate,
    /// Gaussian exp(-r^2 / 2 sigma^2) with sigma the centre spacing 2 sin(pi / Nc).
    Gaussian,
}

impl Kernel {
    /// The command-line spelling: "tps" or "gauss".
    pub fn as_str(self) -> &'static str {
        match self {
            Kernel::ThinPlate => "tps",
            Kernel::Gaussian => "gauss",
        }
    }

    /// Parses the command-line spelling.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "tps" | "thin-plate" => Some(Kernel::ThinPlate),
            "gauss" | "gaussian" => Some(Kernel::Gaussian),
            _ => None,
        }
    }
}

/// How the side conditions sum w_j = 0 and sum w_j z_j = 0 enter the fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SideConditions {
    /// Unit-weight least-squares rows appended to the system (the default, the lab's `A\F`).
    #[default]
    Soft,
    /// Held exactly, by solving in the null space of P_z^T.
    Exact,
}

impl SideConditions {
    /// The command-line spelling: "soft" or "exact".
    pub fn as_str(self) -> &'static str {
        match self {
            SideConditions::Soft => "soft",
            SideConditions::Exact => "exact",
        }
    }

    /// Parses the command-line spelling.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "soft" => Some(SideConditions::Soft),
            "exact" => Some(SideConditions::Exact),
            _ => None,
        }
    }
}

/// The GRBF basis: N_c centres equally spaced on the unit circle and a kernel.
#[derive(Clone, Debug, PartialEq)]
pub struct Grbf {
    centres: Vec<[f64; 2]>,
    kernel: Kernel,
    sigma: f64,
}

impl Grbf {
    /// `centres` centres z_j = (cos 2 pi j / Nc, sin 2 pi j / Nc) with the given kernel.
    pub fn new(centres: usize, kernel: Kernel) -> Grbf {
        let nc = centres.max(1);
        let centres = (0..centres)
            .map(|j| {
                let a = std::f64::consts::TAU * j as f64 / nc as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        let sigma = 2.0 * (std::f64::consts::PI / nc as f64).sin();
        Grbf {
            centres,
            kernel,
            sigma,
        }
    }

    /// Number of centres N_c.
    pub fn n_centres(&self) -> usize {
        self.centres.len()
    }

    /// The kernel.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Length of psi: N_c + 3.
    pub fn dim(&self) -> usize {
        self.centres.len() + 3
    }

    /// phi(r) of this basis's kernel.
    pub fn phi(&self, r: f64) -> f64 {
        match self.kernel {
            Kernel::ThinPlate => {
                if r > 0.0 {
                    r * r * r.ln()
                } else {
                    0.0
                }
            }
            Kernel::Gaussian => (-r * r / (2.0 * self.sigma * self.sigma)).exp(),
        }
    }

    /// psi(x(theta)) = [phi(|x - z_j|)..., 1, x1, x2] into `out` (length `dim()`; extra
    /// entries are left alone, a shorter slice gets a prefix).
    pub fn psi(&self, theta: f64, out: &mut [f64]) {
        let (x2, x1) = theta.sin_cos();
        let nc = self.centres.len();
        let r2 = |z: &[f64; 2]| (x1 - z[0]) * (x1 - z[0]) + (x2 - z[1]) * (x2 - z[1]);
        // One loop per kernel, so each is a plain loop over the centres.
        match self.kernel {
            Kernel::ThinPlate => {
                for (o, z) in out.iter_mut().zip(&self.centres) {
                    *o = thin_plate_squared(r2(z));
                }
            }
            Kernel::Gaussian => {
                let s = -1.0 / (2.0 * self.sigma * self.sigma);
                for (o, z) in out.iter_mut().zip(&self.centres) {
                    *o = (r2(z) * s).exp();
                }
            }
        }
        for (k, v) in [1.0, x1, x2].into_iter().enumerate() {
            if let Some(o) = out.get_mut(nc + k) {
                *o = v;
            }
        }
    }

    /// [`Grbf::psi`] in f32 arithmetic, for the f32 fast path of synthesis ([`crate::model::Prepared`]),
    /// whose frames are f32 sums anyway: theta is reduced to [0, 2 pi) in f64 first, the rest
    /// is single precision (relative error about 1e-7, against 1e-16 for [`Grbf::psi`]).
    pub fn psi_f32(&self, theta: f64, out: &mut [f32]) {
        let (x2, x1) = (theta.rem_euclid(std::f64::consts::TAU) as f32).sin_cos();
        let nc = self.centres.len();
        let r2 = |z: &[f64; 2]| {
            let (dx, dy) = (x1 - z[0] as f32, x2 - z[1] as f32);
            dx * dx + dy * dy
        };
        match self.kernel {
            Kernel::ThinPlate => {
                for (o, z) in out.iter_mut().zip(&self.centres) {
                    let q = r2(z);
                    *o = if q > 0.0 { 0.5 * q * q.ln() } else { 0.0 };
                }
            }
            Kernel::Gaussian => {
                let s = (-1.0 / (2.0 * self.sigma * self.sigma)) as f32;
                for (o, z) in out.iter_mut().zip(&self.centres) {
                    *o = (r2(z) * s).exp();
                }
            }
        }
        for (k, v) in [1.0, x1, x2].into_iter().enumerate() {
            if let Some(o) = out.get_mut(nc + k) {
                *o = v;
            }
        }
    }

    /// psi(theta) as a new vector.
    pub fn psi_vec(&self, theta: f64) -> Vec<f64> {
        let mut v = vec![0.0; self.dim()];
        self.psi(theta, &mut v);
        v
    }

    /// The 3 x (Nc+3) side-condition block [P_z^T 0].
    pub fn side_rows(&self) -> Mat<f64> {
        let nc = self.centres.len();
        Mat::from_fn(3, nc + 3, |r, c| {
            if c >= nc {
                0.0
            } else {
                match r {
                    0 => 1.0,
                    1 => self.centres[c][0],
                    _ => self.centres[c][1],
                }
            }
        })
    }

    /// The Poggio-Girosi penalty matrix blockdiag(Phi_zz, 0), (Nc+3) x (Nc+3).
    pub fn penalty(&self) -> Mat<f64> {
        let nc = self.centres.len();
        Mat::from_fn(nc + 3, nc + 3, |i, j| {
            if i < nc && j < nc {
                let (a, b) = (self.centres[i], self.centres[j]);
                self.phi(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
            } else {
                0.0
            }
        })
    }

    /// Psi, the n x (Nc+3) matrix with rows psi(theta_t)^T.
    pub fn design(&self, thetas: &[f64]) -> Mat<f64> {
        let mut m = Mat::zeros(thetas.len(), self.dim());
        let mut row = vec![0.0; self.dim()];
        for (t, &th) in thetas.iter().enumerate() {
            self.psi(th, &mut row);
            for (k, &v) in row.iter().enumerate() {
                m[(t, k)] = v;
            }
        }
        m
    }
}

/// The linear operator C = A M of one set of angles: `A` is (Nc+3) x n and depends only on
/// the angles, the side-condition mode and lambda, so it is computed once and reused for every
/// sequence sharing those angles.
#[derive(Clone, Debug)]
pub struct MappingSolver {
    a: Mat<f64>,
}

impl MappingSolver {
    /// Builds A for frames at `thetas`.
    ///
    /// Soft, lambda = 0: A = G^+[:, :n] with G = [Psi; P_z^T 0]. Soft, lambda > 0:
    /// A = (G^T G + lambda R)^+ Psi^T with R = blockdiag(Phi_zz, 0). Exact: with N a basis of
    /// the null space of [P_z^T 0], A = N (N^T (Psi^T Psi + lambda R) N)^+ N^T Psi^T.
    pub fn new(
        grbf: &Grbf,
        thetas: &[f64],
        side: SideConditions,
        lambda: f64,
    ) -> Result<MappingSolver, ModelError> {
        if thetas.is_empty() {
            return Err(ModelError::Input(
                "a mapping needs at least one frame".into(),
            ));
        }
        if let Some(t) = thetas.iter().find(|t| !t.is_finite()) {
            return Err(ModelError::Input(format!("non-finite angle {t}")));
        }
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(ModelError::Config(format!(
                "lambda must be finite and >= 0, got {lambda}"
            )));
        }
        let n = thetas.len();
        let k = grbf.dim();
        let psi = grbf.design(thetas);
        let side_m = grbf.side_rows();
        let a = match side {
            SideConditions::Soft if lambda == 0.0 => {
                let g = Mat::from_fn(n + 3, k, |r, c| {
                    if r < n {
                        psi[(r, c)]
                    } else {
                        side_m[(r - n, c)]
                    }
                });
                let gp = pinv(g.as_ref())?;
                Mat::from_fn(k, n, |r, c| gp[(r, c)])
            }
            SideConditions::Soft => {
                let normal =
                    psi.transpose() * &psi + side_m.transpose() * &side_m + grbf.penalty() * lambda;
                pinv(normal.as_ref())? * psi.transpose()
            }
            SideConditions::Exact => {
                let null = null_space_of_side(grbf, &side_m)?;
                let mut h = psi.transpose() * &psi;
                if lambda > 0.0 {
                    h += grbf.penalty() * lambda;
                }
                let reduced = null.transpose() * &h * &null;
                &null * pinv(reduced.as_ref())? * null.transpose() * psi.transpose()
            }
        };
        if !super::linalg::all_finite(a.as_ref()) {
            return Err(ModelError::Numeric(
                "the GRBF system produced non-finite coefficients".into(),
            ));
        }
        Ok(MappingSolver { a })
    }

    /// The (Nc+3) x n operator A.
    pub fn operator(&self) -> MatRef<'_, f64> {
        self.a.as_ref()
    }

    /// C = A M for an n x d motion matrix.
    pub fn apply(&self, motion: MatRef<'_, f64>) -> Result<Mat<f64>, ModelError> {
        if motion.nrows() != self.a.ncols() {
            return Err(ModelError::Input(format!(
                "{} motion rows for {} angles",
                motion.nrows(),
                self.a.ncols()
            )));
        }
        Ok(&self.a * motion)
    }
}

/// Orthonormal basis ((Nc+3) x Nc) of the null space of the side rows.
fn null_space_of_side(grbf: &Grbf, side_m: &Mat<f64>) -> Result<Mat<f64>, ModelError> {
    let k = grbf.dim();
    if grbf.n_centres() < 3 {
        return Err(ModelError::Config(
            "exact side conditions need at least 3 centres".into(),
        ));
    }
    let st = side_m.transpose().to_owned();
    let svd = st
        .svd()
        .map_err(|e| ModelError::Numeric(format!("SVD of the side conditions: {e:?}")))?;
    let u = svd.U();
    Ok(Mat::from_fn(k, k - 3, |r, c| u[(r, c + 3)]))
}

/// Fits C ((Nc+3) x d) of one sequence from frames at known angles; `motion` is n x d
/// (frame minus geometry).
pub fn fit_mapping(
    grbf: &Grbf,
    thetas: &[f64],
    motion: MatRef<'_, f64>,
    side: SideConditions,
    lambda: f64,
) -> Result<Mat<f64>, ModelError> {
    MappingSolver::new(grbf, thetas, side, lambda)?.apply(motion)
}

/// The thin-plate phi of a squared distance: r2 ln(r2) / 2 = r^2 ln r, 0 at 0.
fn thin_plate_squared(r2: f64) -> f64 {
    if r2 > 0.0 { 0.5 * r2 * r2.ln() } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 psi agrees with the f64 one to single precision, both kernels, at angles in
    /// and beyond one turn.
    #[test]
    fn psi_f32_matches_psi() {
        for kernel in [Kernel::ThinPlate, Kernel::Gaussian] {
            let g = Grbf::new(10, kernel);
            let mut lo = vec![0.0f32; g.dim()];
            for i in 0..400 {
                let theta = i as f64 * 0.0314159 - 3.0;
                let hi = g.psi_vec(theta);
                g.psi_f32(theta, &mut lo);
                for (a, b) in lo.iter().zip(&hi) {
                    assert!(
                        (*a as f64 - b).abs() < 1e-6,
                        "{kernel:?} {theta}: {a} vs {b}"
                    );
                }
            }
        }
    }

    /// psi (through the squared distance) agrees with phi of the distance, both kernels,
    /// at angles on and between the centres.
    #[test]
    fn psi_equals_phi_of_the_distances() {
        for kernel in [Kernel::ThinPlate, Kernel::Gaussian] {
            let g = Grbf::new(10, kernel);
            for i in 0..200 {
                let theta = i as f64 * 0.0314159;
                let (x2, x1) = theta.sin_cos();
                let p = g.psi_vec(theta);
                for (j, z) in g.centres.iter().enumerate() {
                    let want = g.phi(((x1 - z[0]).powi(2) + (x2 - z[1]).powi(2)).sqrt());
                    assert!(
                        (p[j] - want).abs() <= 1e-14 * want.abs().max(1e-3),
                        "{kernel:?} {theta} {j}"
                    );
                }
            }
        }
    }

    #[test]
    fn psi_layout_and_guard() {
        let g = Grbf::new(4, Kernel::ThinPlate);
        let p = g.psi_vec(0.0);
        assert_eq!(p.len(), 7);
        assert_eq!(p[0], 0.0); // r = 0 at centre 0
        let r = 2f64.sqrt();
        assert!((p[1] - r * r * r.ln()).abs() < 1e-12);
        assert_eq!(&p[4..], &[1.0, 1.0, 0.0]);
    }

    #[test]
    fn recovers_a_mapping_in_the_span() {
        let g = Grbf::new(6, Kernel::ThinPlate);
        let thetas: Vec<f64> = (0..30)
            .map(|t| std::f64::consts::TAU * t as f64 / 30.0)
            .collect();
        let psi = g.design(&thetas);
        // A true C satisfying the side conditions exactly.
        let side = g.side_rows();
        let null = null_space_of_side(&g, &side).unwrap();
        let coef = Mat::from_fn(6, 2, |i, j| (i as f64 + 1.0) * (j as f64 - 0.5));
        let c_true = &null * &coef;
        let m = &psi * &c_true;
        for s in [SideConditions::Soft, SideConditions::Exact] {
            let c = fit_mapping(&g, &thetas, m.as_ref(), s, 0.0).unwrap();
            let err = (&c - &c_true).norm_max();
            assert!(err < 1e-8, "{s:?}: {err}");
        }
    }
}
