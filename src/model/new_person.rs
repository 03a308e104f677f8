//! A new person's style by least squares against the fixed bases (method note §5).

use faer::Mat;

use super::linalg::solve_sym;
use super::{FaceModel, ModelError};

/// Options of [`FaceModel::fit_new_person`].
#[derive(Clone, Debug, PartialEq, Default)]
pub struct NewPersonOptions {
    /// Constrain s_b = sum_j beta_j s_b^j with sum beta = 1 (eq. 9).
    pub affine: bool,
    /// Ridge weight mu of mu |s - s_bar|^2, pulling toward the mean style (0 = none). The
    /// data term is a sum of squared mm over observed frames and coordinates.
    pub ridge: f64,
}

/// A person outside the training set: their neutral face and motion style for one expression.
#[derive(Clone, Debug, PartialEq)]
pub struct PersonStyle {
    /// The observed neutral geometry g_new, flat 3N mm (predictions use it as is).
    pub neutral: Vec<f64>,
    /// Motion style s_b for the expression it was fitted on.
    pub motion: Vec<f64>,
}

impl FaceModel {
    /// Geometry style of a face by projection, s_g = D^+ g (the face D s_g is the closest
    /// face in the span of the training geometries).
    pub fn project_geometry(&self, neutral: &[f64]) -> Result<Vec<f64>, ModelError> {
        self.check_frame(neutral, "neutral")?;
        let d = &self.geometry.d;
        let dtd = d.as_ref().transpose() * d.as_ref();
        let rhs: Vec<f64> = (0..d.ncols())
            .map(|j| (0..d.nrows()).map(|i| d[(i, j)] * neutral[i]).sum())
            .collect();
        solve_sym(dtd.as_ref(), &rhs)
    }

    /// The normal equations (Sum_t H_t^T H_t + side and lambda terms) s = Sum_t H_t^T m_t of
    /// the motion style of `expression` from frames observed at known angles, with
    /// m_t = frame - `neutral` (method note §5). Returns (matrix J x J, right-hand side).
    pub fn motion_normal_equations(
        &self,
        expression: usize,
        observed: &[(f64, &[f64])],
        neutral: &[f64],
    ) -> Result<(Mat<f64>, Vec<f64>), ModelError> {
        if expression >= self.motion.len() {
            return Err(ModelError::Input(format!(
                "expression index {expression} out of range ({} expressions)",
                self.motion.len()
            )));
        }
        self.check_frame(neutral, "neutral")?;
        if observed.is_empty() {
            return Err(ModelError::Input("no observed frames".into()));
        }
        let k = self.grbf.dim();
        let d = 3 * self.n_vertices;
        let mb = &self.motion[expression];
        let jn = mb.e.ncols();
        // A = Sum psi psi^T + K^T K + lambda R, and Z = Sum psi m^T (K x d, row-major).
        let side = self.grbf.side_rows();
        let mut a = side.transpose() * &side;
        if self.config.lambda > 0.0 {
            a += self.grbf.penalty() * self.config.lambda;
        }
        let mut z = vec![0.0; k * d];
        let mut psi = vec![0.0; k];
        let mut m = vec![0.0; d];
        for (t, (theta, frame)) in observed.iter().enumerate() {
            if !theta.is_finite() {
                return Err(ModelError::Input(format!(
                    "observed frame {t}: angle {theta}"
                )));
            }
            self.check_frame(frame, &format!("observed frame {t}"))?;
            self.grbf.psi(*theta, &mut psi);
            for r in 0..k {
                for c in 0..k {
                    a[(r, c)] += psi[r] * psi[c];
                }
            }
            for ((mi, y), g) in m.iter_mut().zip(frame.iter()).zip(neutral) {
                *mi = y - g;
            }
            for (r, &p) in psi.iter().enumerate() {
                for (zz, mi) in z[r * d..(r + 1) * d].iter_mut().zip(&m) {
                    *zz += p * mi;
                }
            }
        }
        let w = self.basis_gram(expression);
        let normal = Mat::from_fn(jn, jn, |i, j| {
            let mut s = 0.0;
            for r in 0..k {
                for c in 0..k {
                    s += w[(i * k + r, j * k + c)] * a[(r, c)];
                }
            }
            s
        });
        let rhs: Vec<f64> = (0..jn)
            .map(|j| {
                let col = mb.e.col(j);
                let mut s = 0.0;
                for r in 0..k {
                    for i in 0..d {
                        s += col[r * d + i] * z[r * d + i];
                    }
                }
                s
            })
            .collect();
        Ok((normal, rhs))
    }

