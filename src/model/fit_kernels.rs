//! The hot loops of fitting, each compiled three ways and picked at run time by
//! [`dispatch`]: the mapping coefficients of a block of coordinates, the dot products of the
//! Gram matrices, and the in-place rotation of stacked coefficients into a basis.

use super::kernels::dispatch;

dispatch!(
    /// y[r][i] = sum_t a[r * n + t] * (frames[t][i] - g[i]) for every row r of y and
    /// i < g.len(), with n = frames.len(): one block of coordinates of one sequence's
    /// mapping coefficients. a is y.len() x n, row-major; every frame and every row of y
    /// is at least g.len() long; `x` is scratch, grown as needed.
    mapping_block,
    (y: &mut [&mut [f64]], frames: &[&[f64]], g: &[f64], a: &[f64], x: &mut Vec<f64>) -> (),
    mapping_block_body,
    16,
    8,
    8
);

dispatch!(
    /// In place, every row x of the P equal-length columns `cols` becomes x V in its first
    /// `j` columns (V is P x j, row-major in `v`); returns the largest magnitude in each
    /// output column. `tmp` is scratch, grown as needed.
    rotate_block,
    (cols: &mut [&mut [f64]], v: &[f64], j: usize, tmp: &mut Vec<f64>) -> Vec<f64>,
    rotate_block_body,
    16,
    8,
    8
);

dispatch!(
    /// Sum of a[i] * b[i] over the shorter length, accumulated in lanes.
    dot,
    (a: &[f64], b: &[f64]) -> f64,
    dot_body,
    16,
    8,
    8
);

/// How many frames ahead the centring loop prefetches: each frame's segment of a block is
/// short (8 KB for 1,024 coordinates) and far from the next, too short for the hardware
/// prefetcher to ramp up on, so the loop asks for frame t + AHEAD's lines while it centres
/// frame t (measured 5-20% off the fitting pass on a 2-core Xeon VM).
const AHEAD: usize = 2;

/// Asks for the cache lines of `data` ahead of their use (a hint: it never faults).
#[inline(always)]
fn prefetch(data: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    for line in data.chunks(8) {
        // SAFETY: a prefetch reads nothing and cannot fault; the address is in bounds.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                line.as_ptr().cast(),
            )
        };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

/// [`mapping_block`] with W-wide tiles.
#[inline(always)]
fn mapping_block_body<const W: usize>(
    y: &mut [&mut [f64]],
    frames: &[&[f64]],
    g: &[f64],
    a: &[f64],
    x: &mut Vec<f64>,
    fma: impl Fn(f64, f64, f64) -> f64 + Copy,
) {
    let n = frames.len();
    let len = g.len();
    let chunks = len.div_ceil(W);
    if x.len() < chunks * n * W {
        x.resize(chunks * n * W, 0.0);
    }
    // Centre the frames into tiles: tile c holds coordinates c*W.. of every frame, frame
    // after frame, so the multiply below reads memory in order. Each frame is read in
    // order too (the hardware prefetches both); the last tile is padded with zeros.
    let x = &mut x[..chunks * n * W];
    let full = len / W;
    for (t, frame) in frames.iter().enumerate() {
        let (body, rest) = frame[..len].split_at(full * W);
        let (gb, gr) = g.split_at(full * W);
        let ahead = frames.get(t + AHEAD).map(|f| &f[..len]);
        for (c, (src, gc)) in body.chunks_exact(W).zip(gb.chunks_exact(W)).enumerate() {
            if let Some(next) = ahead {
                prefetch(&next[c * W..(c + 1) * W]);
            }
            // Through a local tile, which cannot alias the frame, so this vectorises.
            let mut tile = [0.0f64; W];
            for w in 0..W {
                tile[w] = src[w] - gc[w];
            }
            let at = (c * n + t) * W;
            x[at..at + W].copy_from_slice(&tile);
        }
        if !rest.is_empty() {
            let at = (full * n + t) * W;
            let dst = &mut x[at..at + W];
            dst.fill(0.0);
            for ((d, v), gv) in dst.iter_mut().zip(rest).zip(gr) {
                *d = v - gv;
            }
        }
    }
    // Rows per pass over x: as many accumulators as the registers hold (7 x 2 of 32
    // AVX-512 registers, 6 x 2 of 16 AVX2 ones, 6 x 4 of 32 NEON ones), split evenly.
    let max_rows = if W >= 16 { 7 } else { 6 };
    let k = y.len();
    let mut r = 0;
    while r < k {
        let left = k - r;
        r += match left.div_ceil(left.div_ceil(max_rows)) {
            1 => mapping_rows::<1, W>(y, x, a, n, len, r, fma),
            2 => mapping_rows::<2, W>(y, x, a, n, len, r, fma),
            3 => mapping_rows::<3, W>(y, x, a, n, len, r, fma),
            4 => mapping_rows::<4, W>(y, x, a, n, len, r, fma),
            5 => mapping_rows::<5, W>(y, x, a, n, len, r, fma),
            6 => mapping_rows::<6, W>(y, x, a, n, len, r, fma),
            _ => mapping_rows::<7, W>(y, x, a, n, len, r, fma),
        };
    }
}

