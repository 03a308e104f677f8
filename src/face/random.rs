//! The face layer's one random source: ChaCha8 (rand_chacha) seeded per purpose, with the
//! two draws the built-in face and the synthetic importer use. Every stream is fully
//! determined by its seed, on every platform.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A generator from a seed; different `stream`s give independent sequences (ChaCha's
/// stream parameter).
pub(crate) fn seeded(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A uniform draw in `[lo, hi)`.
pub(crate) fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// A standard normal draw (Box-Muller).
pub(crate) fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_in_range_and_streams_differ() {
        let mut a = seeded(1, 2);
        let mut b = seeded(1, 3);
        let xs: Vec<f64> = (0..2000).map(|_| uniform(&mut a, -1.0, 3.0)).collect();
        assert!(xs.iter().all(|x| (-1.0..3.0).contains(x)));
        assert_ne!(uniform(&mut a, 0.0, 1.0), uniform(&mut b, 0.0, 1.0));
        let m: f64 = (0..2000).map(|_| normal(&mut a)).sum::<f64>() / 2000.0;
        assert!(m.abs() < 0.1);
        let mut c = seeded(1, 2);
        assert_eq!(uniform(&mut c, -1.0, 3.0), xs[0]);
    }
}
