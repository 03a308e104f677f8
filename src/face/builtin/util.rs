//! Small numeric helpers for the built-in face: fast Gaussian noise, smooth interpolation
//! curves and rotations about an arbitrary axis.

use rand::RngCore;
use rand_chacha::ChaCha8Rng;

use crate::face::random::{normal, seeded};

/// Fast Gaussian noise for large arrays: draws from a fixed table of 16,384 standard
/// normal samples, four indices from each 64-bit word of the generator (the table is built
/// once; no logarithm per value).
pub(crate) fn add_noise(rng: &mut ChaCha8Rng, values: &mut [f64], sigma: f64) {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        let mut r = seeded(0x0015_E0A1, 3);
        (0..NORMAL_TABLE).map(|_| normal(&mut r)).collect()
    });
    for chunk in values.chunks_mut(4) {
        let bits = rng.next_u64();
        for (k, v) in chunk.iter_mut().enumerate() {
            *v += sigma * table[((bits >> (16 * k)) as usize) & (NORMAL_TABLE - 1)];
        }
    }
}

/// Size of the [`add_noise`] table (2^14, indexed by 14 of each 16 bits of a word).
const NORMAL_TABLE: usize = 1 << 14;

/// Cubic Hermite `smoothstep` of `x` between `e0` and `e1` (0 below, 1 above).
pub(crate) fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A smooth bump: 1 at the centre, 0 from `radius` on (a squared-cosine falloff).
pub(crate) fn bump(d: f64, radius: f64) -> f64 {
    if d >= radius {
        0.0
    } else {
        let c = (std::f64::consts::FRAC_PI_2 * d / radius).cos();
        c * c
    }
}

/// Piecewise cubic interpolation through `(x, y)` knots sorted by x (Catmull-Rom
/// tangents), constant beyond the ends.
pub(crate) fn curve(knots: &[(f64, f64)], x: f64) -> f64 {
    let n = knots.len();
    if n == 0 {
        return 0.0;
    }
    if x <= knots[0].0 {
        return knots[0].1;
    }
    if x >= knots[n - 1].0 {
        return knots[n - 1].1;
    }
    let mut i = 0;
    while i + 1 < n && knots[i + 1].0 < x {
        i += 1;
    }
    let (x0, y0) = knots[i];
    let (x1, y1) = knots[i + 1];
    let h = x1 - x0;
    let slope = |a: usize, b: usize| (knots[b].1 - knots[a].1) / (knots[b].0 - knots[a].0);
    let m0 = if i == 0 {
        slope(0, 1)
    } else {
        slope(i - 1, i + 1)
    };
    let m1 = if i + 2 >= n {
        slope(i, i + 1)
    } else {
        slope(i, i + 2)
    };
    let t = (x - x0) / h;
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0
        + (t3 - 2.0 * t2 + t) * h * m0
        + (-2.0 * t3 + 3.0 * t2) * y1
        + (t3 - t2) * h * m1
}

/// Piecewise-linear interpolation through knots sorted by x, constant beyond the ends.
pub(crate) fn linear(knots: &[(f64, f64)], x: f64) -> f64 {
    let n = knots.len();
    if n == 0 {
        return 0.0;
    }
    if x <= knots[0].0 {
        return knots[0].1;
    }
    for w in knots.windows(2) {
        if x <= w[1].0 {
            let t = (x - w[0].0) / (w[1].0 - w[0].0);
            return w[0].1 + t * (w[1].1 - w[0].1);
        }
    }
    knots[n - 1].1
}

/// Rotates `p` about the axis through `pivot` with unit direction `axis` by `angle` radians
/// (right-hand rule, Rodrigues' formula).
pub(crate) fn rotate(p: [f64; 3], pivot: [f64; 3], axis: [f64; 3], angle: f64) -> [f64; 3] {
    let v = [p[0] - pivot[0], p[1] - pivot[1], p[2] - pivot[2]];
    let (s, c) = angle.sin_cos();
    let k = axis;
    let cross = [
        k[1] * v[2] - k[2] * v[1],
        k[2] * v[0] - k[0] * v[2],
        k[0] * v[1] - k[1] * v[0],
    ];
    let dot = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
    let mut out = [0.0; 3];
    for i in 0..3 {
        out[i] = pivot[i] + v[i] * c + cross[i] * s + k[i] * dot * (1.0 - c);
    }
    out
}

/// `v / |v|` (returns `v` unchanged when it is zero).
pub(crate) fn normalize(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if n == 0.0 {
        v
    } else {
        [v[0] / n, v[1] / n, v[2] / n]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_hits_knots_and_rotation_keeps_distance() {
        let k = [(0.0, 1.0), (1.0, 3.0), (3.0, 2.0)];
        assert!((curve(&k, 1.0) - 3.0).abs() < 1e-12);
        assert!((linear(&k, 2.0) - 2.5).abs() < 1e-12);
        let p = rotate(
            [1.0, 0.0, 0.0],
            [0.0; 3],
            [0.0, 0.0, 1.0],
            std::f64::consts::FRAC_PI_2,
        );
        assert!((p[0]).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        let mut v = vec![0.0; 4001];
        add_noise(&mut seeded(1, 2), &mut v, 2.0);
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt();
        assert!(m.abs() < 0.2 && (sd - 2.0).abs() < 0.2, "mean {m}, sd {sd}");
    }
}
