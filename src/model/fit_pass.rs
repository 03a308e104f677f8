//! The fitting pass over the data: every sequence's GRBF mapping coefficients (method note
//! §2) written straight into the stacked matrices F_e that the decomposition needs, with
//! F_e^T F_e summed on the way while each block is still in cache.
//!
//! The work is cut by coordinates, not by sequence: a block of [`BLOCK`] coordinates of
//! every sequence is one task, so a single read of the frames yields the coefficients and
//! the block's share of the Gram matrices (computed while the block is in cache). The
//! blocks are fixed (not derived from the thread count) and their Gram shares are summed
//! in block order, so the fitted model does not depend on how many threads ran.

use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicUsize, Ordering};

use faer::Mat;

use super::bilinear::gram_of_columns;
use super::column_major::ColumnMajor;
use super::fit_kernels::mapping_block;
use super::parallel::map_parallel_pooled;

/// Coordinates per task.
pub(crate) const BLOCK: usize = 1024;

/// What one sequence brings to the fit: the frames it is fitted on, its person's neutral
/// geometry g and the mapping operator A (K x n), so that C^T = (M - g 1^T)^T A^T with the
/// used frames as the columns of M.
pub(crate) struct SequenceFit<'a> {
    /// The used frames, each 3N long.
    pub frames: Vec<&'a [f64]>,
    /// The person's neutral geometry, 3N long.
    pub neutral: &'a [f64],
    /// A = the least-squares operator of the sequence's kept angles, K x frames.len(),
    /// row-major (as the kernel reads it).
    pub operator: &'a [f64],
}

/// One expression's stacked coefficients and their Gram matrix.
pub(crate) struct Stacked {
    /// F_e, L x P with L = K * 3N: column p is the row-major vec of C^{p,e}.
    pub f: ColumnMajor,
    /// F_e^T F_e, P x P.
    pub gram: Mat<f64>,
}

