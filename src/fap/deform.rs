//! FAP-driven deformation, the inverse of extraction: a FAP frame moves a neutral mesh, for
//! re-synthesis as in the paper's Fig. 3(b) and for playing any `.fap` file on the built-in
//! face or a dataset's mesh.
//!
//! **Translation FAPs.** Each FAP moves its feature point by `value × unit` along
//! `sign × axis`. For each axis separately, the feature points driven along that axis are the
//! centres `f_j` of a displacement field `d(x) = E(x) Σ_j λ_j(x) D_j`, where `D_j` is centre
//! `j`'s target displacement, `φ_j(x) = g_j(x) W(|x - f_j| / r_j)` is a compact
//! falloff `W(q) = (1 - q²)²` (q < 1) with a per-region radius `r_j` (jaw 1.2 MW0, chin
//! 0.65 MW0, lips and tongue 0.42 MW0, eyelids 1.7 IRISD0, brows 0.4 ES0, cheeks 0.6 ES0, nose
//! 0.33 ES0, ears 0.45 ES0; all times [`DeformOptions::radius_scale`]) gated by the lip
//! segmentation `g_j`, the weights
//! `λ_j ∝ φ_j / |x - f_j|²` are normalised to sum to 1 (Shepard weights: one-hot at a
//! centre), and the envelope `E(x) = 1 - Π_j (1 - φ_j(x))` is 1 at every centre and fades to 0
//! beyond every radius. So each driven component of a feature point lands exactly where its
//! FAP says, every vertex moves by a convex combination of nearby targets (no overshoot, no
//! ripples), and components no FAP drives (e.g. the x of 2.2) follow their neighbours. A
//! feature point whose FAP is absent from the frame stays at neutral (as in players: a
//! masked-off FAP is 0). The field is linear in the targets; its sparse weights are
//! precomputed.
//!
//! **Lip segmentation.** `g_j` keeps the lips apart: the lip line runs through the inner lip
//! corners and the middle between the lips; points of the lower lip, chin, jaw and tongue act
//! only below it, points of the upper lip, nose, eyes and brows only above it, the corners on
//! both. The restriction fades out half a mouth width beyond the corners so that the cheeks
//! stay continuous. Vertices on the line take the side of their polygon neighbours.
//!
//! **Jaw.** FAP 3 (open_jaw) turns the lower face about a hinge axis parallel to x (0.4 ENS0
//! above the nose bottom 9.15, 1.2 MW0 behind the chin), by the angle that drops 2.1 by the
//! FAP's value; the lower lip and chin follow fully, the cheeks beyond the mouth corners
//! partly (fading across the lip line), the neck and the region near the hinge fade out.
//! The other lower-face FAPs then add to where the jaw carried their points (extraction
//! measures them that way, see [`super::extract`]).
//!
//! **Rotations.** Eyeballs (23-28) turn rigidly (`R = Ry(yaw) Rx(pitch)`, then thrust along
//! +z): when the topology shows the pupil on a separate small part (an eyeball mesh), that
//! whole part turns about its centroid (use `extract::eyeball_centres` for the extractor);
//! otherwise the vertices within about one eyeball radius (default 0.19 ES0) of a centre
//! that far behind the pupil turn about it. The head (48-50) turns about 7.1 (else the bounding
//! box centre at chin height) by `Ry(yaw) Rx(pitch) Rz(roll)`, returned as a face -> world pose
//! ([`FapDeformer::head_pose`]) and applied to the vertices only with
//! [`DeformOptions::bake_head_pose`]. Tongue roll (47) and pupil dilation (29/30) do nothing.
//!
//! **Missing FAPs.** With [`DeformOptions::fill_lips`] an inner-lip FAP absent from the frame
//! takes its outer-lip counterpart's value and vice versa (4-13 <-> 51-60); with
//! [`DeformOptions::fill_twins`] a left/right FAP absent takes its twin's value.

mod build;
pub(crate) mod regions;

use fapstream_protocol::FapValues;
use nalgebra::{Matrix4, Point3, Translation3, Vector3};

use regions::Jaw;
pub use regions::Side;

use super::extract::{EyeMode, LipReference, rotation_yxz};
use super::fapu::{AU_RAD, Fapu, FapuError};
use super::table::FAPS;
use crate::face::{FeatureMap, Polygons};

