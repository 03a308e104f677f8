//! Building a [`FapDeformer`] from a neutral face, step by step: the eyeball rigs, the
//! translation centres per axis, each axis's sparse displacement field and the vertices
//! that follow the jaw (the module doc of [`super`] gives the rules).

use crate::fap::FapuError;
use std::collections::HashMap;

use super::regions::{
    Jaw, LipLine, Side, eye_weight, falloff, head_pivot, lower_of, point_radius, point_side,
    vertex_sides,
};
use super::{Centre, DeformError, DeformOptions, EyeRig, FapDeformer, Field};
use crate::face::{FeatureMap, FeaturePoint, Polygons};
use crate::fap::extract::{EyeMode, LipReference, eyeballs};
use crate::fap::fapu::Fapu;
use crate::fap::table::{FAPS, FapuKind, MotionKind};

/// The neutral face and what a deformer is built from.
struct Rig<'a> {
    neutral: &'a [f64],
    n: usize,
    features: &'a FeatureMap,
    topology: Option<&'a Polygons>,
    fapu: &'a Fapu,
    opts: &'a DeformOptions,
}

impl Rig<'_> {
    /// The neutral position of vertex `v`.
    fn pos(&self, v: usize) -> [f64; 3] {
        [
            self.neutral[3 * v],
            self.neutral[3 * v + 1],
            self.neutral[3 * v + 2],
        ]
    }
}

/// Translation centres of one axis, with the feature point each stands for.
type AxisCentres = Vec<(FeaturePoint, Centre)>;