/// Rows r0..r0+R of [`mapping_block_body`] from the tiles `x`, one tile at a time in
/// registers; returns R.
#[inline(always)]
fn mapping_rows<const R: usize, const W: usize>(
    y: &mut [&mut [f64]],
    x: &[f64],
    a: &[f64],
    n: usize,
    len: usize,
    r0: usize,
    fma: impl Fn(f64, f64, f64) -> f64 + Copy,
) -> usize {
    let coef: [&[f64]; R] = std::array::from_fn(|r| &a[(r0 + r) * n..(r0 + r + 1) * n]);
    for (c, tile) in x.chunks_exact(n * W).enumerate() {
        let mut acc = [[0.0f64; W]; R];
        for (t, xt) in tile.chunks_exact(W).enumerate() {
            for r in 0..R {
                let cr = coef[r][t];
                for w in 0..W {
                    acc[r][w] = fma(cr, xt[w], acc[r][w]);
                }
            }
        }
        // Constant indices on `acc` only, so it stays in registers.
        let i = c * W;
        if i + W <= len {
            for r in 0..R {
                let out = &mut y[r0 + r][i..i + W];
                #[allow(clippy::manual_memcpy)] // a slice copy would put `acc` in memory
                for w in 0..W {
                    out[w] = acc[r][w];
                }
            }
        } else {
            for r in 0..R {
                let row = acc[r];
                y[r0 + r][i..len].copy_from_slice(&row[..len - i]);
            }
        }
    }
    R
}

/// [`rotate_block`] with W-wide tiles.
#[inline(always)]
fn rotate_block_body<const W: usize>(
    cols: &mut [&mut [f64]],
    v: &[f64],
    j: usize,
    tmp: &mut Vec<f64>,
    fma: impl Fn(f64, f64, f64) -> f64 + Copy,
) -> Vec<f64> {
    let p = cols.len();
    let len = cols.first().map_or(0, |c| c.len());
    if tmp.len() < p * W {
        tmp.resize(p * W, 0.0);
    }
    let rows = &mut tmp[..p * W];
    let mut i = 0;
    while i + W <= len {
        for (q, col) in cols.iter().enumerate() {
            rows[q * W..(q + 1) * W].copy_from_slice(&col[i..i + W]);
        }
        for c in 0..j {
            let mut o = [0.0f64; W];
            for q in 0..p {
                let vq = v[q * j + c];
                let x = &rows[q * W..(q + 1) * W];
                for w in 0..W {
                    o[w] = fma(vq, x[w], o[w]);
                }
            }
            // Constant indices on `o` only, so it stays in registers.
            let out = &mut cols[c][i..i + W];
            #[allow(clippy::manual_memcpy)] // a slice copy would put `o` in memory
            for w in 0..W {
                out[w] = o[w];
            }
        }
        i += W;
    }
    for ii in i..len {
        for (q, col) in cols.iter().enumerate() {
            rows[q] = col[ii];
        }
        for c in 0..j {
            let mut o = 0.0;
            for q in 0..p {
                o = fma(v[q * j + c], rows[q], o);
            }
            cols[c][ii] = o;
        }
    }
    // The peaks from the block just written (still in cache), W lanes at a time with a
    // compare-and-select: f64::max's NaN rules stop it vectorising, and the values are
    // finite.
    (0..j)
        .map(|c| {
            let mut lanes = [0.0f64; W];
            let chunks = cols[c].chunks_exact(W);
            let rest = chunks.remainder();
            for x in chunks {
                for w in 0..W {
                    let a = x[w].abs();
                    lanes[w] = if a > lanes[w] { a } else { lanes[w] };
                }
            }
            let m = lanes.iter().fold(0.0f64, |m, x| m.max(*x));
            rest.iter().fold(m, |m, x| m.max(x.abs()))
        })
        .collect()
}

