//! Conceptual embedding of a sequence on the unit circle (method note §1).

use std::f64::consts::{PI, TAU};

use crate::face::MeshSequence;

/// How the frames of a neutral -> peak -> neutral cycle are placed on the unit circle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Embedding {
    /// theta_t = 2 pi t / T, 0-based (the default).
    #[default]
    Uniform,
    /// theta proportional to the cumulative frame-to-frame distance (the loop closed back to
    /// frame 0), which absorbs tempo changes.
    ArcLength,
    /// Piecewise linear with the frame of largest displacement from frame 0 at pi.
    Peak,
}

impl Embedding {
    /// The command-line spelling: "uniform", "arclength" or "peak".
    pub fn as_str(self) -> &'static str {
        match self {
            Embedding::Uniform => "uniform",
            Embedding::ArcLength => "arclength",
            Embedding::Peak => "peak",
        }
    }

    /// Parses the command-line spelling.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "uniform" => Some(Embedding::Uniform),
            "arclength" | "arc-length" => Some(Embedding::ArcLength),
            "peak" => Some(Embedding::Peak),
            _ => None,
        }
    }
}

/// The angle theta_t in [0, 2 pi) of every frame of `frames`.
pub fn circle_angles(kind: Embedding, frames: &MeshSequence) -> Vec<f64> {
    angles_of(kind, frames.frames())
}

/// [`circle_angles`] on bare flat frames.
pub fn angles_of(kind: Embedding, frames: &[Vec<f64>]) -> Vec<f64> {
    let t_len = frames.len();
    let uniform = || (0..t_len).map(|t| TAU * t as f64 / t_len as f64).collect();
    match kind {
        Embedding::Uniform => uniform(),
        Embedding::ArcLength => {
            let mut cum = Vec::with_capacity(t_len);
            let mut acc = 0.0;
            for t in 0..t_len {
                cum.push(acc);
                let next = &frames[(t + 1) % t_len];
                acc += distance(&frames[t], next);
            }
            if acc <= 0.0 || !acc.is_finite() {
                return uniform();
            }
            cum.into_iter().map(|c| TAU * c / acc).collect()
        }
        Embedding::Peak => {
            if t_len < 2 {
                return uniform();
            }
            let mut peak = 0;
            let mut best = 0.0;
            for (t, f) in frames.iter().enumerate() {
                let d = distance(&frames[0], f);
                if d > best {
                    best = d;
                    peak = t;
                }
            }
            if peak == 0 {
                return uniform();
            }
            let p = peak as f64;
            let rest = (t_len - peak) as f64;
            (0..t_len)
                .map(|t| {
                    let t = t as f64;
                    if t <= p {
                        PI * t / p
                    } else {
                        PI + PI * (t - p) / rest
                    }
                })
                .collect()
        }
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(values: &[f64]) -> Vec<Vec<f64>> {
        values.iter().map(|&v| vec![v, 0.0, 0.0]).collect()
    }

    #[test]
    fn uniform_is_zero_based() {
        let a = angles_of(Embedding::Uniform, &seq(&[0.0, 1.0, 2.0, 1.0]));
        assert_eq!(a, vec![0.0, PI / 2.0, PI, 3.0 * PI / 2.0]);
    }

    #[test]
    fn arclength_follows_distance() {
        // Steps 1, 3, 3, 1 (closing back to frame 0): total 8.
        let a = angles_of(Embedding::ArcLength, &seq(&[0.0, 1.0, 4.0, 1.0]));
        let expect = [0.0, 1.0, 4.0, 7.0].map(|c| TAU * c / 8.0);
        for (x, y) in a.iter().zip(expect) {
            assert!((x - y).abs() < 1e-12);
        }
    }

    #[test]
    fn peak_maps_to_pi() {
        let a = angles_of(Embedding::Peak, &seq(&[0.0, 1.0, 2.0, 5.0, 2.0, 1.0]));
        assert!((a[3] - PI).abs() < 1e-12);
        assert!((a[1] - PI / 3.0).abs() < 1e-12);
        assert!((a[4] - (PI + PI / 3.0)).abs() < 1e-12);
        // A static sequence falls back to uniform.
        let s = angles_of(Embedding::Peak, &seq(&[1.0, 1.0]));
        assert_eq!(s, vec![0.0, PI]);
    }
}
