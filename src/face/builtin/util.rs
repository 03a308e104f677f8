//! Small numeric helpers for the built-in face: a deterministic random source, smooth
//! interpolation curves and rotations about an arbitrary axis.

/// A SplitMix64 generator: tiny, fast in debug builds and fully deterministic.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    /// A generator from a seed; different `stream`s give independent sequences.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut r = Rng {
            state: seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15),
            spare: None,
        };
        r.next_u64();
        r
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// A standard normal sample (Box-Muller, both outputs used).
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Fast Gaussian noise for large arrays: draws from a fixed table of 16,384 standard
/// normal samples with indices from a 64-bit LCG seeded by `rng` (cheap even in debug
/// builds; the table is built once).
pub struct FastNormal {
    state: u64,
}

impl FastNormal {
    /// A noise source seeded from `rng`.
    pub fn new(rng: &mut Rng) -> Self {
        FastNormal {
            state: rng.next_u64() | 1,
        }
    }

    /// Adds `sigma` x N(0, 1) noise to every value of `values`.
    pub fn add(&mut self, values: &mut [f64], sigma: f64) {
        static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
        let table = TABLE.get_or_init(|| {
            let mut r = Rng::new(0x0015_E0A1, 3);
            (0..NORMAL_TABLE).map(|_| r.normal()).collect()
        });
        let mut s = self.state;
        for v in values.iter_mut() {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            *v += sigma * table[(s >> 50) as usize];
        }
        self.state = s;
    }
}

/// Size of the [`FastNormal`] table (2^14, indexed by the top 14 bits of the LCG).
const NORMAL_TABLE: usize = 1 << 14;

/// Cubic Hermite `smoothstep` of `x` between `e0` and `e1` (0 below, 1 above).
pub fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A smooth bump: 1 at the centre, 0 from `radius` on (a squared-cosine falloff).
pub fn bump(d: f64, radius: f64) -> f64 {
    if d >= radius {
        0.0
    } else {
        let c = (std::f64::consts::FRAC_PI_2 * d / radius).cos();
        c * c
    }
}

/// Piecewise cubic interpolation through `(x, y)` knots sorted by x (Catmull-Rom
/// tangents), constant beyond the ends.
pub fn curve(knots: &[(f64, f64)], x: f64) -> f64 {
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
pub fn linear(knots: &[(f64, f64)], x: f64) -> f64 {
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
pub fn rotate(p: [f64; 3], pivot: [f64; 3], axis: [f64; 3], angle: f64) -> [f64; 3] {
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
pub fn normalize(v: [f64; 3]) -> [f64; 3] {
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
        let mut r = Rng::new(1, 2);
        let m: f64 = (0..2000).map(|_| r.normal()).sum::<f64>() / 2000.0;
        assert!(m.abs() < 0.1);
    }
}