/// [`dot`] with W lanes.
#[inline(always)]
fn dot_body<const W: usize>(
    a: &[f64],
    b: &[f64],
    fma: impl Fn(f64, f64, f64) -> f64 + Copy,
) -> f64 {
    let mut lanes = [0.0f64; W];
    let (ca, cb) = (a.chunks_exact(W), b.chunks_exact(W));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for w in 0..W {
            lanes[w] = fma(x[w], y[w], lanes[w]);
        }
    }
    let tail = ra.iter().zip(rb).fold(0.0, |s, (x, y)| fma(*x, *y, s));
    lanes.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mapping_block_matches_the_formula() {
        for (name, run) in mapping_block::VARIANTS {
            for (k, len, n) in [(13, 37, 5), (1, 8, 1), (6, 3, 7), (4, 16, 2)] {
                let frames: Vec<Vec<f64>> = (0..n)
                    .map(|t| {
                        (0..len)
                            .map(|i| ((i * 3 + t * 7) % 11) as f64 - 2.0)
                            .collect()
                    })
                    .collect();
                let refs: Vec<&[f64]> = frames.iter().map(|f| f.as_slice()).collect();
                let g: Vec<f64> = (0..len).map(|i| i as f64 * 0.25).collect();
                let a: Vec<f64> = (0..k * n).map(|i| (i % 5) as f64 * 0.5 - 1.0).collect();
                let mut rows = vec![vec![f64::NAN; len]; k];
                let mut y: Vec<&mut [f64]> = rows.iter_mut().map(|r| r.as_mut_slice()).collect();
                // Stale scratch must not leak into the result.
                let mut x = vec![f64::NAN; n * (len + 16)];
                run(&mut y, &refs, &g, &a, &mut x);
                for r in 0..k {
                    for i in 0..len {
                        let want: f64 = (0..n).map(|t| a[r * n + t] * (frames[t][i] - g[i])).sum();
                        assert!(
                            (rows[r][i] - want).abs() < 1e-12,
                            "{name}: k{k} len{len} r{r} i{i}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn rotate_block_matches_the_formula() {
        for (name, run) in rotate_block::VARIANTS {
            for (p, j, len) in [(6, 6, 29), (3, 2, 8), (1, 1, 5)] {
                let orig: Vec<Vec<f64>> = (0..p)
                    .map(|q| {
                        (0..len)
                            .map(|i| ((i * 5 + q * 3) % 7) as f64 - 3.0)
                            .collect()
                    })
                    .collect();
                let v: Vec<f64> = (0..p * j).map(|i| (i % 4) as f64 - 1.5).collect();
                let mut cols = orig.clone();
                let mut refs: Vec<&mut [f64]> = cols.iter_mut().map(|c| c.as_mut_slice()).collect();
                let peaks = run(&mut refs, &v, j, &mut Vec::new());
                for c in 0..j {
                    let mut peak = 0.0f64;
                    for i in 0..len {
                        let want: f64 = (0..p).map(|q| orig[q][i] * v[q * j + c]).sum();
                        assert!((cols[c][i] - want).abs() < 1e-12, "{name}");
                        peak = peak.max(want.abs());
                    }
                    assert_eq!(peaks[c], peak, "{name}");
                }
            }
        }
    }

    #[test]
    fn dot_matches_the_sum() {
        for (name, run) in dot::VARIANTS {
            for n in [0, 5, 21, 40] {
                let a: Vec<f64> = (0..n).map(|i| i as f64).collect();
                let b: Vec<f64> = (0..n).map(|i| 1.0 - i as f64 * 0.5).collect();
                let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
                assert!((run(&a, &b) - want).abs() < 1e-9, "{name} n{n}");
            }
        }
    }
}
