//! Per-vertex error metrics: vRMSE and the distribution of per-vertex Euclidean errors,
//! overall and per face region.

use serde::Serialize;

use super::regions::{REGIONS, Region, RegionMap};

/// sqrt(mean over frames and vertices of the squared per-vertex Euclidean distance), in the
/// units of the input (mm). Frames are flat vertex-major; `pred` and `truth` pair up frame by
/// frame. Returns 0 for no vertices. Pairs of unequal length are compared over the shorter.
pub fn vrmse(pred: &[&[f64]], truth: &[&[f64]]) -> f64 {
    let mut sum = 0.0;
    let mut count = 0usize;
    for (p, t) in pred.iter().zip(truth) {
        for (a, b) in p.chunks_exact(3).zip(t.chunks_exact(3)) {
            sum += sq_dist(a, b);
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        (sum / count as f64).sqrt()
    }
}

/// Squared Euclidean distance of two 3-vectors given as slices.
fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz
}

/// Distribution summary of per-vertex errors (mm).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// sqrt(mean squared per-vertex error).
    pub vrmse: f64,
    /// Mean per-vertex error.
    pub mean: f64,
    /// Median per-vertex error.
    pub median: f64,
    /// 95th percentile of per-vertex errors.
    pub p95: f64,
    /// Largest per-vertex error.
    pub max: f64,
    /// Number of per-vertex errors summarised (frames x vertices).
    pub count: usize,
}

impl Summary {
    /// Summarises a list of per-vertex errors (sorted in place).
    pub fn of(errors: &mut [f32]) -> Summary {
        if errors.is_empty() {
            return Summary::default();
        }
        errors.sort_by(|a, b| a.total_cmp(b));
        let n = errors.len();
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for &e in errors.iter() {
            let e = f64::from(e);
            s += e;
            s2 += e * e;
        }
        Summary {
            vrmse: (s2 / n as f64).sqrt(),
            mean: s / n as f64,
            median: percentile(errors, 0.5),
            p95: percentile(errors, 0.95),
            max: f64::from(errors[n - 1]),
            count: n,
        }
    }
}

/// The q-quantile (0..=1) of sorted values by linear interpolation between order statistics.
pub fn percentile(sorted: &[f32], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    let w = pos - lo as f64;
    f64::from(sorted[lo]) * (1.0 - w) + f64::from(sorted[hi]) * w
}

/// Collects per-vertex errors of predicted frames, overall and per region, and the
/// squared-error sums of the current group (a fold) and of the current part of it (one
/// expression of the fold) for per-group and per-part vRMSE.
#[derive(Clone, Debug, Default)]
pub struct ErrorAccumulator {
    all: Vec<f32>,
    by_region: [Vec<f32>; 4],
    group: SquaredErrors,
    part: SquaredErrors,
    groups: Vec<f64>,
    parts: Vec<f64>,
}

/// A running sum of squared per-vertex errors and their count.
#[derive(Clone, Copy, Debug, Default)]
struct SquaredErrors {
    sum: f64,
    count: usize,
}

impl SquaredErrors {
    fn add(&mut self, d2: f64) {
        self.sum += d2;
        self.count += 1;
    }

    /// The root of the mean (None when empty), and the sums cleared.
    fn take_vrmse(&mut self) -> Option<f64> {
        let v = (self.count > 0).then(|| (self.sum / self.count as f64).sqrt());
        *self = SquaredErrors::default();
        v
    }
}

impl ErrorAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one predicted frame against its true frame (flat vertex-major, same length).
    pub fn add_frame(&mut self, pred: &[f64], truth: &[f64], regions: &RegionMap) {
        for (i, (a, b)) in pred.chunks_exact(3).zip(truth.chunks_exact(3)).enumerate() {
            let d2 = sq_dist(a, b);
            self.group.add(d2);
            self.part.add(d2);
            let d = d2.sqrt() as f32;
            self.all.push(d);
            self.by_region[regions.region(i).index()].push(d);
        }
    }

    /// Closes the current part of a group (e.g. one expression of a fold): records its
    /// vRMSE if it has any errors. Its errors stay in the open group.
    pub fn end_part(&mut self) {
        if let Some(v) = self.part.take_vrmse() {
            self.parts.push(v);
        }
    }

    /// Closes the current group (e.g. one fold, all its expressions pooled) and any open
    /// part: records the group's vRMSE, the root of the mean of all its squared errors, if
    /// it has any errors.
    pub fn end_group(&mut self) {
        self.end_part();
        if let Some(v) = self.group.take_vrmse() {
            self.groups.push(v);
        }
    }

    /// vRMSE of each closed group, in order.
    pub fn group_vrmse(&self) -> &[f64] {
        &self.groups
    }

    /// Mean over closed groups of their vRMSE (None when no group was closed).
    pub fn mean_group_vrmse(&self) -> Option<f64> {
        mean(&self.groups)
    }

    /// vRMSE of each closed part, in order.
    pub fn part_vrmse(&self) -> &[f64] {
        &self.parts
    }

    /// Mean over closed parts of their vRMSE (None when no part was closed).
    pub fn mean_part_vrmse(&self) -> Option<f64> {
        mean(&self.parts)
    }

    /// Pooled summary of every error added.
    pub fn summary(&self) -> Summary {
        Summary::of(&mut self.all.clone())
    }

    /// Pooled summary per region, in [`REGIONS`] order.
    pub fn region_summaries(&self) -> Vec<(Region, Summary)> {
        REGIONS
            .iter()
            .map(|&r| (r, Summary::of(&mut self.by_region[r.index()].clone())))
            .collect()
    }
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vrmse_of_a_hand_made_case() {
        // Two vertices with errors 5 (offset (3, 4, 0)) and 0 in one frame: sqrt(25 / 2).
        let truth = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let pred = [3.0, 4.0, 0.0, 1.0, 1.0, 1.0];
        let v = vrmse(&[&pred], &[&truth]);
        assert!((v - (12.5f64).sqrt()).abs() < 1e-12);
    }

    /// A group pools the squared errors of all its parts before the root: two parts with
    /// errors 3 and 4 (one vertex each) give a group vRMSE of sqrt(12.5), not the parts'
    /// mean 3.5.
    #[test]
    fn groups_pool_their_parts() {
        let regions = RegionMap::uniform(1);
        let mut acc = ErrorAccumulator::new();
        acc.add_frame(&[3.0, 0.0, 0.0], &[0.0; 3], &regions);
        acc.end_part();
        acc.add_frame(&[0.0, 4.0, 0.0], &[0.0; 3], &regions);
        acc.end_group();
        assert_eq!(acc.part_vrmse(), &[3.0, 4.0]);
        assert_eq!(acc.mean_part_vrmse(), Some(3.5));
        assert_eq!(acc.group_vrmse(), &[12.5f64.sqrt()]);
        assert_eq!(acc.mean_group_vrmse(), Some(12.5f64.sqrt()));
    }

    #[test]
    fn percentiles_interpolate() {
        let mut e = vec![4.0f32, 1.0, 3.0, 2.0, 0.0];
        let s = Summary::of(&mut e);
        assert_eq!(s.median, 2.0);
        assert!((s.p95 - 3.8).abs() < 1e-6);
        assert_eq!(s.max, 4.0);
        assert!((s.mean - 2.0).abs() < 1e-12);
    }
}
