//! Face regions for FAP-driven deformation: which side of the mouth each vertex is on, the
//! per-feature-point influence radii, the eyeballs and the head pivot.

use super::super::fapu::FapuDistances;
use crate::face::{FeatureMap, FeaturePoint, Polygons};

/// Which side of the lip line a vertex or a feature point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Above the mouth: upper lip, nose, eyes, brows (also the far side of the head).
    Upper,
    /// Below the mouth: lower lip, chin, jaw, tongue.
    Lower,
    /// The lip corners, which belong to both lips.
    Both,
}

/// The side a feature point's influence is restricted to.
pub(crate) fn point_side(p: FeaturePoint) -> Side {
    match (p.group, p.index) {
        (2, 4) | (2, 5) | (8, 3) | (8, 4) => Side::Both,
        (2, 1) | (2, 3) | (2, 8..=14) | (8, 2) | (8, 7) | (8, 8) | (6, _) => Side::Lower,
        (9, 9) | (9, 11) => Side::Lower,
        _ => Side::Upper,
    }
}

/// Influence radius of a feature point, in mm, from the face's FAPU distances.
pub(crate) fn point_radius(p: FeaturePoint, d: &FapuDistances) -> f64 {
    match (p.group, p.index) {
        (2, 1) => 1.2 * d.mw0,
        (2, 10) => 0.65 * d.mw0,
        (2, _) | (8, _) | (6, _) => 0.42 * d.mw0,
        (3, _) => 1.7 * d.irisd0,
        (4, _) => 0.4 * d.es0,
        (5, _) => 0.6 * d.es0,
        (9, _) => 0.33 * d.es0,
        (10, _) => 0.45 * d.es0,
        _ => 0.4 * d.es0,
    }
}

/// The lip line of the neutral face: a polyline through the right corner, the middle between
/// the lips and the left corner, extended flat beyond the corners.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LipLine {
    /// (x, y) of the corner with the smaller x, the middle, the corner with the larger x.
    pts: [(f64, f64); 3],
    /// Half the mouth width.
    half_width: f64,
}

fn coords(neutral: &[f64], features: &FeatureMap, p: FeaturePoint) -> Option<[f64; 3]> {
    let v = features.vertex(p)?;
    let b = 3 * v;
    (b + 2 < neutral.len()).then(|| [neutral[b], neutral[b + 1], neutral[b + 2]])
}

fn first(neutral: &[f64], features: &FeatureMap, ps: &[(u8, u8)]) -> Option<[f64; 3]> {
    ps.iter()
        .find_map(|&(g, i)| coords(neutral, features, FeaturePoint::new(g, i)))
}

impl LipLine {
    /// The lip line from the inner (else outer) lip corners and middle points, if present.
    pub(crate) fn new(neutral: &[f64], features: &FeatureMap) -> Option<LipLine> {
        let l = first(neutral, features, &[(2, 4), (8, 3)])?;
        let r = first(neutral, features, &[(2, 5), (8, 4)])?;
        let mids: Vec<[f64; 3]> = [(2, 2), (2, 3)]
            .iter()
            .filter_map(|&(g, i)| coords(neutral, features, FeaturePoint::new(g, i)))
            .collect();
        let mids = if mids.is_empty() {
            [(8, 1), (8, 2)]
                .iter()
                .filter_map(|&(g, i)| coords(neutral, features, FeaturePoint::new(g, i)))
                .collect()
        } else {
            mids
        };
        let (xm, ym) = if mids.is_empty() {
            ((l[0] + r[0]) / 2.0, (l[1] + r[1]) / 2.0)
        } else {
            let n = mids.len() as f64;
            (
                (l[0] + r[0]) / 2.0,
                mids.iter().map(|m| m[1]).sum::<f64>() / n,
            )
        };
        let (a, c) = if l[0] <= r[0] { (l, r) } else { (r, l) };
        let half_width = (c[0] - a[0]) / 2.0;
        if !(half_width.is_finite() && half_width > 0.0) {
            return None;
        }
        Some(LipLine {
            pts: [(a[0], a[1]), (xm, ym), (c[0], c[1])],
            half_width,
        })
    }

