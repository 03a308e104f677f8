//! The hot loop of synthesis, with an AVX2+FMA variant picked at run time (the
//! default x86-64 target has only SSE2).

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
        let base: Vec<f32> = (0..d).map(|i| i as f32).collect();
        let coef: Vec<f32> = (0..2 * d).map(|i| (i % 13) as f32).collect();
        let mut f1 = vec![0.0f32; d];
        synth_frame(&mut f1, &base, &coef, &[0.5, -2.0], d);
        for i in 0..d {
            assert!((f1[i] - (base[i] + 0.5 * coef[i] - 2.0 * coef[d + i])).abs() < 1e-3);
        }
    }
}