/// See [`FapDeformer::with_fapu`].
pub(crate) fn build(
    neutral: &[f64],
    features: &FeatureMap,
    topology: Option<&Polygons>,
    fapu: Fapu,
    opts: DeformOptions,
) -> Result<FapDeformer, DeformError> {
    if !neutral.len().is_multiple_of(3) {
        return Err(FapuError::BadLength(neutral.len()).into());
    }
    let n = neutral.len() / 3;
    if let Some((point, fv)) = features.iter().find(|(_, fv)| fv.vertex >= n) {
        return Err(FapuError::VertexOutOfRange {
            point,
            vertex: fv.vertex,
            vertices: n,
        }
        .into());
    }
    let rig = Rig {
        neutral,
        n,
        features,
        topology,
        fapu: &fapu,
        opts: &opts,
    };
    let line = if opts.segment_lips {
        LipLine::new(neutral, features)
    } else {
        None
    };
    let eps = 1e-3 * fapu.distances.mns0.abs().max(1e-9);
    let sides = vertex_sides(neutral, features, line.as_ref(), topology, eps);
    // How much each vertex turns with an eyeball.
    let mut eye_w = vec![0.0f64; n];
    let mut eyes = eye_rigs(&rig, &mut eye_w);
    let jaw = match opts.lip_reference {
        LipReference::Jaw => Jaw::new(neutral, features, &fapu.distances),
        LipReference::Neutral => None,
    };
    let per_axis = translation_centres(&rig, jaw.is_some());
    // Feature-point vertices move only through their fields, never with an eyeball.
    for (_, c) in per_axis.iter().flatten() {
        eye_w[c.vertex] = 0.0;
    }
    for eye in &mut eyes {
        eye.vertices.retain(|&(u, _)| eye_w[u as usize] > 0.0);
    }
    let fields = per_axis
        .into_iter()
        .enumerate()
        .filter(|(_, list)| !list.is_empty())
        .map(|(axis, list)| field(&rig, axis, list, &sides, line.as_ref(), &eye_w))
        .collect();
    let jaw = jaw.map(|j| {
        let list = jaw_followers(&rig, &j, &sides, &eye_w);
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

/// The eyeballs (FAPs 23-28) as `opts.eyes` asks; raises `eye_w` to each eye vertex's
/// weight.
fn eye_rigs(rig: &Rig<'_>, eye_w: &mut [f64]) -> Vec<EyeRig> {
    let pupils = [
        (FeaturePoint::new(3, 5), [23usize, 25, 27]),
        (FeaturePoint::new(3, 6), [24usize, 26, 28]),
    ];
    let all_real = pupils
        .iter()
        .all(|(p, _)| rig.features.get(*p).is_some_and(|f| !f.estimated));
    let wanted = rig.opts.eyes == EyeMode::On || (rig.opts.eyes == EyeMode::Auto && all_real);
    if !wanted {
        return Vec::new();
    }
    let radius = rig
        .opts
        .eyeball_radius
        .unwrap_or(0.19 * rig.fapu.distances.es0)
        .abs();
    let parts = match rig.topology {
        Some(t) => eyeballs(rig.neutral, rig.features, t),
        None => [None, None],
    };
    let mut eyes = Vec::new();
    for ((p, [yaw, pitch, thrust]), part) in pupils.into_iter().zip(parts) {
        let Some(v) = rig.features.vertex(p) else {
            continue;
        };
        let (centre, vertices) = match part {
            // A separate eyeball: the whole part turns.
            Some((members, c)) => (c, members.into_iter().map(|u| (u as u32, 1.0)).collect()),
            // No eyeball part: the vertices about one eyeball radius from a centre behind
            // the pupil.
            None => {
                if !(radius.is_finite() && radius > 0.0) {
                    continue;
                }
                let q = rig.pos(v);
                let centre = [q[0], q[1], q[2] - radius];
                (centre, ball_vertices(rig, centre, radius))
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
            es_unit: rig.fapu.unit(FapuKind::Es),
            vertices,
        });
    }
    eyes
}

/// The vertices about `radius` from `centre`, with their eyeball weights.
fn ball_vertices(rig: &Rig<'_>, centre: [f64; 3], radius: f64) -> Vec<(u32, f64)> {
    (0..rig.n)
        .filter_map(|u| {
            let r = rig.pos(u);
            let dist = ((r[0] - centre[0]).powi(2)
                + (r[1] - centre[1]).powi(2)
                + (r[2] - centre[2]).powi(2))
            .sqrt();
            let w = eye_weight(dist, radius);
            (w > 0.0).then_some((u as u32, w))
        })
        .collect()
}

/// The translation centres per axis: each mapped feature point of a translation FAP (3-68
/// but 27-30), with the FAPs that drive it along that axis. With a jaw, FAP 3 turns it and
/// 2.1 stays a centre with no FAP of its own on y.
fn translation_centres(rig: &Rig<'_>, has_jaw: bool) -> [AxisCentres; 3] {
    let mut per_axis: [AxisCentres; 3] = Default::default();
    for info in FAPS.iter() {
        let num = usize::from(info.number);
        if info.is_high_level()
            || info.motion != MotionKind::Translation
            || (27..=30).contains(&num)
        {
            continue;
        }
        let Some(point) = info.feature_point else {
            continue;
        };
        let Some(v) = rig.features.vertex(point) else {
            continue;
        };
        let scale = info.sign * rig.fapu.unit(info.unit);
        if !scale.is_finite() || scale == 0.0 {
            continue;
        }
        let terms = if num == 3 && has_jaw {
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
    per_axis
}

/// The centres of one axis, where they sit and how far they reach.
struct Centres {
    pos: Vec<[f64; 3]>,
    sides: Vec<Side>,
    radii: Vec<f64>,
}

/// The sparse displacement field of `axis` over its centres `list`.
fn field(
    rig: &Rig<'_>,
    axis: usize,
    list: AxisCentres,
    sides: &[Side],
    line: Option<&LipLine>,
    eye_w: &[f64],
) -> Field {
    let d = &rig.fapu.distances;
    let centres = Centres {
        pos: list.iter().map(|(_, c)| rig.pos(c.vertex)).collect(),
        sides: list.iter().map(|(p, _)| point_side(*p)).collect(),
        radii: list
            .iter()
            .map(|(p, _)| {
                (point_radius(*p, d) * rig.opts.radius_scale)
                    .abs()
                    .max(1e-9)
            })
            .collect(),
    };
    let (mut raw, mut buf) = (Vec::new(), Vec::new());
    let (mut rows, mut starts, mut cols, mut weights) =
        (Vec::new(), vec![0u32], Vec::new(), Vec::new());
    for u in 0..rig.n {
        let free = 1.0 - eye_w[u];
        let r = rig.pos(u);
        let cross = line.map(|l| l.crossing(r[0])).unwrap_or(1.0);
        vertex_weights(&centres, r, sides[u], cross, free, &mut raw, &mut buf);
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
    Field {
        axis,
        centres: list.into_iter().map(|(_, c)| c).collect(),
        rows,
        starts,
        cols,
        weights,
    }
}

/// The weights of every centre at a vertex at `r` on side `side` (`cross`: the lip-line
/// gate across the line, `free`: 1 - its eyeball weight) into `out` (cleared first); `raw`
/// is scratch.
fn vertex_weights(
    centres: &Centres,
    r: [f64; 3],
    side: Side,
    cross: f64,
    free: f64,
    raw: &mut Vec<(u32, f64, f64)>,
    out: &mut Vec<(u32, f64)>,
) {
    out.clear();
    raw.clear();
    if free <= 0.0 {
        return;
    }
    for (j, c) in centres.pos.iter().enumerate() {
        let dist2 = (r[0] - c[0]).powi(2) + (r[1] - c[1]).powi(2) + (r[2] - c[2]).powi(2);
        let phi = falloff(dist2.sqrt() / centres.radii[j]);
        if phi <= 0.0 {
            continue;
        }
        let gate = match centres.sides[j] {
            Side::Both => 1.0,
            s if s == side => 1.0,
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
}

/// The vertices that follow the jaw, with their weights (none that turn with an eyeball).
fn jaw_followers(rig: &Rig<'_>, jaw: &Jaw, sides: &[Side], eye_w: &[f64]) -> Vec<(u32, f64)> {
    let fp_lower: HashMap<usize, f64> = rig
        .features
        .iter()
        .map(|(p, fv)| (fv.vertex, lower_of(point_side(p))))
        .collect();
    (0..rig.n)
        .filter_map(|u| {
            let lower = fp_lower.get(&u).copied().unwrap_or(lower_of(sides[u]));
            let w = jaw.weight(rig.pos(u), lower) * (1.0 - eye_w[u]);
            (w > 1e-9).then_some((u as u32, w))
        })
        .collect()
}
