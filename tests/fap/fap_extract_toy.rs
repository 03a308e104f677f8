//! A small hand-made face for FAP tests: a curved grid of filler vertices plus one vertex per
//! feature point at a known position (mm, MPEG-4 axes). FAPU of this face:
//! IRISD0 = 10, ES0 = 64, ENS0 = 45, MNS0 = 20, MW0 = 50.

#![allow(dead_code)]

use fapstream::face::{FeatureMap, FeaturePoint};

/// (point, x, y, z) of the toy face's feature points.
pub const POINTS: &[((u8, u8), [f64; 3])] = &[
    ((2, 1), [0.0, -105.0, 15.0]),
    ((2, 2), [0.0, -65.0, 21.0]),
    ((2, 3), [0.0, -69.0, 20.0]),
    ((2, 4), [22.0, -67.0, 16.0]),
    ((2, 5), [-22.0, -67.0, 16.0]),
    ((2, 6), [11.0, -65.5, 19.0]),
    ((2, 7), [-11.0, -65.5, 19.0]),
    ((2, 8), [11.0, -68.5, 19.0]),
    ((2, 9), [-11.0, -68.5, 19.0]),
    ((2, 10), [0.0, -92.0, 18.0]),
    ((3, 1), [32.0, 5.0, 22.0]),
    ((3, 2), [-32.0, 5.0, 22.0]),
    ((3, 3), [32.0, -5.0, 22.0]),
    ((3, 4), [-32.0, -5.0, 22.0]),
    ((3, 5), [32.0, 0.0, 20.0]),
    ((3, 6), [-32.0, 0.0, 20.0]),
    ((4, 1), [12.0, 20.0, 25.0]),
    ((4, 2), [-12.0, 20.0, 25.0]),
    ((4, 3), [32.0, 25.0, 24.0]),
    ((4, 4), [-32.0, 25.0, 24.0]),
    ((4, 5), [48.0, 20.0, 15.0]),
    ((4, 6), [-48.0, 20.0, 15.0]),
    ((5, 1), [45.0, -40.0, 10.0]),
    ((5, 2), [-45.0, -40.0, 10.0]),
    ((5, 3), [40.0, -20.0, 15.0]),
    ((5, 4), [-40.0, -20.0, 15.0]),
    ((6, 1), [0.0, -67.0, 5.0]),
    ((6, 2), [0.0, -67.0, -10.0]),
    ((8, 1), [0.0, -60.0, 23.0]),
    ((8, 2), [0.0, -75.0, 22.0]),
    ((8, 3), [25.0, -67.0, 15.0]),
    ((8, 4), [-25.0, -67.0, 15.0]),
    ((8, 5), [12.0, -61.0, 21.0]),
    ((8, 6), [-12.0, -61.0, 21.0]),
    ((8, 7), [12.0, -73.0, 20.0]),
    ((8, 8), [-12.0, -73.0, 20.0]),
    ((9, 1), [15.0, -40.0, 30.0]),
    ((9, 2), [-15.0, -40.0, 30.0]),
    ((9, 3), [0.0, -32.0, 45.0]),
    ((9, 15), [0.0, -45.0, 32.0]),
    ((10, 1), [70.0, 10.0, -30.0]),
    ((10, 2), [-70.0, 10.0, -30.0]),
    ((10, 3), [75.0, -10.0, -40.0]),
    ((10, 4), [-75.0, -10.0, -40.0]),
];

/// The toy face: (neutral flat 3N mm, feature map). Feature points come first (vertex k is
/// `POINTS[k]`), then the filler grid.
pub fn face() -> (Vec<f64>, FeatureMap) {
    let mut flat = Vec::new();
    let mut map = FeatureMap::new();
    for (k, ((g, i), p)) in POINTS.iter().enumerate() {
        flat.extend_from_slice(p);
        map.insert(FeaturePoint::new(*g, *i), k, false);
    }
    let mut y = -115.0;
    while y <= 40.0 {
        let mut x = -80.0;
        while x <= 80.0 {
            // Keep the grid off the lip line so that every vertex has a definite side.
            let yy = if (y + 67.0f64).abs() < 0.5 {
                y + 1.0
            } else {
                y
            };
            flat.extend_from_slice(&[x, yy, 25.0 - x * x / 150.0]);
            x += 5.0;
        }
        y += 5.0;
    }
    (flat, map)
}

/// Index of feature point `g.i` in the toy face.
pub fn vertex(g: u8, i: u8) -> usize {
    POINTS
        .iter()
        .position(|(p, _)| *p == (g, i))
        .expect("toy face point")
}
