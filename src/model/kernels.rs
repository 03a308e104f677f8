//! Hot loops of fitting and synthesis, with an AVX2+FMA variant picked at run time (the
//! default x86-64 target has only SSE2).

/// out[k*d + i] += sum_t a[k*n + t] * (y_t[i] - g[i]) over a column block, for every k.
/// `out` must be pre-zeroed; `a` is K x n row-major; `frames` are the n frames used.
pub(crate) fn accumulate_mapping(
    out: &mut [f64],
    a: &[f64],
    k: usize,
    frames: &[&[f64]],
    g: &[f64],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function is compiled for.
            unsafe { accumulate_mapping_avx2(out, a, k, frames, g) };
            return;
        }
    }
    accumulate_mapping_plain(out, a, k, frames, g);
}

macro_rules! accumulate_body {
    ($out:ident, $a:ident, $k:ident, $frames:ident, $g:ident, $fma:expr) => {{
        const BLOCK: usize = 256;
        let d = $g.len();
        let n = $frames.len();
        let mut m = [0.0f64; BLOCK];
        let mut start = 0;
        while start < d {
            let end = (start + BLOCK).min(d);
            let w = end - start;
            let gb = &$g[start..end];
            for (t, f) in $frames.iter().enumerate() {
                for ((mi, y), gv) in m[..w].iter_mut().zip(&f[start..end]).zip(gb) {
                    *mi = y - gv;
                }
                for kk in 0..$k {
                    let c = $a[kk * n + t];
                    let row = &mut $out[kk * d + start..kk * d + end];
                    for (o, mi) in row.iter_mut().zip(&m[..w]) {
                        *o = $fma(c, *mi, *o);
                    }
                }
            }
            start = end;
        }
    }};
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn accumulate_mapping_avx2(out: &mut [f64], a: &[f64], k: usize, frames: &[&[f64]], g: &[f64]) {
    accumulate_body!(out, a, k, frames, g, |c: f64, m: f64, o: f64| c
        .mul_add(m, o))
}

fn accumulate_mapping_plain(out: &mut [f64], a: &[f64], k: usize, frames: &[&[f64]], g: &[f64]) {
    accumulate_body!(out, a, k, frames, g, |c: f64, m: f64, o: f64| o + c * m)
}

/// out[i] = base[i] + sum_k psi[k] * coef[k*len + i] for i < out.len() (f32 synthesis).
pub(crate) fn synth_frame(out: &mut [f32], base: &[f32], coef: &[f32], psi: &[f32], len: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function is compiled for.
            unsafe { synth_frame_avx2(out, base, coef, psi, len) };
            return;
        }
    }
    synth_frame_plain(out, base, coef, psi, len);
}

macro_rules! synth_body {
    ($out:ident, $base:ident, $coef:ident, $psi:ident, $len:ident, $fma:expr) => {{
        const BLOCK: usize = 1024;
        let n = $out.len().min($len).min($base.len());
        let mut start = 0;
        while start < n {
            let end = (start + BLOCK).min(n);
            let o = &mut $out[start..end];
            o.copy_from_slice(&$base[start..end]);
            for (kk, &p) in $psi.iter().enumerate() {
                let row = &$coef[kk * $len + start..kk * $len + end];
                for (x, c) in o.iter_mut().zip(row) {
                    *x = $fma(p, *c, *x);
                }
            }
            start = end;
        }
    }};
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn synth_frame_avx2(out: &mut [f32], base: &[f32], coef: &[f32], psi: &[f32], len: usize) {
    synth_body!(out, base, coef, psi, len, |p: f32, c: f32, x: f32| p
        .mul_add(c, x))
}

fn synth_frame_plain(out: &mut [f32], base: &[f32], coef: &[f32], psi: &[f32], len: usize) {
    synth_body!(out, base, coef, psi, len, |p: f32, c: f32, x: f32| x + p
        * c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_agree() {
        let d = 600;
        let frames: Vec<Vec<f64>> = (0..5)
            .map(|t| (0..d).map(|i| ((i * 7 + t * 3) % 11) as f64).collect())
            .collect();
        let refs: Vec<&[f64]> = frames.iter().map(|f| f.as_slice()).collect();
        let g: Vec<f64> = (0..d).map(|i| (i % 5) as f64).collect();
        let a: Vec<f64> = (0..15).map(|x| x as f64 * 0.1 - 0.7).collect();
        let mut o1 = vec![0.0; 3 * d];
        let mut o2 = vec![0.0; 3 * d];
        accumulate_mapping(&mut o1, &a, 3, &refs, &g);
        accumulate_mapping_plain(&mut o2, &a, 3, &refs, &g);
        for k in 0..3 {
            for i in 0..d {
                let e: f64 = (0..5).map(|t| a[k * 5 + t] * (frames[t][i] - g[i])).sum();
                assert!((o1[k * d + i] - e).abs() < 1e-9);
                assert!((o2[k * d + i] - e).abs() < 1e-9);
            }
        }
        let base: Vec<f32> = (0..d).map(|i| i as f32).collect();
        let coef: Vec<f32> = (0..2 * d).map(|i| (i % 13) as f32).collect();
        let mut f1 = vec![0.0f32; d];
        synth_frame(&mut f1, &base, &coef, &[0.5, -2.0], d);
        for i in 0..d {
            assert!((f1[i] - (base[i] + 0.5 * coef[i] - 2.0 * coef[d + i])).abs() < 1e-3);
        }
    }
}
