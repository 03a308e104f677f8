//! The hot loops of synthesis, and [`dispatch`], which compiles a loop body once per
//! instruction set and picks the variant at run time.

/// Defines `$name` calling `$body::<W>` with a multiply-add, in the variant the CPU runs
/// best: W = `$wide` with AVX-512, `$fused` with AVX2+FMA, `$plain` otherwise (the default
/// x86-64 target has only SSE2; elsewhere the plain variant is what the compiler makes of
/// it). W is the body's tile width, chosen per instruction set to fill its registers. The
/// multiply-add closure's types come from the body's signature.
macro_rules! dispatch {
    ($(#[$doc:meta])* $name:ident, ($($arg:ident: $ty:ty),*) -> $ret:ty, $body:ident,
     $wide:literal, $fused:literal, $plain:literal) => {
        $(#[$doc])*
        pub(crate) fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    #[target_feature(enable = "avx512f,avx2,fma")]
                    fn wide($($arg: $ty),*) -> $ret {
                        $body::<$wide>($($arg),*, |a, b, c| a.mul_add(b, c))
                    }
                    // SAFETY: the CPU supports the features `wide` is compiled for.
                    return unsafe { wide($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    #[target_feature(enable = "avx2,fma")]
                    fn fused($($arg: $ty),*) -> $ret {
                        $body::<$fused>($($arg),*, |a, b, c| a.mul_add(b, c))
                    }
                    // SAFETY: the CPU supports the features `fused` is compiled for.
                    return unsafe { fused($($arg),*) };
                }
            }
            $body::<$plain>($($arg),*, |a, b, c| a * b + c)
        }

        /// Test access to every variant of the function of the same name, not only the one
        /// this CPU picks: each body at the width it is compiled with, as plain code.
        #[cfg(test)]
        pub(crate) mod $name {
            /// (label, function): the dispatched one, then the wide, fused and plain bodies.
            pub(crate) const VARIANTS: [(&str, fn($($ty),*) -> $ret); 4] = [
                ("dispatched", super::$name),
                (concat!(stringify!($wide), " fused"), |$($arg),*| {
                    super::$body::<$wide>($($arg),*, |a, b, c| a.mul_add(b, c))
                }),
                (concat!(stringify!($fused), " fused"), |$($arg),*| {
                    super::$body::<$fused>($($arg),*, |a, b, c| a.mul_add(b, c))
                }),
                (concat!(stringify!($plain), " plain"), |$($arg),*| {
                    super::$body::<$plain>($($arg),*, |a, b, c| a * b + c)
                }),
            ];
        }
    };
}

pub(crate) use dispatch;

dispatch!(
    /// out[i] = base[i] + sum_k psi[k] * coef[k * len + i] for i < min(out.len(), len,
    /// base.len()): one synthesised frame in f32.
    synth_frame,
    (out: &mut [f32], base: &[f32], coef: &[f32], psi: &[f32], len: usize) -> (),
    synth_body,
    // Eight registers of accumulators: enough to hide the multiply-add latency.
    128,
    64,
    32
);

/// [`synth_frame`], W values at a time in registers.
#[inline(always)]
fn synth_body<const W: usize>(
    out: &mut [f32],
    base: &[f32],
    coef: &[f32],
    psi: &[f32],
    len: usize,
    fma: impl Fn(f32, f32, f32) -> f32 + Copy,
) {
    let n = out.len().min(len).min(base.len());
    // Rows present in full for the n values (coef may start part-way into row 0).
    let k = match coef.len().checked_sub(n) {
        Some(rest) if len > 0 => psi.len().min(rest / len + 1),
        _ => 0,
    };
    let mut i = 0;
    while i + W <= n {
        synth_tile::<W>(out, base, coef, &psi[..k], len, i, fma);
        i += W;
    }
    // The rest (a feature-point subset is mostly rest) in tiles of 64, 32 and 16 values:
    // each tile's accumulators are independent chains of multiply-adds, so one wider tile
    // runs in the latency of one 16-value tile rather than of several in turn.
    while i + 64 <= n {
        synth_tile::<64>(out, base, coef, &psi[..k], len, i, fma);
        i += 64;
    }
    if i + 32 <= n {
        synth_tile::<32>(out, base, coef, &psi[..k], len, i, fma);
        i += 32;
    }
    if i + 16 <= n {
        synth_tile::<16>(out, base, coef, &psi[..k], len, i, fma);
        i += 16;
    }
    for (j, o) in out[..n].iter_mut().enumerate().skip(i) {
        let mut x = base[j];
        for (kk, &p) in psi[..k].iter().enumerate() {
            x = fma(p, coef[kk * len + j], x);
        }
        *o = x;
    }
}

/// Values i..i+T of [`synth_body`], accumulated in registers.
#[inline(always)]
fn synth_tile<const T: usize>(
    out: &mut [f32],
    base: &[f32],
    coef: &[f32],
    psi: &[f32],
    len: usize,
    i: usize,
    fma: impl Fn(f32, f32, f32) -> f32 + Copy,
) {
    let mut acc = [0.0f32; T];
    let b = &base[i..i + T];
    #[allow(clippy::manual_memcpy)] // element-wise keeps `acc` in registers
    for w in 0..T {
        acc[w] = b[w];
    }
    for (kk, &p) in psi.iter().enumerate() {
        let c = &coef[kk * len + i..kk * len + i + T];
        for w in 0..T {
            acc[w] = fma(p, c[w], acc[w]);
        }
    }
    let o = &mut out[i..i + T];
    #[allow(clippy::manual_memcpy)] // a slice copy would put `acc` in memory
    for w in 0..T {
        o[w] = acc[w];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_matches_the_formula() {
        for (name, run) in synth_frame::VARIANTS {
            for d in [600, 128, 1000, 7, 210, 112, 48] {
                let base: Vec<f32> = (0..d).map(|i| i as f32).collect();
                let coef: Vec<f32> = (0..3 * d).map(|i| (i % 13) as f32).collect();
                let psi = [0.5, -2.0, 0.25];
                let mut f1 = vec![f32::NAN; d];
                run(&mut f1, &base, &coef, &psi, d);
                for i in 0..d {
                    let want = base[i] + 0.5 * coef[i] - 2.0 * coef[d + i] + 0.25 * coef[2 * d + i];
                    assert!((f1[i] - want).abs() < 1e-3, "{name}: d{d} i{i}");
                }
            }
        }
    }
}
