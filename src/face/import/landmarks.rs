//! 68-point (ibug / Multi-PIE) landmarks -> MPEG-4 feature points, plus geometric placement
//! of the feature points the landmarks lack (marked `estimated`).
//!
//! Landmarks are numbered 1..=68 as in the ibug markup (1-17 jaw line from the face's right,
//! 18-22 right brow outer -> inner, 23-27 left brow inner -> outer, 28-31 nose bridge to tip,
//! 32-36 nose bottom right -> left, 37-42 right eye, 43-48 left eye, 49-60 outer lips,
//! 61-68 inner lips). "Left" is the face's own left (+x).

use std::collections::BTreeMap;

use crate::face::features::{FeatureMap, FeaturePoint};

/// Landmarks that are MPEG-4 feature points themselves: (ibug number, feature point).
pub(crate) const IBUG_TO_FDP: &[(u8, (u8, u8))] = &[
    (9, (2, 1)),
    (18, (4, 6)),
    (20, (4, 4)),
    (22, (4, 2)),
    (23, (4, 1)),
    (25, (4, 3)),
    (27, (4, 5)),
    (31, (9, 3)),
    (32, (9, 2)),
    (34, (9, 15)),
    (36, (9, 1)),
    (37, (3, 12)),
    (40, (3, 8)),
    (43, (3, 11)),
    (46, (3, 7)),
    (49, (8, 4)),
    (51, (8, 9)),
    (52, (8, 1)),
    (53, (8, 10)),
    (55, (8, 3)),
    (58, (8, 2)),
    (61, (2, 5)),
    (62, (2, 7)),
    (63, (2, 2)),
    (64, (2, 6)),
    (65, (2, 4)),
    (66, (2, 8)),
    (67, (2, 3)),
    (68, (2, 9)),
];

/// Feature points placed at the mesh vertex nearest the midpoint (or centroid) of landmarks.
pub(crate) const FDP_FROM_LANDMARK_MEANS: &[((u8, u8), &[u8])] = &[
    ((3, 1), &[44, 45]),
    ((3, 2), &[38, 39]),
    ((3, 3), &[47, 48]),
    ((3, 4), &[41, 42]),
    ((3, 5), &[43, 44, 45, 46, 47, 48]),
    ((3, 6), &[37, 38, 39, 40, 41, 42]),
    ((8, 5), &[53, 54]),
    ((8, 6), &[50, 51]),
    ((8, 7), &[56, 57]),
    ((8, 8), &[59, 60]),
];

/// Vertex lookups on a neutral mesh.
pub(crate) struct Geometry<'a> {
    flat: &'a [f64],
}

impl<'a> Geometry<'a> {
    /// Geometry of a flat vertex-major mesh.
    pub(crate) fn new(flat: &'a [f64]) -> Self {
        Geometry { flat }
    }

    /// Vertex `i`.
    pub(crate) fn v(&self, i: usize) -> [f64; 3] {
        [self.flat[3 * i], self.flat[3 * i + 1], self.flat[3 * i + 2]]
    }

    fn len(&self) -> usize {
        self.flat.len() / 3
    }