    /// The paper's new-person estimator: the motion style of `expression` by least squares
    /// (with the soft side-condition term of training) from frames observed at known angles;
    /// `neutral` is the person's observed neutral face.
    pub fn fit_new_person(
        &self,
        expression: usize,
        observed: &[(f64, &[f64])],
        neutral: &[f64],
        opts: &NewPersonOptions,
    ) -> Result<PersonStyle, ModelError> {
        if !(opts.ridge.is_finite() && opts.ridge >= 0.0) {
            return Err(ModelError::Input(format!(
                "the ridge weight must be finite and >= 0, got {}",
                opts.ridge
            )));
        }
        let (mut n, r) = self.motion_normal_equations(expression, observed, neutral)?;
        let mb = &self.motion[expression];
        let jn = n.nrows();
        let mu = opts.ridge;
        for i in 0..jn {
            n[(i, i)] += mu;
        }
        let mean = &mb.mean;
        let rhs: Vec<f64> = (0..jn).map(|i| r[i] + mu * mean[i]).collect();
        let motion = if opts.affine {
            // s = mean + B c with B an orthonormal basis of span{s^p - mean}.
            let p = mb.styles.len();
            let dev = Mat::from_fn(jn, p, |i, q| mb.styles[q][i] - mean[i]);
            let b = orthonormal_range(&dev)?;
            if b.ncols() == 0 {
                mean.clone()
            } else {
                // (B^T N B) c = B^T (rhs - N mean), where N already holds mu.
                let nm: Vec<f64> = (0..jn)
                    .map(|i| (0..jn).map(|j| n[(i, j)] * mean[j]).sum())
                    .collect();
                let red = b.transpose() * &n * &b;
                let red_rhs: Vec<f64> = (0..b.ncols())
                    .map(|c| (0..jn).map(|i| b[(i, c)] * (rhs[i] - nm[i])).sum())
                    .collect();
                let c = solve_sym(red.as_ref(), &red_rhs)?;
                (0..jn)
                    .map(|i| mean[i] + (0..c.len()).map(|q| b[(i, q)] * c[q]).sum::<f64>())
                    .collect()
            }
        } else {
            solve_sym(n.as_ref(), &rhs)?
        };
        Ok(PersonStyle {
            neutral: neutral.to_vec(),
            motion,
        })
    }

    /// A new person's frame at phase `theta`: neutral + tau C_e(s_b)^T psi(theta).
    ///
    /// # Panics
    /// If `expression` is out of range.
    pub fn synthesize_person(
        &self,
        expression: usize,
        person: &PersonStyle,
        theta: f64,
        tau: f64,
    ) -> Vec<f64> {
        let mut v = person.neutral.clone();
        v.resize(3 * self.n_vertices, 0.0);
        self.add_motion(expression, &person.motion, theta, tau, &mut v);
        v
    }

    /// W = [C_1; ...; C_J][C_1; ...; C_J]^T ((J K) x (J K)) of the unstacked motion basis.
    fn basis_gram(&self, expression: usize) -> &Mat<f64> {
        self.basis_gram[expression].get_or_init(|| {
            let mb = &self.motion[expression];
            let k = self.grbf.dim();
            let d = 3 * self.n_vertices;
            let jn = mb.e.ncols();
            let mut st = Mat::<f64>::zeros(d, jn * k);
            for j in 0..jn {
                let col = mb.e.col(j);
                for r in 0..k {
                    for i in 0..d {
                        st[(i, j * k + r)] = col[r * d + i];
                    }
                }
            }
            st.transpose() * &st
        })
    }

    fn check_frame(&self, f: &[f64], what: &str) -> Result<(), ModelError> {
        let d = 3 * self.n_vertices;
        if f.len() != d {
            return Err(ModelError::Input(format!(
                "{what}: {} values, the model has {} vertices ({d} values)",
                f.len(),
                self.n_vertices
            )));
        }
        if let Some(i) = f.iter().position(|x| !x.is_finite()) {
            return Err(ModelError::Input(format!(
                "{what}: vertex {}: non-finite coordinate",
                i / 3
            )));
        }
        Ok(())
    }
}

/// Orthonormal basis of the column space of `m` (numerical rank).
fn orthonormal_range(m: &Mat<f64>) -> Result<Mat<f64>, ModelError> {
    let svd = m
        .thin_svd()
        .map_err(|e| ModelError::Numeric(format!("SVD of the style deviations: {e:?}")))?;
    let s = svd.S().column_vector();
    let u = svd.U();
    let smax = (0..s.nrows()).map(|i| s[i]).fold(0.0f64, f64::max);
    let tol = 1e-10 * smax;
    let rank = (0..s.nrows()).filter(|&i| s[i] > tol).count();
    Ok(Mat::from_fn(m.nrows(), rank, |i, j| u[(i, j)]))
}