/// Fits `sequences[e][p]` (every person in every expression; `d` = 3N coordinates, `k` =
/// GRBF dimension) on up to `threads` threads and returns F_e and F_e^T F_e per
/// expression, F_e written into `fs[e]` (its old contents dropped, its memory reused; a
/// missing buffer is allocated). The threads' scratch comes from `scratch` and goes back
/// to it, to be reused by the next call (its contents never reach the result).
/// `progress(done, total)` is called from worker threads as blocks finish.
/// Long (about 110 lines): the worker scope, its work split and the scratch hand-back share
/// the borrowed buffers, and the one `unsafe` length-setting after the scope depends on all of
/// them; kept in one function so that argument stays in one place.
pub(crate) fn stacked_coefficients(
    sequences: &[Vec<SequenceFit<'_>>],
    d: usize,
    k: usize,
    threads: usize,
    mut fs: Vec<Vec<f64>>,
    scratch: &mut Vec<Scratch>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Stacked> {
    let ne = sequences.len();
    let np = sequences.first().map_or(0, |row| row.len());
    // F_e is written once, straight into uninitialised capacity: zeroing it first would
    // double the memory traffic of the largest buffers of the fit.
    let len_f = k * d * np;
    fs.resize_with(ne, Vec::new);
    for f in fs.iter_mut() {
        f.clear();
        f.reserve(len_f);
    }
    let n_blocks = d.div_ceil(BLOCK);

    // Hand each block its segments of every F_e: index (e * P + p) * K + j is the part of
    // row j of C^{p,e} that the block covers. The segments partition each F_e.
    let mut tasks: Vec<Vec<&mut [MaybeUninit<f64>]>> = (0..n_blocks)
        .map(|_| Vec::with_capacity(ne * np * k))
        .collect();
    if d > 0 {
        for f in fs.iter_mut() {
            for row in f.spare_capacity_mut()[..len_f].chunks_mut(d) {
                for (task, seg) in tasks.iter_mut().zip(row.chunks_mut(BLOCK)) {
                    task.push(seg);
                }
            }
        }
    }

    let done = AtomicUsize::new(0);
    let n_max = sequences
        .iter()
        .flatten()
        .map(|s| s.frames.len())
        .max()
        .unwrap_or(0);
    // Every scratch is sized before the threads start, pooled ones from a smaller fit
    // included, so none grows during the pass whichever thread takes which block (and a
    // recycling fit allocates nothing here).
    let (x_len, y_len) = (BLOCK * n_max, BLOCK * k * np);
    for s in scratch.iter_mut() {
        s.reserve(x_len, y_len);
    }
    let grams = map_parallel_pooled(
        threads,
        tasks.into_iter().enumerate().collect(),
        scratch,
        || {
            let mut s = Scratch::default();
            s.reserve(x_len, y_len);
            s
        },
        |scratch, (b, mut segs)| {
            let range = b * BLOCK..(b * BLOCK + BLOCK).min(d);
            let len = range.len();
            let mut grams = Vec::with_capacity(ne);
            for (e, row) in sequences.iter().enumerate() {
                // Person p's coefficients, row j at y[(p * K + j) * len..], stay in cache
                // for the Gram matrix before they are stored.
                let y = &mut scratch.y[..np * k * len];
                for (s, yp) in row.iter().zip(y.chunks_exact_mut(k * len)) {
                    let frames: Vec<&[f64]> = s.frames.iter().map(|f| &f[range.clone()]).collect();
                    let mut rows: Vec<&mut [f64]> = yp.chunks_exact_mut(len).collect();
                    mapping_block(
                        &mut rows,
                        &frames,
                        &s.neutral[range.clone()],
                        s.operator,
                        &mut scratch.x,
                    );
                }
                let y = &scratch.y[..np * k * len];
                grams.push(gram_of_columns(y, k * len, np));
                let first = e * np * k;
                for (seg, src) in segs[first..first + np * k]
                    .iter_mut()
                    .zip(y.chunks_exact(len))
                {
                    // (`write_copy_of_slice` needs Rust 1.93; the crate supports 1.89.)
                    for (d, s) in seg.iter_mut().zip(src) {
                        d.write(*s);
                    }
                }
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, n_blocks);
            grams
        },
    );

    let mut out = Vec::with_capacity(ne);
    for (mut f, e) in fs.into_iter().zip(0..) {
        // SAFETY: the segments partition the first len_f elements of the capacity and
        // every block task wrote each of its segments in full (a panicking task would have
        // ended the scope before this point).
        unsafe { f.set_len(len_f) };
        let mut gram = Mat::<f64>::zeros(np, np);
        for block in &grams {
            gram += &block[e];
        }
        out.push(Stacked {
            f: ColumnMajor::new(f, k * d, np).expect("len_f = K * 3N * P"),
            gram,
        });
    }
    out
}

/// One thread's buffers for the pass (1 MB on the benchmark case), kept by a
/// [`Fitter`](super::Fitter) from one fit to the next: the block's frame tiles and every
/// person's coefficients of the block.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Scratch {
    /// Grows the buffers to at least `x` and `y` values (the tiles are grown again by the
    /// kernel if they must be; every value the pass reads it has written first).
    fn reserve(&mut self, x: usize, y: usize) {
        self.x.reserve(x.saturating_sub(self.x.len()));
        if self.y.len() < y {
            self.y.resize(y, 0.0);
        }
    }

    /// Where the buffers are (for tests of reuse).
    #[cfg(test)]
    pub(crate) fn buffers(&self) -> [*const f64; 2] {
        [self.x.as_ptr(), self.y.as_ptr()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocked pass agrees with the plain formula C^T = (M - g 1^T)^T A^T, including a
    /// last block shorter than the others and sequences with different frame counts.
    #[test]
    fn matches_the_direct_product() {
        let d = BLOCK + 37;
        let k = 3;
        let frame = |s: usize, t: usize| -> Vec<f64> {
            (0..d)
                .map(|i| ((i * 7 + t * 13 + s * 29) % 101) as f64 * 0.01 + s as f64)
                .collect()
        };
        let counts = [[5usize, 4], [3, 6]];
        let frames: Vec<Vec<Vec<Vec<f64>>>> = (0..2)
            .map(|e| {
                (0..2)
                    .map(|p| (0..counts[e][p]).map(|t| frame(e * 2 + p, t)).collect())
                    .collect()
            })
            .collect();
        let neutrals: Vec<Vec<f64>> = (0..2).map(|p| frame(10 + p, 0)).collect();
        // A[j, t] row-major, K x frames.
        let op = |e: usize, j: usize, t: usize| (j as f64 + 1.0) * 0.3 - t as f64 * 0.1 + e as f64;
        let ops: Vec<Vec<Vec<f64>>> = (0..2)
            .map(|e| {
                (0..2)
                    .map(|p| {
                        (0..k)
                            .flat_map(|j| (0..counts[e][p]).map(move |t| op(e, j, t)))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let seqs: Vec<Vec<SequenceFit<'_>>> = (0..2)
            .map(|e| {
                (0..2)
                    .map(|p| SequenceFit {
                        frames: frames[e][p].iter().map(|f| f.as_slice()).collect(),
                        neutral: &neutrals[p],
                        operator: &ops[e][p],
                    })
                    .collect()
            })
            .collect();
        let out = stacked_coefficients(&seqs, d, k, 2, Vec::new(), &mut Vec::new(), &|_, _| {});
        for e in 0..2 {
            for p in 0..2 {
                for j in 0..k {
                    for i in [0, 1, BLOCK - 1, BLOCK, d - 1] {
                        let want: f64 = (0..counts[e][p])
                            .map(|t| (frames[e][p][t][i] - neutrals[p][i]) * op(e, j, t))
                            .sum();
                        let got = out[e].f[(j * d + i, p)];
                        assert!((got - want).abs() < 1e-9, "e{e} p{p} j{j} i{i}");
                    }
                }
            }
            let f = out[e].f.as_ref();
            let gram = f.transpose() * f;
            for a in 0..2 {
                for b in 0..2 {
                    let rel = (out[e].gram[(a, b)] - gram[(a, b)]).abs() / gram[(a, a)];
                    assert!(rel < 1e-12);
                }
            }
        }
    }
}
