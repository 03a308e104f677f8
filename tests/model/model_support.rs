//! Small deterministic synthetic face data for the model tests: a curved sheet of vertices,
//! person-specific geometry, and nonlinear (rotational plus bulging) expression motion.

#![allow(dead_code)]

use fapstream::face::{Dataset, FeatureMap, FeaturePoint, MeshSequence, Sequence, Units};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Parameters of the synthetic data.
pub struct Synth {
    pub people: usize,
    pub expressions: usize,
    pub frames: usize,
    pub vertices: usize,
    /// Gaussian noise sigma per coordinate, mm.
    pub noise: f64,
}

impl Default for Synth {
    fn default() -> Self {
        Synth {
            people: 4,
            expressions: 2,
            frames: 24,
            vertices: 200,
            noise: 0.01,
        }
    }
}

/// The clean frame of person p, expression e at time t.
pub fn clean_frame(s: &Synth, p: usize, e: usize, t: usize) -> Vec<f64> {
    let pf = p as f64;
    let ef = e as f64;
    let phase = std::f64::consts::TAU * t as f64 / s.frames as f64;
    // Intensity: neutral at t = 0, peak mid-sequence, person-specific tempo skew.
    let skew = 0.15 * (pf - 1.5) / 1.5;
    let u = phase + skew * phase.sin();
    let a = (0.5 - 0.5 * u.cos()).powf(1.5);
    let mut out = Vec::with_capacity(3 * s.vertices);
    for i in 0..s.vertices {
        let fi = i as f64;
        let x0 = 60.0 * ((fi * 0.618).fract() - 0.5);
        let y0 = 80.0 * ((fi * 0.414).fract() - 0.5);
        // Person geometry: width, length and a bump.
        let x = x0 * (1.0 + 0.05 * pf);
        let y = y0 * (1.0 - 0.03 * pf);
        let z =
            30.0 - (x * x + y * y) / 150.0 + (1.0 + 0.3 * pf) * (-(x - 5.0).powi(2) / 200.0).exp();
        // Motion: a jaw-like rotation about the x axis for the lower half, scaled per person,
        // plus an expression-specific bulge.
        let amp = (0.8 + 0.15 * pf) * (1.0 + 0.5 * ef);
        let ang = 0.2 * amp * a * if y < 0.0 { 1.0 } else { 0.2 };
        let (sa, ca) = ang.sin_cos();
        let (yc, zc) = (y - 10.0, z - 20.0);
        let yr = 10.0 + yc * ca - zc * sa;
        let zr = 20.0 + yc * sa + zc * ca;
        let bulge =
            amp * a * a * 2.0 * ((x0 * (0.05 + 0.02 * ef)).sin() + 0.3 * pf * (y0 * 0.04).cos());
        out.extend_from_slice(&[x + 0.5 * bulge * ef, yr, zr + bulge]);
    }
    out
}

/// The dataset (people p0.., expressions e0..), with Gaussian noise of `noise` mm.
pub fn dataset(s: &Synth) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut sequences = Vec::new();
    for p in 0..s.people {
        for e in 0..s.expressions {
            let frames: Vec<Vec<f64>> = (0..s.frames)
                .map(|t| {
                    clean_frame(s, p, e, t)
                        .into_iter()
                        .map(|v| v + s.noise * gauss(&mut rng))
                        .collect()
                })
                .collect();
            sequences.push(Sequence {
                person: format!("p{p}"),
                expression: format!("e{e}"),
                frames: MeshSequence::new(s.vertices, frames).expect("frame sizes"),
            });
        }
    }
    let mut features = FeatureMap::new();
    for (k, v) in [3usize, 10, 50, 77, 120].iter().enumerate() {
        if *v < s.vertices {
            features.insert(FeaturePoint::new(8, k as u8 + 1), *v, k % 2 == 0);
        }
    }
    Dataset {
        units: Units::Millimetres,
        fps: 25.0,
        topology: vec![vec![0, 1, 2], vec![1, 2, 3, 4]],
        features,
        sequences,
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// vRMSE between two flat frames: sqrt(mean over vertices of squared Euclidean distance).
pub fn vrmse(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() / 3;
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n as f64).sqrt()
}

/// Largest absolute difference.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
