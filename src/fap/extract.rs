//! FAP extraction: the values of FAPs 3..=68 from the vertices of a face-centred frame.
//!
//! A [`FapExtractor`] is built once from the neutral face (flat `3N` mm), its
//! [`FeatureMap`] and the FAPU measured on it. It precomputes, for every FAP whose feature
//! point exists, the slot of that point's vertex, the axis, the neutral coordinate and the scale
//! `sign / unit`, so that one frame costs a few arithmetic operations per FAP.
//!
//! **Rounding rule.** A translation FAP's value is the displacement of its feature point from
//! the neutral face projected on the FAP's direction and divided by its unit, rounded half
//! away from zero: `value = round((p - p0) · (sign · axis) / unit)` (`f64::round`; values
//! beyond the `i32` range saturate). Unidirectional FAPs (3 open_jaw, 14 thrust_jaw, 41/42
//! lift_cheek) are clamped at 0 unless [`ExtractOptions::clamp_unidirectional`] is off.
//!
//! **Lip reference** ([`ExtractOptions::lip_reference`]). FAP 3 (open_jaw) is always the
//! chin's drop as above. What the other lower-face FAPs measure while the jaw is open
//! depends on [`LipReference`]:
//! - [`LipReference::Jaw`] (the default): FAP 3 defines a jaw rotation about a hinge
//!   estimated from the feature points (the angle that drops 2.1 by FAP 3's quantised value;
//!   see `FapDeformer`). Every other FAP whose point follows the jaw (lower lip, chin, mouth
//!   corners, tongue, thrust/shift of 2.1) is measured from where that rotation carries its
//!   neutral point, `p0 + J(p0)`, instead of from `p0`: what the lip does on top of the jaw,
//!   which is how players apply lip FAPs and what makes thrust_jaw meaningful when the chin
//!   moves back on its arc. A lower lip that simply rides on an opening jaw reads about 0.
//! - [`LipReference::Neutral`]: the plain MPEG-4 reading, every FAP the displacement of its
//!   feature point from the neutral face. A lower lip riding on an opening jaw then reads
//!   the whole drop (its FAP 5 about as large as FAP 3), so a player that also turns the
//!   jaw by FAP 3 moves that lip twice.
//!
//! The two agree exactly on every frame whose FAP 3 is 0, and on every FAP whose point does
//! not follow the jaw.
//!
//! **Head pose (FAPs 48-50).** From the rotation part of the head pose relative to a reference
//! pose (default: identity), decomposed as `R = Ry(yaw) · Rx(pitch) · Rz(roll)` (intrinsic
//! Y-X'-Z'': turn, then nod, then tilt) with MPEG-4 axes (+x the face's left, +y up, +z
//! forward). Positive pitch turns the face down, positive yaw to its left, positive roll tilts
//! the top of the head to its right, all right-handed about +x, +y, +z. Values are in AU
//! (1e-5 rad), rounded as above. See [`euler_yxz`] and [`rotation_yxz`].
//!
//! **Eyeballs (FAPs 23-28).** When the mesh has eyes (pupil points 3.5/3.6 mapped and not
//! geometric estimates, or [`EyeMode::On`]), each eye's centre is placed behind the neutral
//! pupil by the eyeball radius (default 0.19 ES0, about 12 mm). The gaze direction `d` is the
//! unit vector from that centre to the pupil; yaw = `atan2(d.x, d.z)` (positive = to the face's
//! left), pitch = `atan2(-d.y, hypot(d.x, d.z))` (positive = down), i.e. `d = Ry(yaw) Rx(pitch)
//! ẑ`. Thrust (27/28) is the change of the pupil's distance from the centre, in ES. Pupil
//! dilation (29/30) and tongue roll (47) are not extracted (they need rim points).
//!
//! **FAP 1 and FAP 2** are set by the caller ([`FapExtractor::set_viseme`],
//! [`FapExtractor::set_expression`]) and copied into every frame.