    /// The vertex nearest `p`, skipping `exclude`.
    pub(crate) fn nearest(&self, p: [f64; 3], exclude: &[usize]) -> usize {
        let mut best = (f64::INFINITY, 0);
        for i in 0..self.len() {
            if exclude.contains(&i) {
                continue;
            }
            let v = self.v(i);
            let d = (v[0] - p[0]).powi(2) + (v[1] - p[1]).powi(2) + (v[2] - p[2]).powi(2);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// The front-most vertex (largest z) within `radius` of `(x, y)` in the image plane;
    /// the nearest in the plane when none is that close.
    pub(crate) fn surface(&self, x: f64, y: f64, radius: f64) -> usize {
        let mut front = (f64::NEG_INFINITY, None);
        let mut near = (f64::INFINITY, 0);
        for i in 0..self.len() {
            let v = self.v(i);
            let d = (v[0] - x).powi(2) + (v[1] - y).powi(2);
            if d < near.0 {
                near = (d, i);
            }
            if d <= radius * radius && v[2] > front.0 {
                front = (v[2], Some(i));
            }
        }
        front.1.unwrap_or(near.1)
    }

    /// The mean of vertices `idx`.
    pub(crate) fn mean(&self, idx: &[usize]) -> [f64; 3] {
        let mut m = [0.0; 3];
        for &i in idx {
            let v = self.v(i);
            for k in 0..3 {
                m[k] += v[k] / idx.len() as f64;
            }
        }
        m
    }

    /// The most forward vertex on the midline between heights `y_lo` and `y_hi`.
    pub(crate) fn midline_front(&self, y_lo: f64, y_hi: f64, half_width: f64) -> Option<usize> {
        (0..self.len())
            .filter(|&i| {
                let v = self.v(i);
                v[0].abs() <= half_width && v[1] >= y_lo && v[1] <= y_hi
            })
            .max_by(|&a, &b| self.v(a)[2].total_cmp(&self.v(b)[2]))
    }
}

fn fp(p: (u8, u8)) -> FeaturePoint {
    FeaturePoint::new(p.0, p.1)
}

/// Feature points from 68-point landmarks (`landmarks`: ibug number -> vertex) on the neutral
/// `mean`. Direct landmark points are exact; the rest are placed geometrically and marked
/// estimated. `ears` also places 10.1-10.4 (only for meshes that have ears).
pub(crate) fn features_from_landmarks(
    mean: &[f64],
    landmarks: &BTreeMap<u8, usize>,
    ears: bool,
) -> FeatureMap {
    let g = Geometry::new(mean);
    let mut map = FeatureMap::new();
    for &(lm, p) in IBUG_TO_FDP {
        if let Some(&v) = landmarks.get(&lm) {
            map.insert(fp(p), v, false);
        }
    }
    for &(p, lms) in FDP_FROM_LANDMARK_MEANS {
        let idx: Vec<usize> = lms
            .iter()
            .filter_map(|l| landmarks.get(l).copied())
            .collect();
        if idx.len() == lms.len() {
            map.insert(fp(p), g.nearest(g.mean(&idx), &[]), true);
        }
    }
    let at = |map: &FeatureMap, g: u8, i: u8| map.vertex(FeaturePoint::new(g, i));
    // Inner lip corners when the landmarks lack them (SFM has no 61 and 65): 70 % of the
    // way from the inner-lip middle of the side to the outer corner.
    for (corner, outer, up, down) in [((2, 4), (8, 3), 64, 66), ((2, 5), (8, 4), 62, 68)] {
        if map.get(fp(corner)).is_some() {
            continue;
        }
        let (Some(o), Some(&u), Some(&d)) = (
            at(&map, outer.0, outer.1),
            landmarks.get(&up),
            landmarks.get(&down),
        ) else {
            continue;
        };
        let mid = g.mean(&[u, d]);
        let ov = g.v(o);
        let target = [0, 1, 2].map(|k| 0.7 * ov[k] + 0.3 * mid[k]);
        map.insert(fp(corner), g.nearest(target, &[o]), true);
    }
    let (Some(r_out), Some(l_out)) = (at(&map, 3, 12), at(&map, 3, 7)) else {
        return map;
    };
    let eye_w = (g.v(l_out)[0] - g.v(r_out)[0]).abs();
    let radius = 0.08 * eye_w;
    // Chin boss 2.10: most forward midline vertex in the lower half between lip and chin.
    if let (Some(chin), Some(lip)) = (at(&map, 2, 1), at(&map, 8, 2)) {
        let (y0, y1) = (g.v(chin)[1], g.v(lip)[1]);
        if let Some(v) = g.midline_front(y0, y0 + 0.5 * (y1 - y0), 0.03 * eye_w) {
            map.insert(FeaturePoint::new(2, 10), v, true);
        }
    }
    // Cheeks 5.1/5.2: halfway (in x) between mouth corner and outer eye corner, at mouth
    // corner height. Cheekbones 5.3/5.4: halfway between pupil and outer eye corner, 35 %
    // of the way up from the nose tip to the pupil.
    for (mouth, eye_out, pupil, cheek, bone) in
        [((8, 3), l_out, (3, 5), 1, 3), ((8, 4), r_out, (3, 6), 2, 4)]
    {
        if let Some(m) = at(&map, mouth.0, mouth.1) {
            let (mv, ev) = (g.v(m), g.v(eye_out));
            let v = g.surface(0.5 * (mv[0] + ev[0]), mv[1], radius);
            map.insert(FeaturePoint::new(5, cheek), v, true);
        }
        if let (Some(p), Some(tip)) = (at(&map, pupil.0, pupil.1), at(&map, 9, 3)) {
            let (pv, ev, tv) = (g.v(p), g.v(eye_out), g.v(tip));
            let y = tv[1] + 0.35 * (pv[1] - tv[1]);
            let v = g.surface(0.5 * (pv[0] + ev[0]), y, radius);
            map.insert(FeaturePoint::new(5, bone), v, true);
        }
    }
    if ears {
        place_ears(&g, &mut map);
    }
    map
}

/// Ears: the vertices sticking out beyond 90 % of the mesh's largest |x| on each side form
/// the ear; its highest vertex is 10.1/10.2, its rearmost 10.3/10.4, its lowest 10.5/10.6.
fn place_ears(g: &Geometry<'_>, map: &mut FeatureMap) {
    let n = g.len();
    for (sign, top, back, lobe) in [(1.0, 1, 3, 5), (-1.0, 2, 4, 6)] {
        let xmax = (0..n)
            .map(|i| sign * g.v(i)[0])
            .fold(f64::NEG_INFINITY, f64::max);
        let ear: Vec<usize> = (0..n).filter(|&i| sign * g.v(i)[0] >= 0.9 * xmax).collect();
        let pick = |key: &dyn Fn(usize) -> f64| {
            ear.iter()
                .copied()
                .max_by(|&a, &b| key(a).total_cmp(&key(b)))
        };
        if let Some(v) = pick(&|i| g.v(i)[1]) {
            map.insert(FeaturePoint::new(10, top), v, true);
        }
        if let Some(v) = pick(&|i| -g.v(i)[2]) {
            map.insert(FeaturePoint::new(10, back), v, true);
        }
        if let Some(v) = pick(&|i| -g.v(i)[1]) {
            map.insert(FeaturePoint::new(10, lobe), v, true);
        }
    }
}
