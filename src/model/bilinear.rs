//! Asymmetric bilinear decomposition (Tenenbaum-Freeman) by SVD of stacked style columns
//! (method note §3): geometry basis D and per-expression motion bases E_e.

use faer::{Mat, MatRef, Side};

use super::column_major::ColumnMajor;

use super::ModelError;
use super::fit_kernels::{dot, rotate_block};
use super::parallel::{map_parallel_with, thread_count};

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
    pub basis: ColumnMajor,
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
    match method {
        SvdMethod::Gram => {
            let f = ColumnMajor::from_mat(f);
            let gram = gram_of(&f);
            decompose_with_gram(f, gram.as_ref(), dims, thread_count(None))
        }
        SvdMethod::Thin => {
            let j = kept_dims(f.ncols(), dims)?;
            let svd = f
                .thin_svd()
                .map_err(|e| ModelError::Numeric(format!("thin SVD: {e:?}")))?;
            let (u, s, vv) = (svd.U(), svd.S().column_vector(), svd.V());
            let basis = Mat::from_fn(f.nrows(), j, |r, c| u[(r, c)] * s[c]);
            let mut basis = ColumnMajor::from_mat(basis.as_ref());
            let v = Mat::from_fn(f.ncols(), j, |r, c| vv[(r, c)]);
            let flip = (0..j)
                .map(|c| column_peak(basis.col(c)).map(|peak| peak < 0.0))
                .collect::<Option<Vec<bool>>>()
                .ok_or_else(non_finite)?;
            let v = apply_flips(&mut basis, &v, &flip, thread_count(None));
            Ok(assemble(basis, v, (0..j).map(|c| s[c]).collect()))
        }
    }
}

/// [`SvdMethod::Gram`] given F^T F already: F becomes the basis F V in place, row block by
/// row block on up to `threads` threads, so no second L x P matrix is allocated.
pub(crate) fn decompose_with_gram(
    mut f: ColumnMajor,
    gram: MatRef<'_, f64>,
    dims: Option<usize>,
    threads: usize,
) -> Result<Decomposition, ModelError> {
    let p = f.ncols();
    let j = kept_dims(p, dims)?;
    if !super::linalg::all_finite(gram) {
        return Err(non_finite());
    }
    let evd = gram
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| ModelError::Numeric(format!("eigen-decomposition: {e:?}")))?;
    let (vecs, vals) = (evd.U(), evd.S().column_vector());
    // Ascending -> descending.
    let v = Mat::from_fn(p, j, |r, c| vecs[(r, p - 1 - c)]);
    let sv: Vec<f64> = (0..j).map(|c| vals[p - 1 - c].max(0.0).sqrt()).collect();

    // F V in place, row block by row block. A finite Gram matrix bounds every entry of F
    // (x^2 <= F^T F diagonal) and so of F V (|V| <= 1): the result is finite.
    let v_rows: Vec<f64> = (0..p)
        .flat_map(|r| (0..j).map(move |c| (r, c)))
        .map(|(r, c)| v[(r, c)])
        .collect();
    let block_peaks = map_parallel_with(threads, row_blocks(&mut f), Vec::new, |tmp, mut cols| {
        rotate_block(&mut cols, &v_rows, j, tmp)
    });
    // The sign convention needs the first entry of largest magnitude: find the first block
    // holding the column's maximum, then the entry within it.
    let mut flip = vec![false; j];
    for (c, flip) in flip.iter_mut().enumerate() {
        let max = block_peaks.iter().map(|b| b[c]).fold(0.0f64, f64::max);
        if let Some(b) = block_peaks.iter().position(|b| b[c] == max) {
            let col = &f.col(c)[b * ROWS..];
            *flip = col
                .iter()
                .find(|x| x.abs() == max)
                .is_some_and(|x| *x < 0.0);
        }
    }
    let v = apply_flips(&mut f, &v, &flip, threads);
    f.truncate_cols(j);
    Ok(assemble(f, v, sv))
}

