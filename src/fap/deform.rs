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

pub(crate) mod regions;

use fapstream_protocol::FapValues;
use nalgebra::{Matrix4, Point3, Translation3, Vector3};

pub use regions::Side;
use regions::{
    Jaw, LipLine, eye_weight, falloff, head_pivot, lower_of, point_radius, point_side, vertex_sides,
};

use super::extract::{EyeMode, eyeballs, rotation_yxz};
use super::fapu::{AU_RAD, Fapu, FapuError};
use super::table::{FAPS, Motion};
use crate::face::{FeatureMap, FeaturePoint, Polygons};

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
    /// FAP 3 turns the jaw about its hinge; lower-face FAPs add to where the jaw carries
    /// their points. Must match [`ExtractOptions::jaw`](super::extract::ExtractOptions::jaw).
    pub jaw: bool,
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
            jaw: true,
            eyes: EyeMode::Auto,
            eyeball_radius: None,
        }
    }
}

/// Why a deformer could not be built or a frame not deformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeformError {
    /// The FAPU could not be measured on the neutral face.
    #[error("FAPU: {0}")]
    Fapu(#[from] FapuError),
    /// The neutral face is not a flat list of xyz triples.
    #[error("the neutral face has {0} values, not a multiple of 3")]
    NeutralLength(usize),
    /// A feature point names a vertex the mesh does not have.
    #[error(
        "feature point {point} maps to vertex {vertex}, but the mesh has {n_vertices} vertices"
    )]
    VertexOutOfRange {
        /// The feature point.
        point: FeaturePoint,
        /// Its vertex index.
        vertex: usize,
        /// The mesh's vertex count.
        n_vertices: usize,
    },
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
        if !neutral.len().is_multiple_of(3) {
            return Err(DeformError::NeutralLength(neutral.len()));
        }
        let n = neutral.len() / 3;
        for (point, fv) in features.iter() {
            if fv.vertex >= n {
                return Err(DeformError::VertexOutOfRange {
                    point,
                    vertex: fv.vertex,
                    n_vertices: n,
                });
            }
        }
        let pos = |v: usize| [neutral[3 * v], neutral[3 * v + 1], neutral[3 * v + 2]];
        let d = fapu.distances;

        let line = if opts.segment_lips {
            LipLine::new(neutral, features)
        } else {
            None
        };
        let eps = 1e-3 * d.mns0.abs().max(1e-9);
        let sides = vertex_sides(neutral, features, line.as_ref(), topology, eps);

        // Eyeballs.
        let mut eye_w = vec![0.0f64; n];
        let mut eyes = Vec::new();
        let pupils = [
            (FeaturePoint::new(3, 5), [23usize, 25, 27]),
            (FeaturePoint::new(3, 6), [24usize, 26, 28]),
        ];
        let all_real = pupils
            .iter()
            .all(|(p, _)| features.get(*p).is_some_and(|f| !f.estimated));
        let radius = opts.eyeball_radius.unwrap_or(0.19 * d.es0).abs();
        if opts.eyes == EyeMode::On || (opts.eyes == EyeMode::Auto && all_real) {
            let parts = match topology {
                Some(t) => eyeballs(neutral, features, t),
                None => [None, None],
            };
            for ((p, [yaw, pitch, thrust]), part) in pupils.into_iter().zip(parts) {
                let Some(v) = features.vertex(p) else {
                    continue;
                };
                let (centre, vertices) = match part {
                    // A separate eyeball: the whole part turns.
                    Some((members, c)) => {
                        (c, members.into_iter().map(|u| (u as u32, 1.0)).collect())
                    }
                    // No eyeball part: the vertices about one eyeball radius from a centre
                    // behind the pupil.
                    None => {
                        if !(radius.is_finite() && radius > 0.0) {
                            continue;
                        }
                        let q = pos(v);
                        let centre = [q[0], q[1], q[2] - radius];
                        let mut vertices = Vec::new();
                        for u in 0..n {
                            let r = pos(u);
                            let dist = ((r[0] - centre[0]).powi(2)
                                + (r[1] - centre[1]).powi(2)
                                + (r[2] - centre[2]).powi(2))
                            .sqrt();
                            let w = eye_weight(dist, radius);
                            if w > 0.0 {
                                vertices.push((u as u32, w));
                            }
                        }
                        (centre, vertices)
                    }
                };
                for &(u, w) in &vertices {
                    let u = u as usize;
                    eye_w[u] = eye_w[u].max(w);
                }
                eyes.push(EyeRig {
                    centre,
                    yaw: yaw - 1,
                    pitch: pitch - 1,
                    thrust: thrust - 1,
                    es_unit: fapu.unit(super::table::FapuKind::Es),
                    vertices,
                });
            }
        }

        // The jaw.
        let jaw = if opts.jaw {
            Jaw::new(neutral, features, &d)
        } else {
            None
        };
        let mut fp_lower = std::collections::HashMap::new();
        for (p, fv) in features.iter() {
            fp_lower.insert(fv.vertex, lower_of(point_side(p)));
        }

        // Translation centres per axis.
        let mut per_axis: [Vec<(FeaturePoint, Centre)>; 3] = Default::default();
        for info in FAPS.iter() {
            let num = usize::from(info.number);
            if info.is_high_level()
                || info.motion != Motion::Translation
                || (27..=30).contains(&num)
            {
                continue;
            }
            let Some(point) = info.feature_point else {
                continue;
            };
            let Some(v) = features.vertex(point) else {
                continue;
            };
            let scale = info.sign * fapu.unit(info.unit);
            if !scale.is_finite() || scale == 0.0 {
                continue;
            }
            // With a jaw, FAP 3 turns it; 2.1 stays a centre with no FAP of its own on y.
            let terms = if num == 3 && jaw.is_some() {
                vec![]
            } else {
                vec![(num - 1, scale)]
            };
            let list = &mut per_axis[info.axis.index()];
            match list.iter_mut().find(|(_, c)| c.vertex == v) {
                Some((_, c)) => c.terms.extend(terms),
                None => list.push((point, Centre { vertex: v, terms })),
            }
        }
        // Feature-point vertices move only through their fields, never with an eyeball.
        for list in &per_axis {
            for (_, c) in list {
                eye_w[c.vertex] = 0.0;
            }
        }
        for eye in &mut eyes {
            eye.vertices.retain(|&(u, _)| eye_w[u as usize] > 0.0);
        }

        let mut fields = Vec::new();
        for (axis, list) in per_axis.into_iter().enumerate() {
            if list.is_empty() {
                continue;
            }
            let cpos: Vec<[f64; 3]> = list.iter().map(|(_, c)| pos(c.vertex)).collect();
            let csides: Vec<Side> = list.iter().map(|(p, _)| point_side(*p)).collect();
            let radii: Vec<f64> = list
                .iter()
                .map(|(p, _)| (point_radius(*p, &d) * opts.radius_scale).abs().max(1e-9))
                .collect();
            let mut raw: Vec<(u32, f64, f64)> = Vec::new();
            let mut weights_at = |u: usize, out: &mut Vec<(u32, f64)>| {
                out.clear();
                raw.clear();
                let r = pos(u);
                let free = 1.0 - eye_w[u];
                if free <= 0.0 {
                    return;
                }
                let cross = line.as_ref().map(|l| l.crossing(r[0])).unwrap_or(1.0);
                for (j, c) in cpos.iter().enumerate() {
                    let dist2 =
                        (r[0] - c[0]).powi(2) + (r[1] - c[1]).powi(2) + (r[2] - c[2]).powi(2);
                    let phi = falloff(dist2.sqrt() / radii[j]);
                    if phi <= 0.0 {
                        continue;
                    }
                    let gate = match csides[j] {
                        Side::Both => 1.0,
                        s if s == sides[u] => 1.0,
                        _ => cross,
                    };
                    if phi * gate > 0.0 {
                        raw.push((j as u32, phi * gate, dist2));
                    }
                }
                if raw.is_empty() {
                    return;
                }
                // Envelope: 1 - prod(1 - phi_j), 1 at every centre, 0 beyond every radius.
                let envelope = 1.0 - raw.iter().map(|e| 1.0 - e.1).product::<f64>();
                // Partition among the centres: phi_j / |x - f_j|^2, normalised (exact at centres).
                let tiny = 1e-18;
                let on_centre = raw.iter().filter(|e| e.2 <= tiny).count();
                if on_centre > 0 {
                    let w = envelope * free / on_centre as f64;
                    out.extend(raw.iter().filter(|e| e.2 <= tiny).map(|e| (e.0, w)));
                    return;
                }
                let sum: f64 = raw.iter().map(|e| e.1 / e.2).sum();
                for e in raw.iter() {
                    let w = envelope * free * (e.1 / e.2) / sum;
                    if w > 0.0 {
                        out.push((e.0, w));
                    }
                }
            };
            let mut buf = Vec::new();
            let (mut rows, mut starts, mut cols, mut weights) =
                (Vec::new(), vec![0u32], Vec::new(), Vec::new());
            for u in 0..n {
                weights_at(u, &mut buf);
                if buf.is_empty() {
                    continue;
                }
                rows.push(u as u32);
                for &(j, w) in &buf {
                    cols.push(j);
                    weights.push(w);
                }
                starts.push(cols.len() as u32);
            }
            fields.push(Field {
                axis,
                centres: list.into_iter().map(|(_, c)| c).collect(),
                rows,
                starts,
                cols,
                weights,
            });
        }

        let jaw = jaw.map(|j| {
            let list: Vec<(u32, f64)> = (0..n)
                .filter_map(|u| {
                    let lower = fp_lower.get(&u).copied().unwrap_or(lower_of(sides[u]));
                    let w = j.weight(pos(u), lower) * (1.0 - eye_w[u]);
                    (w > 1e-9).then_some((u as u32, w))
                })
                .collect();
            (j, list)
        });

        Ok(FapDeformer {
            jaw,
            neutral: neutral.to_vec(),
            fields,
            eyes,
            pivot: head_pivot(neutral, features),
            sides,
            fapu,
            opts,
        })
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