    /// The line's height at `x`.
    pub(crate) fn y_at(&self, x: f64) -> f64 {
        let [(x0, y0), (x1, y1), (x2, y2)] = self.pts;
        if x <= x0 {
            y0
        } else if x >= x2 {
            y2
        } else if x <= x1 {
            y0 + (y1 - y0) * (x - x0) / (x1 - x0).max(1e-12)
        } else {
            y1 + (y2 - y1) * (x - x1) / (x2 - x1).max(1e-12)
        }
    }

    /// How much influence may cross the lip line at `x`: 0 between the corners, rising
    /// smoothly to 1 half a mouth width beyond them.
    pub(crate) fn crossing(&self, x: f64) -> f64 {
        let u = ((x - self.pts[1].0).abs() - self.half_width) / (0.5 * self.half_width);
        smoothstep(u)
    }
}

/// 0 below 0, 1 above 1, 3u² - 2u³ between.
pub(crate) fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Side of every vertex relative to the lip line (`Upper` everywhere when there is no line).
/// Vertices on the line (within `eps`) take the side of their polygon neighbours' mean height;
/// feature points of a definite side keep that side.
pub(crate) fn vertex_sides(
    neutral: &[f64],
    features: &FeatureMap,
    line: Option<&LipLine>,
    topology: Option<&Polygons>,
    eps: f64,
) -> Vec<Side> {
    let n = neutral.len() / 3;
    let Some(line) = line else {
        return vec![Side::Upper; n];
    };
    let offset = |v: usize| neutral[3 * v + 1] - line.y_at(neutral[3 * v]);
    let mut sides: Vec<Option<Side>> = (0..n)
        .map(|v| {
            let d = offset(v);
            if d > eps {
                Some(Side::Upper)
            } else if d < -eps {
                Some(Side::Lower)
            } else {
                None
            }
        })
        .collect();
    if let Some(polys) = topology {
        let mut sum = vec![0.0f64; n];
        let mut count = vec![0u32; n];
        for poly in polys {
            for (k, &a) in poly.iter().enumerate() {
                let b = poly[(k + 1) % poly.len()];
                let (a, b) = (a as usize, b as usize);
                if a >= n || b >= n || a == b {
                    continue;
                }
                if sides[a].is_none() {
                    sum[a] += offset(b);
                    count[a] += 1;
                }
                if sides[b].is_none() {
                    sum[b] += offset(a);
                    count[b] += 1;
                }
            }
        }
        for v in 0..n {
            if sides[v].is_none() && count[v] > 0 {
                sides[v] = Some(if sum[v] < 0.0 {
                    Side::Lower
                } else {
                    Side::Upper
                });
            }
        }
    }
    let mut sides: Vec<Side> = sides
        .into_iter()
        .map(|s| s.unwrap_or(Side::Upper))
        .collect();
    for (p, fv) in features.iter() {
        let s = point_side(p);
        if s != Side::Both && fv.vertex < n {
            sides[fv.vertex] = s;
        }
    }
    sides
}

