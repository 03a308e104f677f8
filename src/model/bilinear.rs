//! Asymmetric bilinear decomposition (Tenenbaum-Freeman) by SVD of stacked style columns
//! (method note §3): geometry basis D and per-expression motion bases E_e.

use faer::{Mat, MatRef, Side};

use super::ModelError;

/// How the uncentred SVD of a tall L x P matrix is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SvdMethod {
    /// Eigen-decomposition of the P x P Gram matrix F^T F, then basis = F V (the default:
    /// one pass over F; reconstructions F V V^T = F are exact whatever the conditioning).
    #[default]
    Gram,
    /// faer's thin SVD of F.
    Thin,
}

/// One decomposition F ~ basis * styles^T.
#[derive(Clone, Debug)]
pub struct Decomposition {
    /// U_J Sigma_J, rows x J.
    pub basis: Mat<f64>,
    /// Style vector of each column of F (row p of V_J).
    pub styles: Vec<Vec<f64>>,
    /// Mean of the styles.
    pub mean: Vec<f64>,
    /// The J kept singular values, decreasing.
    pub singular_values: Vec<f64>,
}

/// Decomposes `f` (L x P) keeping `dims` components (None = P), with the sign convention
/// that the largest-magnitude entry of each U column is positive.
pub fn decompose(
    f: MatRef<'_, f64>,
    dims: Option<usize>,
    method: SvdMethod,
) -> Result<Decomposition, ModelError> {
    let p = f.ncols();
    if p == 0 {
        return Err(ModelError::Data("nothing to decompose (no people)".into()));
    }
    let j = dims.unwrap_or(p);
    if j == 0 || j > p {
        return Err(ModelError::Config(format!(
            "{j} style dimensions requested but only {p} people"
        )));
    }
    let (mut basis, mut v, sv) = match method {
        SvdMethod::Gram => {
            let gram = f.transpose() * f;
            let evd = gram
                .self_adjoint_eigen(Side::Lower)
                .map_err(|e| ModelError::Numeric(format!("eigen-decomposition: {e:?}")))?;
            let (vecs, vals) = (evd.U(), evd.S().column_vector());
            // Ascending -> descending.
            let v = Mat::from_fn(p, j, |r, c| vecs[(r, p - 1 - c)]);
            let sv: Vec<f64> = (0..j).map(|c| vals[p - 1 - c].max(0.0).sqrt()).collect();
            (f * &v, v, sv)
        }
        SvdMethod::Thin => {
            let svd = f
                .thin_svd()
                .map_err(|e| ModelError::Numeric(format!("thin SVD: {e:?}")))?;
            let (u, s, vv) = (svd.U(), svd.S().column_vector(), svd.V());
            let basis = Mat::from_fn(f.nrows(), j, |r, c| u[(r, c)] * s[c]);
            let v = Mat::from_fn(p, j, |r, c| vv[(r, c)]);
            (basis, v, (0..j).map(|c| s[c]).collect())
        }
    };
    for c in 0..j {
        let col = basis.col(c);
        let mut best = 0.0f64;
        for r in 0..col.nrows() {
            if col[r].abs() > best.abs() {
                best = col[r];
            }
        }
        if best < 0.0 {
            for r in 0..basis.nrows() {
                basis[(r, c)] = -basis[(r, c)];
            }
            for r in 0..p {
                v[(r, c)] = -v[(r, c)];
            }
        }
    }
    if !super::linalg::all_finite(basis.as_ref()) {
        return Err(ModelError::Numeric(
            "the decomposition produced non-finite values".into(),
        ));
    }
    let styles: Vec<Vec<f64>> = (0..p)
        .map(|r| (0..j).map(|c| v[(r, c)]).collect())
        .collect();
    let mean = mean_of(&styles, j);
    Ok(Decomposition {
        basis,
        styles,
        mean,
        singular_values: sv,
    })
}

/// Mean of equal-length vectors.
pub(crate) fn mean_of(vs: &[Vec<f64>], len: usize) -> Vec<f64> {
    let mut m = vec![0.0; len];
    for v in vs {
        for (a, b) in m.iter_mut().zip(v) {
            *a += b;
        }
    }
    let n = vs.len().max(1) as f64;
    m.iter_mut().for_each(|a| *a /= n);
    m
}

/// Geometry: Gamma = [g^1 ... g^P] = D S_g^T.
#[derive(Clone, Debug)]
pub struct GeometryBasis {
    /// D = U_g Sigma_g, 3N x J_g.
    pub d: Mat<f64>,
    /// s_g^p of each training person.
    pub styles: Vec<Vec<f64>>,
    /// Mean geometry style s_g bar (D s_g bar is the mean face).
    pub mean: Vec<f64>,
}

impl GeometryBasis {
    /// D s, a flat 3N face.
    pub fn face(&self, s: &[f64]) -> Vec<f64> {
        mat_vec(self.d.as_ref(), s)
    }
}

/// Motion of one expression: F_e = [b^1 ... b^P] = E S_b^T, b = row-major vec of C.
#[derive(Clone, Debug)]
pub struct MotionBasis {
    /// E_e, L x J with L = (Nc+3) * 3N; row k*3N + i is C[k, i].
    pub e: Mat<f64>,
    /// s_b^{p,e} of each training person.
    pub styles: Vec<Vec<f64>>,
    /// Mean motion style.
    pub mean: Vec<f64>,
    /// Rows of C: Nc + 3.
    pub dim: usize,
}

impl MotionBasis {
    /// Row-major vec(C(s)) = E s, length L.
    pub fn coefficient_vec(&self, s: &[f64]) -> Vec<f64> {
        mat_vec(self.e.as_ref(), s)
    }

    /// C(s) = unvec(E s), (Nc+3) x 3N.
    pub fn coefficients(&self, s: &[f64]) -> Mat<f64> {
        let b = self.coefficient_vec(s);
        let k = self.dim.max(1);
        let d = b.len() / k;
        Mat::from_fn(k, d, |r, c| b[r * d + c])
    }
}

/// A s for a column-major A; missing entries of `s` count as 0, extra ones are ignored.
pub(crate) fn mat_vec(a: MatRef<'_, f64>, s: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.nrows()];
    for (c, &w) in s.iter().enumerate().take(a.ncols()) {
        if w == 0.0 {
            continue;
        }
        let col = a.col(c);
        if let Some(sl) = col.try_as_col_major() {
            for (o, x) in out.iter_mut().zip(sl.as_slice()) {
                *o += w * x;
            }
        } else {
            for (r, o) in out.iter_mut().enumerate() {
                *o += w * col[r];
            }
        }
    }
    out
}