use fapstream_protocol::{Expression, FAP_COUNT, FapMask, FapValues, Viseme};
use nalgebra::{Matrix4, Rotation3};

mod pose;

pub use pose::{euler_yxz, eyeball_centres, eyeballs, head_pose_faps, rotation_of, rotation_yxz};

use super::deform::regions::{Jaw, lower_of, point_side};
use super::fapu::{AU_RAD as AU, Fapu, FapuError};
use super::table::{FAPS, FapuKind, MotionKind};
use crate::face::{FeatureMap, FeaturePoint};

/// Whether to extract eyeball rotations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EyeMode {
    /// When both pupils (3.5, 3.6) are mapped and are not geometric estimates.
    #[default]
    Auto,
    /// Whenever a pupil is mapped.
    On,
    /// Never.
    Off,
}

/// What lower-face FAPs are measured from while the jaw is open (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LipReference {
    /// From where the jaw, turned by FAP 3 about its hinge, carries the neutral point: what
    /// the lips do on top of the jaw, as players apply lip FAPs (the default).
    #[default]
    Jaw,
    /// From the neutral point: the plain MPEG-4 displacement, the jaw's drop included.
    Neutral,
}

impl LipReference {
    /// The name used on the command line: "jaw" or "neutral".
    pub fn as_str(self) -> &'static str {
        match self {
            LipReference::Jaw => "jaw",
            LipReference::Neutral => "neutral",
        }
    }

    /// Parses [`LipReference::as_str`]'s names.
    pub fn parse(s: &str) -> Option<LipReference> {
        match s {
            "jaw" => Some(LipReference::Jaw),
            "neutral" => Some(LipReference::Neutral),
            _ => None,
        }
    }
}

/// Options of a [`FapExtractor`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtractOptions {
    /// When set, a FAP enters a frame's mask only if `|value| > threshold` (in its FAPU);
    /// otherwise every FAP whose feature point exists is in every frame's mask.
    pub moved_threshold: Option<u32>,
    /// Clamp unidirectional FAPs (open_jaw, thrust_jaw, lift_cheek) at 0.
    pub clamp_unidirectional: bool,
    /// What lower-face FAPs are measured from while the jaw is open (default: the jaw).
    pub lip_reference: LipReference,
    /// Eyeball FAPs 23-28.
    pub eyes: EyeMode,
    /// Eyeball radius in mm (default: 0.19 x ES0), used when the centre is not given.
    pub eyeball_radius: Option<f64>,
    /// Eyeball centres `[left (3.5), right (3.6)]` in mm, e.g. from [`eyeball_centres`];
    /// `None`: behind the pupil by the radius.
    pub eye_centres: [Option<[f64; 3]>; 2],
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            moved_threshold: None,
            clamp_unidirectional: true,
            lip_reference: LipReference::Jaw,
            eyes: EyeMode::Auto,
            eyeball_radius: None,
            eye_centres: [None, None],
        }
    }
}

