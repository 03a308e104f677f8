//! Small dense helpers over faer shared by the fit, the decomposition and the new-person
//! estimator.

use faer::{Mat, MatRef};

use super::ModelError;

/// Moore-Penrose pseudo-inverse by thin SVD; singular values below
/// `max(m, n) * eps * s_max` count as zero.
pub(crate) fn pinv(a: MatRef<'_, f64>) -> Result<Mat<f64>, ModelError> {
    let (m, n) = (a.nrows(), a.ncols());
    if m == 0 || n == 0 {
        return Ok(Mat::zeros(n, m));
    }
    if !all_finite(a) {
        return Err(ModelError::Numeric(
            "pseudo-inverse of a matrix with non-finite entries".into(),
        ));
    }
    let svd = a
        .thin_svd()
        .map_err(|e| ModelError::Numeric(format!("SVD did not converge: {e:?}")))?;
    let u = svd.U();
    let v = svd.V();
    let s = svd.S().column_vector();
    let r = s.nrows();
    let s_max = (0..r).map(|i| s[i]).fold(0.0f64, f64::max);
    let tol = m.max(n) as f64 * f64::EPSILON * s_max;
    let mut vs = Mat::<f64>::zeros(n, r);
    for k in 0..r {
        if s[k] > tol {
            let inv = 1.0 / s[k];
            for i in 0..n {
                vs[(i, k)] = v[(i, k)] * inv;
            }
        }
    }
    Ok(&vs * u.transpose())
}

/// Whether every entry is finite.
pub(crate) fn all_finite(a: MatRef<'_, f64>) -> bool {
    (0..a.ncols()).all(|j| (0..a.nrows()).all(|i| a[(i, j)].is_finite()))
}

/// Solves the symmetric system `a x = b` in the least-squares / minimum-norm sense.
pub(crate) fn solve_sym(a: MatRef<'_, f64>, b: &[f64]) -> Result<Vec<f64>, ModelError> {
    let p = pinv(a)?;
    Ok((0..p.nrows())
        .map(|i| (0..p.ncols()).map(|j| p[(i, j)] * b[j]).sum())
        .collect())
}
