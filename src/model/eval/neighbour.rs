//! Neighbour-interpolation baseline for held-out frames (method note §6 b): a held-out frame
//! is predicted as the average of the frames before and after it (cyclically, since the last
//! frame of a neutral -> peak -> neutral cycle sits next to the first).

/// The held-out rule of protocol (b): frame t of T is left out when t mod 4 == 2.
pub fn is_heldout(t: usize, _frames: usize) -> bool {
    t % 4 == 2
}

/// The average of frames t - 1 and t + 1 (indices taken modulo the frame count).
/// `frames` must be non-empty.
pub fn interpolate(frames: &[Vec<f64>], t: usize) -> Vec<f64> {
    let n = frames.len();
    let prev = &frames[(t + n - 1) % n];
    let next = &frames[(t + 1) % n];
    prev.iter().zip(next).map(|(a, b)| 0.5 * (a + b)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averages_neighbours_cyclically() {
        let f = vec![vec![0.0], vec![2.0], vec![4.0]];
        assert_eq!(interpolate(&f, 1), vec![2.0]);
        assert_eq!(interpolate(&f, 2), vec![1.0]);
        assert!(is_heldout(6, 8) && !is_heldout(5, 8));
    }
}