/// The head pivot: feature point 7.1 when mapped, else the bounding box's centre in x and z at
/// the chin's height (2.1, else the lowest vertex).
pub(crate) fn head_pivot(neutral: &[f64], features: &FeatureMap) -> [f64; 3] {
    if let Some(p) = coords(neutral, features, FeaturePoint::new(7, 1)) {
        return p;
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in neutral.chunks_exact(3) {
        for k in 0..3 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    if !lo[0].is_finite() {
        return [0.0; 3];
    }
    let y = coords(neutral, features, FeaturePoint::new(2, 1))
        .map(|p| p[1])
        .unwrap_or(lo[1]);
    [(lo[0] + hi[0]) / 2.0, y, (lo[2] + hi[2]) / 2.0]
}

/// Weight with which a vertex at distance `dist` from an eyeball centre turns with the eye:
/// 1 inside 1.02 x radius, 0 beyond 1.08 x radius, smooth between.
pub(crate) fn eye_weight(dist: f64, radius: f64) -> f64 {
    1.0 - smoothstep((dist / radius - 1.02) / 0.06)
}

/// The compact falloff (1 - q²)² for q < 1, else 0: 1 at the centre with zero slope, 9/16
/// at half the radius, reaching 0 with zero slope (C1).
pub(crate) fn falloff(q: f64) -> f64 {
    if q >= 1.0 {
        0.0
    } else {
        let a = 1.0 - q * q;
        a * a
    }
}

/// The jaw: FAP 3 (open_jaw) turns the lower face about a hinge axis parallel to x, by the
/// angle that drops the chin 2.1 by the FAP's displacement; vertices follow with a weight
/// (1 on the lower lip and chin, fading towards the cheeks, the neck and the hinge).
///
/// Hinge: 0.4 ENS0 above the nose bottom 9.15 (else 0.6 MNS0 above the lip line), 1.2 MW0
/// behind the chin. Shared by extraction and deformation so that lower-face FAPs can be
/// measured relative to where the jaw carries each point (as players apply them).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Jaw {
    /// Hinge point (mm).
    pub hinge: [f64; 3],
    line: LipLine,
    chin: [f64; 3],
    mw0: f64,
}

impl Jaw {
    /// The jaw of a neutral face, when it has a chin (2.1) and a lip line.
    pub(crate) fn new(neutral: &[f64], features: &FeatureMap, d: &FapuDistances) -> Option<Jaw> {
        let chin = coords(neutral, features, FeaturePoint::new(2, 1))?;
        let line = LipLine::new(neutral, features)?;
        let hy = match coords(neutral, features, FeaturePoint::new(9, 15)) {
            Some(n) => n[1] + 0.4 * d.ens0,
            None => line.pts[1].1 + 0.6 * d.mns0,
        };
        let hinge = [line.pts[1].0, hy, chin[2] - 1.2 * d.mw0];
        (d.mw0 > 0.0 && chin[1] < hy).then_some(Jaw {
            hinge,
            line,
            chin,
            mw0: d.mw0,
        })
    }

    /// How much a point at `p` follows the jaw; `lower` is 1 below the lip slit, 0 above,
    /// 0.5 at the corners.
    pub(crate) fn weight(&self, p: [f64; 3], lower: f64) -> f64 {
        let (xm, ym) = (self.line.pts[1].0, self.line.y_at(p[0]));
        let hw = self.line.half_width;
        let u = 0.16 * self.mw0;
        let lat = 1.0 - smoothstep(((p[0] - xm).abs() - (hw - 0.5 * u)) / u);
        let vert = smoothstep((ym + 0.08 * self.mw0 - p[1]) / (0.56 * self.mw0));
        let _ = xm;
        let w = lat * lower + (1.0 - lat) * vert;
        w * smoothstep((p[2] - (self.hinge[2] - 0.1 * self.mw0)) / (0.9 * self.mw0))
            * smoothstep((p[1] - (self.chin[1] - 0.52 * self.mw0)) / (0.36 * self.mw0))
    }

    /// The jaw angle (rad) that drops the chin by `drop` mm.
    pub(crate) fn angle(&self, drop: f64) -> f64 {
        let dy = self.chin[1] - self.hinge[1];
        let dz = self.chin[2] - self.hinge[2];
        let r = dy.hypot(dz);
        let psi = dy.atan2(dz);
        psi + ((drop - dy) / r).clamp(-1.0, 1.0).asin()
    }

    /// The displacement of a point at `p` with jaw weight `w` when the jaw turns by the angle
    /// with sine `s` and cosine `c`.
    pub(crate) fn displacement(&self, p: [f64; 3], w: f64, s: f64, c: f64) -> [f64; 3] {
        let y = p[1] - self.hinge[1];
        let z = p[2] - self.hinge[2];
        let ny = y * c - z * s;
        let nz = y * s + z * c;
        [0.0, w * (ny - y), w * (nz - z)]
    }
}

/// The jaw's `lower` argument for a vertex: a feature point's own side, else the vertex side.
pub(crate) fn lower_of(side: Side) -> f64 {
    match side {
        Side::Lower => 1.0,
        Side::Upper => 0.0,
        Side::Both => 0.5,
    }
}