/// Why an extractor could not be built or a frame not extracted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExtractError {
    /// The neutral face and its feature points are unusable: not xyz triples, a feature
    /// point off the mesh, or FAPU that cannot be measured.
    #[error("the neutral face")]
    Fapu(#[from] FapuError),
    /// A frame's length does not match.
    #[error("{what} has {got} values, expected {expected}")]
    FrameLength {
        /// Which buffer ("frame" or "compact frame").
        what: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// A FAPU needed by a mapped FAP is zero or not finite.
    #[error("FAP {fap} needs the {unit} unit, which is {value} on this face")]
    BadUnit {
        /// The FAP number.
        fap: u8,
        /// The FAPU name.
        unit: &'static str,
        /// Its value.
        value: f64,
    },
}

/// One precomputed translation FAP.
#[derive(Clone, Copy, Debug)]
struct Term {
    /// Index into the values array (FAP number - 1).
    index: u8,
    /// Unidirectional: clamp at 0.
    clamp: bool,
    /// Offset of the coordinate in a full frame (3 x vertex + axis).
    full: u32,
    /// Offset of the coordinate in a compact frame (3 x slot + axis).
    compact: u32,
    /// Neutral coordinate.
    neutral: f64,
    /// sign / unit.
    scale: f64,
    /// Axis 0, 1, 2.
    axis: u8,
    /// How much the point follows the jaw (0: not at all).
    jaw_w: f64,
    /// Neutral y and z of the point relative to the jaw hinge.
    ry: f64,
    rz: f64,
}

/// One eyeball.
#[derive(Clone, Copy, Debug)]
struct Eye {
    /// Vertex of the pupil.
    vertex: u32,
    /// Its slot in the compact buffer.
    slot: u32,
    /// Eyeball centre (neutral).
    centre: [f64; 3],
    /// Eyeball radius, mm.
    radius: f64,
    /// FAP indices (number - 1) of yaw, pitch and thrust.
    yaw: u8,
    pitch: u8,
    thrust: u8,
    /// 1 / ES unit.
    thrust_scale: f64,
}

/// Extracts FAP values from face-centred frames. See the module doc for the rules.
#[derive(Clone, Debug)]
pub struct FapExtractor {
    terms: Vec<Term>,
    eyes: Vec<Eye>,
    vertices: Vec<usize>,
    n_vertices: usize,
    base_mask: FapMask,
    fapu: Fapu,
    opts: ExtractOptions,
    viseme: Option<Viseme>,
    expression: Option<Expression>,
    reference: Rotation3<f64>,
    /// The jaw, FAP 3's term index and the MNS unit.
    jaw: Option<(Jaw, usize, f64)>,
}

/// The neutral face an extractor is built on.
struct Face<'a> {
    neutral: &'a [f64],
    features: &'a FeatureMap,
    fapu: &'a Fapu,
    n_vertices: usize,
}

impl Face<'_> {
    /// The vertex of `point`, None when unmapped, an error when out of range.
    fn vertex(&self, point: FeaturePoint) -> Result<Option<usize>, ExtractError> {
        match self.features.vertex(point) {
            Some(v) if v >= self.n_vertices => Err(FapuError::VertexOutOfRange {
                point,
                vertex: v,
                vertices: self.n_vertices,
            }
            .into()),
            other => Ok(other),
        }
    }

    /// The neutral position of vertex `v`.
    fn point(&self, v: usize) -> [f64; 3] {
        [
            self.neutral[3 * v],
            self.neutral[3 * v + 1],
            self.neutral[3 * v + 2],
        ]
    }

    /// The length of one `kind` unit, an error for FAP `fap` when it is not positive.
    fn unit(&self, fap: u8, kind: FapuKind) -> Result<f64, ExtractError> {
        let u = self.fapu.unit(kind);
        if u.is_finite() && u > 0.0 {
            Ok(u)
        } else {
            Err(ExtractError::BadUnit {
                fap,
                unit: kind.name(),
                value: u,
            })
        }
    }
}

/// The vertices a compact frame holds, in order of first use.
#[derive(Default)]
struct Slots {
    vertices: Vec<usize>,
}

impl Slots {
    /// The slot of vertex `v`, added at the end when new.
    fn of(&mut self, v: usize) -> u32 {
        match self.vertices.iter().position(|&u| u == v) {
            Some(s) => s as u32,
            None => {
                self.vertices.push(v);
                (self.vertices.len() - 1) as u32
            }
        }
    }
}