/// Options of a [`FapDeformer`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeformOptions {
    /// Multiplies every influence radius.
    pub radius_scale: f64,
    /// Keep the upper and lower lip apart (see the module doc).
    pub segment_lips: bool,
    /// Inner-lip FAPs stand in for missing outer-lip ones and vice versa.
    pub fill_lips: bool,
    /// A missing left/right FAP takes its twin's value.
    pub fill_twins: bool,
    /// Apply the head rotation (48-50) to the vertices (else only [`FapDeformer::head_pose`]).
    pub bake_head_pose: bool,
    /// [`LipReference::Jaw`]: FAP 3 turns the jaw about its hinge and lower-face FAPs add to
    /// where the jaw carries their points; [`LipReference::Neutral`]: every FAP moves its
    /// points from neutral. Must match the extraction's
    /// [`ExtractOptions::lip_reference`](super::extract::ExtractOptions::lip_reference).
    pub lip_reference: LipReference,
    /// Eyeball rotation (as in extraction).
    pub eyes: EyeMode,
    /// Eyeball radius in mm (default: 0.19 x ES0).
    pub eyeball_radius: Option<f64>,
}

impl Default for DeformOptions {
    fn default() -> Self {
        DeformOptions {
            radius_scale: 1.0,
            segment_lips: true,
            fill_lips: true,
            fill_twins: false,
            bake_head_pose: false,
            lip_reference: LipReference::Jaw,
            eyes: EyeMode::Auto,
            eyeball_radius: None,
        }
    }
}

/// Why a deformer could not be built or a frame not deformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeformError {
    /// The neutral face and its feature points are unusable: not xyz triples, a feature
    /// point off the mesh, or FAPU that cannot be measured.
    #[error("the neutral face")]
    Fapu(#[from] FapuError),
    /// The output buffer has the wrong length.
    #[error("output buffer has {got} values, expected {expected}")]
    OutputLength {
        /// Its length.
        got: usize,
        /// 3 x the vertex count.
        expected: usize,
    },
}

/// A feature point driven along one axis, and the FAPs that drive it there.
#[derive(Clone, Debug)]
struct Centre {
    vertex: usize,
    /// (FAP number - 1, mm per FAP unit along the axis, sign included).
    terms: Vec<(usize, f64)>,
}

/// The displacement field of one axis.
#[derive(Clone, Debug)]
struct Field {
    axis: usize,
    centres: Vec<Centre>,
    /// Sparse weights: per influenced vertex, its entries `starts[k]..starts[k+1]`.
    rows: Vec<u32>,
    starts: Vec<u32>,
    cols: Vec<u32>,
    weights: Vec<f64>,
}

/// One eyeball.
#[derive(Clone, Debug)]
struct EyeRig {
    centre: [f64; 3],
    yaw: usize,
    pitch: usize,
    thrust: usize,
    es_unit: f64,
    /// (vertex, weight)
    vertices: Vec<(u32, f64)>,
}

/// Moves a neutral mesh by FAP frames. See the module doc.
#[derive(Clone, Debug)]
pub struct FapDeformer {
    neutral: Vec<f64>,
    fields: Vec<Field>,
    eyes: Vec<EyeRig>,
    pivot: [f64; 3],
    sides: Vec<Side>,
    /// The jaw and the (vertex, weight) list that follows it.
    jaw: Option<(Jaw, Vec<(u32, f64)>)>,
    fapu: Fapu,
    opts: DeformOptions,
}

const INNER_OUTER: [(usize, usize); 10] = [
    (4, 51),
    (5, 52),
    (6, 53),
    (7, 54),
    (8, 55),
    (9, 56),
    (10, 57),
    (11, 58),
    (12, 59),
    (13, 60),
];

/// `values` with missing inner/outer lip FAPs and (optionally) missing left/right twins filled
/// in from their counterparts.
pub fn complete(values: &FapValues, lips: bool, twins: bool) -> FapValues {
    let mut out = *values;
    if lips {
        for (i, o) in INNER_OUTER {
            match (values.get(i), values.get(o)) {
                (Some(v), None) => out.set(o, v),
                (None, Some(v)) => out.set(i, v),
                _ => {}
            }
        }
    }
    if twins {
        let snapshot = out;
        for info in FAPS.iter().skip(2) {
            let n = usize::from(info.number);
            if let Some(t) = info.twin
                && snapshot.get(n).is_none()
                && let Some(v) = snapshot.get(usize::from(t))
            {
                out.set(n, v);
            }
        }
    }
    out
}

impl FapDeformer {
    /// A deformer for the face whose neutral frame is `neutral` (flat 3N mm), measuring its
    /// FAPU there. `topology` (the mesh's polygons) resolves vertices on the lip line.
    pub fn new(
        neutral: &[f64],
        features: &FeatureMap,
        topology: Option<&Polygons>,
        opts: DeformOptions,
    ) -> Result<Self, DeformError> {
        let fapu = Fapu::from_neutral(neutral, features)?;
        Self::with_fapu(neutral, features, topology, fapu, opts)
    }

    /// A deformer with given FAPU (e.g. to replay a stream measured on another face as is).
    pub fn with_fapu(
        neutral: &[f64],
        features: &FeatureMap,
        topology: Option<&Polygons>,
        fapu: Fapu,
        opts: DeformOptions,
    ) -> Result<Self, DeformError> {
        build::build(neutral, features, topology, fapu, opts)
    }