/// The sign convention's flips: negates the basis columns marked in `flip` (row block by
/// row block on up to `threads` threads) and returns V with the same columns negated.
fn apply_flips(basis: &mut ColumnMajor, v: &Mat<f64>, flip: &[bool], threads: usize) -> Mat<f64> {
    if flip.iter().any(|&x| x) {
        map_parallel_with(
            threads,
            row_blocks(basis),
            || (),
            |_, mut cols| {
                for (col, _) in cols.iter_mut().zip(flip).filter(|(_, f)| **f) {
                    col.iter_mut().for_each(|x| *x = -*x);
                }
            },
        );
    }
    Mat::from_fn(v.nrows(), v.ncols(), |r, c| {
        if flip[c] { -v[(r, c)] } else { v[(r, c)] }
    })
}

/// Rows per block of the in-place passes over F.
const ROWS: usize = 2048;

/// F cut into blocks of [`ROWS`] rows, each as its columns' slices.
fn row_blocks(f: &mut ColumnMajor) -> Vec<Vec<&mut [f64]>> {
    let (nrows, ncols) = (f.nrows(), f.ncols());
    let mut blocks: Vec<Vec<&mut [f64]>> = (0..nrows.div_ceil(ROWS))
        .map(|_| Vec::with_capacity(ncols))
        .collect();
    if nrows == 0 {
        return blocks;
    }
    for col in f.as_mut_slice().chunks_mut(nrows) {
        for (block, part) in blocks.iter_mut().zip(col.chunks_mut(ROWS)) {
            block.push(part);
        }
    }
    blocks
}

/// F^T F of a tall matrix, by vectorised dot products of its columns.
pub(crate) fn gram_of(f: &ColumnMajor) -> Mat<f64> {
    gram_of_columns(f.as_slice(), f.nrows(), f.ncols())
}

/// Rows per slice of [`gram_of_columns`]: a slice of every column stays in the L1 cache
/// while all the column pairs are multiplied.
const GRAM_ROWS: usize = 256;

/// F^T F of the column-major `nrows` x `ncols` matrix in `data`, slice of rows by slice so
/// each column is read from memory once, not once per pair.
pub(crate) fn gram_of_columns(data: &[f64], nrows: usize, ncols: usize) -> Mat<f64> {
    let mut lower = vec![0.0; ncols * ncols];
    for start in (0..nrows).step_by(GRAM_ROWS) {
        let end = (start + GRAM_ROWS).min(nrows);
        let col = |j: usize| &data[j * nrows + start..j * nrows + end];
        for a in 0..ncols {
            for b in 0..=a {
                lower[a * ncols + b] += dot(col(a), col(b));
            }
        }
    }
    Mat::from_fn(ncols, ncols, |a, b| lower[a.max(b) * ncols + a.min(b)])
}

/// The number of kept dimensions, checked against the P available.
fn kept_dims(p: usize, dims: Option<usize>) -> Result<usize, ModelError> {
    if p == 0 {
        return Err(ModelError::Data("nothing to decompose (no people)".into()));
    }
    let j = dims.unwrap_or(p);
    if j == 0 || j > p {
        return Err(ModelError::Config(format!(
            "{j} style dimensions requested but only {p} people"
        )));
    }
    Ok(j)
}

/// The entry of largest magnitude (the first of equals), or None if any entry is not finite.
fn column_peak(col: &[f64]) -> Option<f64> {
    let mut best = 0.0f64;
    for &x in col {
        if !x.is_finite() {
            return None;
        }
        if x.abs() > best.abs() {
            best = x;
        }
    }
    Some(best)
}

fn non_finite() -> ModelError {
    ModelError::Numeric("the decomposition produced non-finite values".into())
}

/// The decomposition of a signed basis and its style coordinates V (row p = person p).
fn assemble(basis: ColumnMajor, v: Mat<f64>, singular_values: Vec<f64>) -> Decomposition {
    let j = v.ncols();
    let styles: Vec<Vec<f64>> = (0..v.nrows())
        .map(|r| (0..j).map(|c| v[(r, c)]).collect())
        .collect();
    let mean = mean_of(&styles, j);
    Decomposition {
        basis,
        styles,
        mean,
        singular_values,
    }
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
    pub d: ColumnMajor,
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
    pub e: ColumnMajor,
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