/// One term per translation FAP (3-68 but 27-30) whose feature point is mapped, each marked
/// in `mask`; with a jaw, lower-face points carry their weight and place relative to it.
fn translation_terms(
    face: &Face<'_>,
    jaw: Option<&Jaw>,
    opts: &ExtractOptions,
    slots: &mut Slots,
    mask: &mut FapMask,
) -> Result<Vec<Term>, ExtractError> {
    let mut terms = Vec::new();
    for info in FAPS.iter() {
        let n = info.number;
        if info.is_high_level() || info.motion != MotionKind::Translation || (27..=30).contains(&n)
        {
            continue;
        }
        let Some(point) = info.feature_point else {
            continue;
        };
        let Some(v) = face.vertex(point)? else {
            continue;
        };
        let axis = info.axis.index();
        let p0 = face.point(v);
        let (jaw_w, ry, rz) = match jaw {
            Some(j) if n != 3 => (
                j.weight(p0, lower_of(point_side(point))),
                p0[1] - j.hinge[1],
                p0[2] - j.hinge[2],
            ),
            _ => (0.0, 0.0, 0.0),
        };
        terms.push(Term {
            axis: axis as u8,
            jaw_w,
            ry,
            rz,
            index: n - 1,
            clamp: !info.bidirectional && opts.clamp_unidirectional,
            full: (3 * v + axis) as u32,
            compact: 3 * slots.of(v) + axis as u32,
            neutral: p0[axis],
            scale: info.sign / face.unit(n, info.unit)?,
        });
        mask.set(usize::from(n), true);
    }
    Ok(terms)
}

/// The eyeballs (FAPs 23-28) as `opts.eyes` asks, each eye's FAPs marked in `mask`.
fn eyeball_terms(
    face: &Face<'_>,
    opts: &ExtractOptions,
    slots: &mut Slots,
    mask: &mut FapMask,
) -> Result<Vec<Eye>, ExtractError> {
    let mut eyes = Vec::new();
    if opts.eyes == EyeMode::Off {
        return Ok(eyes);
    }
    let pupils = [
        (FeaturePoint::new(3, 5), [23u8, 25, 27]),
        (FeaturePoint::new(3, 6), [24u8, 26, 28]),
    ];
    let all_real = pupils
        .iter()
        .all(|(p, _)| face.features.get(*p).is_some_and(|f| !f.estimated));
    if opts.eyes != EyeMode::On && !all_real {
        return Ok(eyes);
    }
    let radius = opts
        .eyeball_radius
        .unwrap_or(0.19 * face.fapu.distances.es0)
        .abs();
    let es = face.unit(27, FapuKind::Es)?;
    for (k, (point, [yaw, pitch, thrust])) in pupils.into_iter().enumerate() {
        let Some(v) = face.vertex(point)? else {
            continue;
        };
        let p = face.point(v);
        let centre = opts.eye_centres[k].unwrap_or([p[0], p[1], p[2] - radius]);
        let r =
            ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) + (p[2] - centre[2]).powi(2))
                .sqrt();
        if !(r.is_finite() && r > 0.0) {
            continue;
        }
        eyes.push(Eye {
            vertex: v as u32,
            slot: slots.of(v),
            centre,
            radius: r,
            yaw: yaw - 1,
            pitch: pitch - 1,
            thrust: thrust - 1,
            thrust_scale: 1.0 / es,
        });
        for f in [yaw, pitch, thrust] {
            mask.set(usize::from(f), true);
        }
    }
    Ok(eyes)
}

/// Rounds half away from zero to an integer, saturating at the `i32` range (NaN -> 0).
///
/// Written with a truncating cast instead of `f64::round`, which is a library call on the
/// baseline x86-64 target; the fraction `a - trunc(a)` is exact for every finite `a`.
#[inline]
pub fn quantise(x: f64) -> i32 {
    let a = x.abs();
    if a >= 2_147_483_647.5 {
        return if x > 0.0 { i32::MAX } else { i32::MIN };
    }
    let t = a as i64;
    let r = t + i64::from(a - t as f64 >= 0.5);
    (if x < 0.0 { -r } else { r }) as i32
}

impl FapExtractor {
    /// An extractor for the face whose neutral frame is `neutral` (flat 3N mm), measuring its
    /// FAPU on that frame.
    pub fn new(
        neutral: &[f64],
        features: &FeatureMap,
        opts: ExtractOptions,
    ) -> Result<Self, ExtractError> {
        let fapu = Fapu::from_neutral(neutral, features)?;
        Self::with_fapu(neutral, features, fapu, opts)
    }