    /// The neutral face (flat 3N mm).
    pub fn neutral(&self) -> &[f64] {
        &self.neutral
    }

    /// The number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.neutral.len() / 3
    }

    /// The FAPU in use.
    pub fn fapu(&self) -> &Fapu {
        &self.fapu
    }

    /// The side of the lip line vertex `v` was assigned to (`None` out of range).
    pub fn side(&self, v: usize) -> Option<Side> {
        self.sides.get(v).copied()
    }

    /// The head rotation pivot (mm).
    pub fn pivot(&self) -> [f64; 3] {
        self.pivot
    }

    /// The deformed face for `values` (flat 3N mm).
    pub fn deform(&self, values: &FapValues) -> Vec<f64> {
        let mut out = vec![0.0; self.neutral.len()];
        self.write(values, &mut out);
        out
    }

    /// Writes the deformed face for `values` into `out` (flat 3N mm).
    pub fn deform_into(&self, values: &FapValues, out: &mut [f64]) -> Result<(), DeformError> {
        if out.len() != self.neutral.len() {
            return Err(DeformError::OutputLength {
                got: out.len(),
                expected: self.neutral.len(),
            });
        }
        self.write(values, out);
        Ok(())
    }

    /// The head pose (face -> world) of FAPs 48-50 about the pivot; `None` when the frame
    /// sets none of them.
    pub fn head_pose(&self, values: &FapValues) -> Option<Matrix4<f64>> {
        let [p, y, r] = [48, 49, 50].map(|f| values.get(f));
        if p.is_none() && y.is_none() && r.is_none() {
            return None;
        }
        let a = |v: Option<i32>| f64::from(v.unwrap_or(0)) * AU_RAD;
        let rot = rotation_yxz(a(p), a(y), a(r));
        let c = Vector3::from(self.pivot);
        let m = Translation3::from(c).to_homogeneous()
            * rot.to_homogeneous()
            * Translation3::from(-c).to_homogeneous();
        Some(m)
    }

    fn write(&self, values: &FapValues, out: &mut [f64]) {
        let values = complete(values, self.opts.fill_lips, self.opts.fill_twins);
        out.copy_from_slice(&self.neutral);
        if let Some((jaw, list)) = &self.jaw
            && let Some(v3) = values.get(3)
        {
            let drop = f64::from(v3) * self.fapu.unit(super::table::FapuKind::Mns);
            let (s, c) = jaw.angle(drop).sin_cos();
            for &(u, w) in list {
                let b = 3 * u as usize;
                let p = [self.neutral[b], self.neutral[b + 1], self.neutral[b + 2]];
                let d = jaw.displacement(p, w, s, c);
                out[b + 1] += d[1];
                out[b + 2] += d[2];
            }
        }
        let mut targets = Vec::new();
        for f in &self.fields {
            targets.clear();
            for c in &f.centres {
                let (mut sum, mut k) = (0.0, 0u32);
                for &(i, s) in &c.terms {
                    if let Some(v) = values.get(i + 1) {
                        sum += f64::from(v) * s;
                        k += 1;
                    }
                }
                targets.push(if k > 0 { sum / f64::from(k) } else { 0.0 });
            }
            if targets.iter().all(|&t| t == 0.0) {
                continue;
            }
            for (k, &u) in f.rows.iter().enumerate() {
                let (s, e) = (f.starts[k] as usize, f.starts[k + 1] as usize);
                let d: f64 = f.cols[s..e]
                    .iter()
                    .zip(&f.weights[s..e])
                    .map(|(&j, &w)| w * targets[j as usize])
                    .sum();
                out[3 * u as usize + f.axis] += d;
            }
        }
        for eye in &self.eyes {
            let get = |i: usize| f64::from(values.get(i + 1).unwrap_or(0));
            let (yaw, pitch, thrust) = (get(eye.yaw), get(eye.pitch), get(eye.thrust));
            if yaw == 0.0 && pitch == 0.0 && thrust == 0.0 {
                continue;
            }
            let rot = rotation_yxz(pitch * AU_RAD, yaw * AU_RAD, 0.0);
            let c = Point3::from(eye.centre);
            let t = thrust * eye.es_unit;
            for &(u, w) in &eye.vertices {
                let b = 3 * u as usize;
                let p = Point3::new(self.neutral[b], self.neutral[b + 1], self.neutral[b + 2]);
                let q = c + rot * (p - c) + Vector3::new(0.0, 0.0, t);
                for k in 0..3 {
                    out[b + k] += w * (q[k] - p[k]);
                }
            }
        }
        if self.opts.bake_head_pose
            && let Some(m) = self.head_pose(&values)
        {
            for c in out.chunks_exact_mut(3) {
                let p = m.transform_point(&Point3::new(c[0], c[1], c[2]));
                c.copy_from_slice(&[p.x, p.y, p.z]);
            }
        }
    }
}
