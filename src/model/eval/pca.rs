//! PCA baseline: the training frames reconstructed from their mean plus the top K principal
//! components of all frames (method note §6 a).
//!
//! With n frames of dimension d >> n the principal subspace is found from the n x n Gram
//! matrix of the centred frames, X_c X_c^T = U L U^T; the rank-K reconstruction of the
//! training frames is mean + U_K U_K^T X_c, the exact Eckart-Young optimum.

use faer::{Mat, Side};

use crate::model::ModelError;

/// The number of PCA components matched to the NL model's stored length-d basis vectors,
/// J_g + E J (N_c + 3) - 1 (the -1 pays for the PCA mean), capped at the number of frames
/// minus one (the rank of the centred frames).
pub fn matched_components(
    geometry_dims: usize,
    expressions: usize,
    motion_dims: usize,
    centres: usize,
    frames: usize,
) -> usize {
    let k = (geometry_dims + expressions * motion_dims * (centres + 3)).saturating_sub(1);
    k.min(frames.saturating_sub(1))
}

/// Reconstructs every frame (flat, all the same length) from the mean and the top `k`
/// principal components of the frames themselves.
pub fn reconstruct_training(frames: &[&[f64]], k: usize) -> Result<Vec<Vec<f64>>, ModelError> {
    let n = frames.len();
    let Some(first) = frames.first() else {
        return Ok(Vec::new());
    };
    let d = first.len();
    if let Some((i, f)) = frames.iter().enumerate().find(|(_, f)| f.len() != d) {
        return Err(ModelError::Input(format!(
            "PCA: frame {i} has {} values, expected {d}",
            f.len()
        )));
    }
    let mut mean = vec![0.0; d];
    for f in frames {
        for (m, v) in mean.iter_mut().zip(f.iter()) {
            *m += v;
        }
    }
    for m in &mut mean {
        *m /= n as f64;
    }
    let xc = Mat::from_fn(n, d, |i, j| frames[i][j] - mean[j]);
    let k = k.min(n);
    let recon_c = if k == 0 {
        Mat::zeros(n, d)
    } else {
        let gram = &xc * xc.transpose();
        let eig = gram
            .self_adjoint_eigen(Side::Lower)
            .map_err(|e| ModelError::Numeric(format!("PCA eigendecomposition: {e:?}")))?;
        let u = eig.U();
        // Eigenvalues ascend: the top k components are the last k columns.
        let uk = Mat::from_fn(n, k, |i, j| u[(i, n - 1 - j)]);
        let codes = uk.transpose() * &xc;
        &uk * &codes
    };
    Ok((0..n)
        .map(|i| (0..d).map(|j| mean[j] + recon_c[(i, j)]).collect())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matched_count_is_capped() {
        assert_eq!(matched_components(6, 2, 6, 10, 480), 161);
        assert_eq!(matched_components(6, 2, 6, 10, 100), 99);
    }
}