    /// An extractor with a given FAPU (e.g. one stored with a model).
    pub fn with_fapu(
        neutral: &[f64],
        features: &FeatureMap,
        fapu: Fapu,
        opts: ExtractOptions,
    ) -> Result<Self, ExtractError> {
        if !neutral.len().is_multiple_of(3) {
            return Err(FapuError::BadLength(neutral.len()).into());
        }
        let face = Face {
            neutral,
            features,
            fapu: &fapu,
            n_vertices: neutral.len() / 3,
        };
        let jaw = match opts.lip_reference {
            LipReference::Jaw => Jaw::new(neutral, features, &fapu.distances),
            LipReference::Neutral => None,
        };
        let mut slots = Slots::default();
        let mut base_mask = FapMask::empty();
        let terms = translation_terms(&face, jaw.as_ref(), &opts, &mut slots, &mut base_mask)?;
        // The jaw turns by FAP 3's value: keep its term index and the MNS unit.
        let jaw = jaw.and_then(|j| {
            let k = terms.iter().position(|t| t.index == 2)?;
            Some((j, k, fapu.unit(FapuKind::Mns)))
        });
        let eyes = eyeball_terms(&face, &opts, &mut slots, &mut base_mask)?;
        Ok(FapExtractor {
            terms,
            eyes,
            vertices: slots.vertices,
            n_vertices: face.n_vertices,
            base_mask,
            fapu,
            opts,
            viseme: None,
            expression: None,
            reference: Rotation3::identity(),
            jaw,
        })
    }

    /// The vertices the extractor reads, in the order a compact frame must hold them (pass
    /// this list to `FaceModel::prepare` to synthesise only these).
    pub fn vertices(&self) -> &[usize] {
        &self.vertices
    }

    /// The FAPs extracted from vertices (every frame's mask without a threshold, before FAP 1,
    /// FAP 2 and the head pose are added).
    pub fn mask(&self) -> FapMask {
        self.base_mask
    }

    /// The FAPU in use.
    pub fn fapu(&self) -> &Fapu {
        &self.fapu
    }

    /// The options in use.
    pub fn options(&self) -> &ExtractOptions {
        &self.opts
    }

    /// The number of vertices of a full frame.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Sets FAP 1 (viseme) for the following frames; `None` leaves it out of the mask.
    pub fn set_viseme(&mut self, viseme: Option<Viseme>) {
        self.viseme = viseme;
    }

    /// Sets FAP 2 (expression and intensity) for the following frames; `None` leaves it out.
    pub fn set_expression(&mut self, expression: Option<Expression>) {
        self.expression = expression;
    }

    /// Sets the head pose (face -> world) that counts as zero head rotation, e.g. the pose of
    /// the neutral frame.
    pub fn set_reference_pose(&mut self, pose: &Matrix4<f64>) {
        self.reference = rotation_of(pose);
    }

    /// Extracts one full frame (flat 3N mm, face-centred).
    pub fn extract(&self, frame: &[f64]) -> Result<FapValues, ExtractError> {
        let mut out = FapValues::default();
        self.extract_into(frame, &mut out)?;
        Ok(out)
    }

    /// Extracts one full frame (flat 3N mm, face-centred) into `out` (overwritten).
    pub fn extract_into(&self, frame: &[f64], out: &mut FapValues) -> Result<(), ExtractError> {
        let expected = 3 * self.n_vertices;
        if frame.len() != expected {
            return Err(ExtractError::FrameLength {
                what: "frame",
                got: frame.len(),
                expected,
            });
        }
        self.run(
            |t| frame[t.full as usize],
            |e| {
                let b = 3 * e.vertex as usize;
                [frame[b], frame[b + 1], frame[b + 2]]
            },
            out,
        );
        Ok(())
    }

