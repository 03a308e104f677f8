//! Face regions for per-region errors, derived from the dataset's MPEG-4 feature points:
//! a vertex belongs to the mouth, eyes or brows when it lies within a fixed radius of one of
//! that region's feature points on the mean neutral face (the nearest region, relative to its
//! radius, wins), and to the rest otherwise.

use crate::face::{Dataset, FeatureMap, FeaturePoint};

/// A face region.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    /// Lips and mouth corners (feature points 8.x and the inner lip points 2.2-2.9).
    Mouth,
    /// Eyelids and eyes (feature points 3.x).
    Eyes,
    /// Eyebrows (feature points 4.x).
    Brows,
    /// Everything else.
    Rest,
}

/// Every region, in report order.
pub const REGIONS: [Region; 4] = [Region::Mouth, Region::Eyes, Region::Brows, Region::Rest];

impl Region {
    /// Position in [`REGIONS`].
    pub fn index(self) -> usize {
        match self {
            Region::Mouth => 0,
            Region::Eyes => 1,
            Region::Brows => 2,
            Region::Rest => 3,
        }
    }

    /// Lower-case name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Region::Mouth => "mouth",
            Region::Eyes => "eyes",
            Region::Brows => "brows",
            Region::Rest => "rest",
        }
    }

    /// Radius (mm) around the region's feature points.
    pub fn radius_mm(self) -> f64 {
        match self {
            Region::Mouth => MOUTH_RADIUS_MM,
            Region::Eyes | Region::Brows => EYE_BROW_RADIUS_MM,
            Region::Rest => 0.0,
        }
    }

    /// The region a feature point marks, if any.
    pub fn of_point(p: FeaturePoint) -> Option<Region> {
        match p.group {
            8 => Some(Region::Mouth),
            2 if (2..=9).contains(&p.index) => Some(Region::Mouth),
            3 => Some(Region::Eyes),
            4 => Some(Region::Brows),
            _ => None,
        }
    }
}

/// Radius around mouth feature points: the lips span about 50 mm, their points are about
/// 15-25 mm apart, so 12 mm covers the lips and the skin they drag.
pub const MOUTH_RADIUS_MM: f64 = 12.0;
/// Radius around eye and brow feature points (an eye is about 30 mm wide).
pub const EYE_BROW_RADIUS_MM: f64 = 10.0;

/// Vertex -> region.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionMap {
    regions: Vec<Region>,
}

impl RegionMap {
    /// Every vertex in [`Region::Rest`].
    pub fn uniform(n_vertices: usize) -> Self {
        RegionMap {
            regions: vec![Region::Rest; n_vertices],
        }
    }

    /// Regions of `neutral` (flat vertex-major) from the feature points; points whose vertex
    /// is out of range are ignored.
    pub fn from_features(features: &FeatureMap, neutral: &[f64]) -> Self {
        let n = neutral.len() / 3;
        let anchors: Vec<(Region, [f64; 3])> = features
            .iter()
            .filter_map(|(p, v)| {
                let r = Region::of_point(p)?;
                let c = neutral.get(3 * v.vertex..3 * v.vertex + 3)?;
                Some((r, [c[0], c[1], c[2]]))
            })
            .collect();
        let regions = (0..n)
            .map(|i| {
                let x = &neutral[3 * i..3 * i + 3];
                let mut best = (Region::Rest, 1.0f64);
                for (r, a) in &anchors {
                    let d = ((x[0] - a[0]).powi(2) + (x[1] - a[1]).powi(2) + (x[2] - a[2]).powi(2))
                        .sqrt()
                        / r.radius_mm();
                    if d <= best.1 && (d < best.1 || best.0 == Region::Rest) {
                        best = (*r, d);
                    }
                }
                best.0
            })
            .collect();
        RegionMap { regions }
    }

    /// Regions of a dataset: its feature points on the mean of every sequence's first frame.
    pub fn of_dataset(data: &Dataset) -> Self {
        let n = data.n_vertices();
        let mut mean = vec![0.0; 3 * n];
        let mut count = 0usize;
        for s in &data.sequences {
            if s.frames.n_frames() == 0 {
                continue;
            }
            for (m, v) in mean.iter_mut().zip(s.frames.neutral()) {
                *m += v;
            }
            count += 1;
        }
        if count == 0 {
            return RegionMap::uniform(n);
        }
        for m in &mut mean {
            *m /= count as f64;
        }
        RegionMap::from_features(&data.features, &mean)
    }

    /// The region of vertex `i` (Rest when out of range).
    pub fn region(&self, i: usize) -> Region {
        self.regions.get(i).copied().unwrap_or(Region::Rest)
    }

    /// Number of vertices in each region, in [`REGIONS`] order.
    pub fn counts(&self) -> [usize; 4] {
        let mut c = [0; 4];
        for r in &self.regions {
            c[r.index()] += 1;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_region_within_radius() {
        let mut f = FeatureMap::new();
        f.insert(FeaturePoint::new(8, 1), 0, false);
        f.insert(FeaturePoint::new(3, 1), 1, false);
        // v0 mouth point, v1 eye point, v2 5 mm from the mouth, v3 far away.
        let neutral = [
            0.0, 0.0, 0.0, 0.0, 40.0, 0.0, 5.0, 0.0, 0.0, 100.0, 0.0, 0.0,
        ];
        let m = RegionMap::from_features(&f, &neutral);
        assert_eq!(m.region(0), Region::Mouth);
        assert_eq!(m.region(1), Region::Eyes);
        assert_eq!(m.region(2), Region::Mouth);
        assert_eq!(m.region(3), Region::Rest);
        assert_eq!(m.counts(), [2, 1, 0, 1]);
    }
}