    /// Extracts one compact frame: xyz (mm, f32) of [`FapExtractor::vertices`] in that order,
    /// as `Prepared::frame` writes it.
    pub fn extract_compact(
        &self,
        compact: &[f32],
        out: &mut FapValues,
    ) -> Result<(), ExtractError> {
        let expected = 3 * self.vertices.len();
        if compact.len() != expected {
            return Err(ExtractError::FrameLength {
                what: "compact frame",
                got: compact.len(),
                expected,
            });
        }
        self.run(
            |t| f64::from(compact[t.compact as usize]),
            |e| {
                let b = 3 * e.slot as usize;
                [
                    f64::from(compact[b]),
                    f64::from(compact[b + 1]),
                    f64::from(compact[b + 2]),
                ]
            },
            out,
        );
        Ok(())
    }

    /// Adds FAPs 48-50 for a head pose (face -> world), relative to the reference pose.
    pub fn add_head_pose(&self, pose: &Matrix4<f64>, out: &mut FapValues) {
        let r = rotation_of(pose) * self.reference.inverse();
        let v = head_pose_faps(&r);
        for (k, value) in v.into_iter().enumerate() {
            self.put(48 - 1 + k, value, out);
        }
    }

    #[inline(always)]
    fn put(&self, index: usize, value: i32, out: &mut FapValues) {
        out.values[index] = value;
        let keep = match self.opts.moved_threshold {
            None => true,
            Some(t) => value.unsigned_abs() > t,
        };
        out.mask.set(index + 1, keep);
        if !keep {
            out.values[index] = 0;
        }
    }

    #[inline(always)]
    fn run(
        &self,
        coord: impl Fn(&Term) -> f64,
        pupil: impl Fn(&Eye) -> [f64; 3],
        out: &mut FapValues,
    ) {
        out.values = [0; FAP_COUNT];
        out.mask = FapMask::empty();
        let value = |t: &Term, reference: f64| -> i32 {
            let v = quantise((coord(t) - reference) * t.scale);
            if t.clamp && v < 0 { 0 } else { v }
        };
        // The jaw angle from FAP 3 (as the deformer will see it: quantised).
        let (s, c) = match &self.jaw {
            Some((jaw, k, mns)) => {
                let t = &self.terms[*k];
                let v3 = value(t, t.neutral);
                jaw.angle(f64::from(v3) * mns).sin_cos()
            }
            None => (0.0, 1.0),
        };
        let reference = |t: &Term| -> f64 {
            if t.jaw_w == 0.0 {
                return t.neutral;
            }
            let d = match t.axis {
                1 => t.ry * c - t.rz * s - t.ry,
                2 => t.ry * s + t.rz * c - t.rz,
                _ => 0.0,
            };
            t.neutral + t.jaw_w * d
        };
        if self.opts.moved_threshold.is_none() {
            out.mask = self.base_mask;
            for t in &self.terms {
                out.values[t.index as usize] = value(t, reference(t));
            }
        } else {
            for t in &self.terms {
                self.put(t.index as usize, value(t, reference(t)), out);
            }
        }
        for e in &self.eyes {
            let p = pupil(e);
            let d = [p[0] - e.centre[0], p[1] - e.centre[1], p[2] - e.centre[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let au = 1.0 / AU;
            let yaw = d[0].atan2(d[2]);
            let pitch = (-d[1]).atan2(d[0].hypot(d[2]));
            self.put(e.yaw as usize, quantise(yaw * au), out);
            self.put(e.pitch as usize, quantise(pitch * au), out);
            self.put(
                e.thrust as usize,
                quantise((len - e.radius) * e.thrust_scale),
                out,
            );
        }
        out.viseme = self.viseme.unwrap_or_default();
        out.mask.set(1, self.viseme.is_some());
        out.expression = self.expression.unwrap_or_default();
        out.mask.set(2, self.expression.is_some());
    }
}
