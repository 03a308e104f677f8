//! The built-in procedural face: a head mesh written in code (a curved grid with mouth and
//! eye slits, two eyeballs; about 3,800 vertices), several people with their own proportions,
//! and expressions whose motion is nonlinear in space and time.
//!
//! - Geometry: [`neutral`] bends one shared grid ([`topology`]) into a person's head with nose,
//!   lips (upper and lower lip are separate vertices along the mouth line, so the mouth opens),
//!   brows, eyelids around eyeballs, cheeks, chin and ears. People 0-7 are hand-set
//!   (`identity::Identity`); higher indices are derived from the index.
//! - Motion (`motion`): each muscle action rotates a weighted skin region about its own
//!   pivot (the jaw about its hinge, lip corners and brows on arcs, lids about the eyeball),
//!   with its own envelope in time and person-specific timing, lag, intensity and asymmetry.
//! - [`dataset`] assembles people x expressions sequences (neutral -> peak -> neutral) with
//!   optional head motion and capture noise.

mod animate;
mod identity;
mod landmarks;
mod layout;
mod motion;
mod shape;
mod util;

use nalgebra::{Matrix4, Rotation3, Translation3, Vector3};

use crate::face::dataset::{Dataset, Sequence, Units};
use crate::face::features::FeatureMap;
use crate::face::mesh::{Mesh, MeshSequence, Polygons};
use identity::{Identity, MotionStyle};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::face::random::{seeded, uniform};

/// Options of the built-in dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct BuiltinOptions {
    /// Number of people ("p0".."p{P-1}").
    pub people: usize,
    /// Frames per sequence (at least 8).
    pub frames: usize,
    /// Expressions to perform, from [`expression_names`].
    pub expressions: Vec<String>,
    /// Capture rate written to the dataset.
    pub fps: f64,
    /// Standard deviation of the Gaussian capture noise added to frames after the first, mm.
    pub noise_mm: f64,
    /// Whether to add rigid head motion (one head pose per frame).
    pub head_motion: bool,
    /// Seed of the noise, the per-sequence intensity jitter and the head motion.
    pub seed: u64,
}

impl Default for BuiltinOptions {
    fn default() -> Self {
        BuiltinOptions {
            people: 8,
            frames: 40,
            expressions: ["smile", "surprise", "anger", "sadness"]
                .map(String::from)
                .to_vec(),
            fps: 25.0,
            noise_mm: 0.02,
            head_motion: false,
            seed: 0,
        }
    }
}

/// Why the built-in dataset could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuiltinError {
    /// An expression name the built-in face does not know.
    #[error("unknown built-in expression {0:?} (known: {known})", known = expression_names().join(", "))]
    UnknownExpression(String),
    /// Fewer than 8 frames per sequence.
    #[error("--frames must be at least 8, got {0}")]
    TooFewFrames(usize),
    /// No people or no expressions.
    #[error("the dataset would be empty: {0}")]
    Empty(&'static str),
    /// A non-finite or negative option value.
    #[error("invalid option {0}: {1}")]
    Invalid(&'static str, String),
}

/// Names of every built-in expression.
pub fn expression_names() -> &'static [&'static str] {
    &animate::EXPRESSIONS
}

/// The neutral face of built-in person `person` (any index; 0-7 are hand-set, later ones
/// are derived deterministically from the index).
pub fn neutral(person: usize) -> Mesh {
    let id = Identity::of(person);
    Mesh::new(shape::neutral_vertices(&id), topology())
}

/// Built-in person `person`'s face held in a static pose of the rig's muscle actions
/// (`("jaw", 0.8)`, `("corner_narrow", 1.0)`, ...; gain 1 is an action's full angle, as the
/// expressions use it): e.g. a viseme's mouth, whose FAPs the FAP layer then extracts.
/// An action the rig does not have is named in the error.
pub fn pose(person: usize, actions: &[(&str, f64)]) -> Result<Mesh, BuiltinError> {
    let id = Identity::of(person);
    let neutral = shape::neutral_vertices(&id);
    let rig = motion::Rig::new(&id, &neutral);
    if let Some(&(bad, _)) = actions
        .iter()
        .find(|&&(n, _)| rig.pose(&neutral, &[(n, 0.0)]).is_none())
    {
        return Err(BuiltinError::Invalid("action", bad.to_string()));
    }
    if let Some(&(name, g)) = actions.iter().find(|&&(_, g)| !g.is_finite()) {
        return Err(BuiltinError::Invalid("gain", format!("{name}: {g}")));
    }
    let posed = rig.pose(&neutral, actions).unwrap_or(neutral);
    Ok(Mesh::new(posed, topology()))
}

/// The triangles shared by every built-in face.
pub fn topology() -> Polygons {
    layout::layout().polygons.clone()
}

/// The MPEG-4 feature points of the built-in face (the same vertices for every person).
pub fn features() -> FeatureMap {
    static F: std::sync::OnceLock<FeatureMap> = std::sync::OnceLock::new();
    F.get_or_init(landmarks::features).clone()
}

/// The built-in face's skin colour (sRGB), also what renders paint a mesh without colours.
pub const SKIN: [u8; 3] = [236, 198, 172];

/// Per-vertex colours for rendering the built-in face: skin, lips, eye whites, irises and
/// pupils.
pub fn vertex_colours() -> Vec<[u8; 3]> {
    let lay = layout::layout();
    let id = Identity::of(0);
    let fr = shape::frame(&id);
    let v = shape::neutral_vertices(&id);
    let mut out = vec![SKIN; v.len()];
    for (i, p) in v.iter().enumerate().take(lay.n_grid_vertices()) {
        let ax = p[0].abs();
        let dy = p[1] - fr.mouth_y;
        // Lip colour fades over about a millimetre at the vermilion border.
        let lip_h = shape::lip_height(&id, p[0], dy >= 0.0);
        let t = util::smoothstep(lip_h + 1.2, lip_h - 1.2, dy.abs())
            * util::smoothstep(id.mouth_half_width + 2.0, id.mouth_half_width - 1.0, ax);
        let skin = SKIN;
        let lip = [196.0, 112.0, 110.0];
        out[i] = [0, 1, 2].map(|k| (skin[k] as f64 + t * (lip[k] - skin[k] as f64)).round() as u8);
    }
    for &s in &lay.eye_start {
        for k in 0..layout::EYE_VERTICES {
            let ring = if k == 0 {
                0
            } else {
                1 + (k - 1) / layout::EYE_LON
            };
            out[s + k] = match ring {
                0 | 1 => [20, 16, 16],
                2 => [70, 104, 60],
                3 => [96, 128, 80],
                _ => [240, 240, 236],
            };
        }
    }
    out
}

/// The built-in dataset. Panics only on invalid options (unknown expression, fewer than 8
/// frames); use [`try_dataset`] for options that come from input.
pub fn dataset(opts: &BuiltinOptions) -> Dataset {
    match try_dataset(opts) {
        Ok(d) => d,
        Err(e) => panic!("builtin::dataset: {e}"),
    }
}

/// The built-in dataset: for each person p0..p{P-1} and each expression a sequence
/// neutral -> peak -> neutral (frame 0 exactly neutral), with topology and features filled.
pub fn try_dataset(opts: &BuiltinOptions) -> Result<Dataset, BuiltinError> {
    if opts.frames < 8 {
        return Err(BuiltinError::TooFewFrames(opts.frames));
    }
    if opts.people == 0 {
        return Err(BuiltinError::Empty("--people is 0"));
    }
    if opts.expressions.is_empty() {
        return Err(BuiltinError::Empty("no expressions"));
    }
    if !(opts.noise_mm.is_finite() && opts.noise_mm >= 0.0) {
        return Err(BuiltinError::Invalid("noise_mm", opts.noise_mm.to_string()));
    }
    if !(opts.fps.is_finite() && opts.fps > 0.0) {
        return Err(BuiltinError::Invalid("fps", opts.fps.to_string()));
    }
    if let Some(e) = opts.expressions.iter().find(|e| !animate::is_known(e)) {
        return Err(BuiltinError::UnknownExpression(e.clone()));
    }
    let mut sequences = Vec::new();
    for p in 0..opts.people {
        let id = Identity::of(p);
        let style = MotionStyle::of(p);
        let neutral = shape::neutral_vertices(&id);
        let rig = motion::Rig::new(&id, &neutral);
        for (e, name) in opts.expressions.iter().enumerate() {
            let stream = (p as u64) << 16 | e as u64;
            let mut rng = seeded(opts.seed, stream);
            let gain = uniform(&mut rng, 0.93, 1.07);
            let frames = rig
                .animate(&neutral, name, &style, gain, opts.frames)
                .ok_or_else(|| BuiltinError::UnknownExpression(name.clone()))?;
            let n = neutral.len();
            // The noise has its own generator, seeded from the sequence's.
            let mut noise = ChaCha8Rng::seed_from_u64(rng.next_u64());
            let mut flat: Vec<Vec<f64>> = Vec::with_capacity(frames.len());
            for (t, f) in frames.iter().enumerate() {
                let mut out = Vec::with_capacity(3 * f.len());
                for v in f {
                    out.extend_from_slice(v);
                }
                if t > 0 && opts.noise_mm > 0.0 {
                    util::add_noise(&mut noise, &mut out, opts.noise_mm);
                }
                flat.push(out);
            }
            let mut seq = MeshSequence::new(n, flat)
                .map_err(|e| BuiltinError::Invalid("frames", e.to_string()))?;
            if opts.head_motion {
                let poses = head_poses(&style, &mut rng, opts.frames);
                seq = seq
                    .with_head_pose(poses)
                    .map_err(|e| BuiltinError::Invalid("head_motion", e.to_string()))?;
            }
            sequences.push(Sequence {
                person: format!("p{p}"),
                expression: name.clone(),
                frames: seq,
            });
        }
    }
    Ok(Dataset {
        units: Units::Millimetres,
        fps: opts.fps,
        topology: topology(),
        features: features(),
        sequences,
    })
}

/// Smooth rigid head motion (a few degrees of nod, turn and tilt about the top of the spine,
/// plus a little sway); the first pose is the identity.
fn head_poses(style: &MotionStyle, rng: &mut ChaCha8Rng, n: usize) -> Vec<Matrix4<f64>> {
    let amp = [
        uniform(rng, 2.0, 5.0),
        uniform(rng, 3.0, 7.0),
        uniform(rng, 1.0, 3.0),
    ];
    let pivot = Vector3::new(0.0, -115.0, -70.0);
    (0..n)
        .map(|t| {
            let tau = t as f64 / n as f64;
            let w = std::f64::consts::TAU * tau;
            let ang = |k: usize, f: f64| {
                (amp[k]
                    * ((f * w + style.head_phase + k as f64).sin()
                        - (style.head_phase + k as f64).sin()))
                .to_radians()
            };
            let rot = Rotation3::from_euler_angles(ang(0, 1.0), ang(1, 2.0), ang(2, 1.0));
            let sway = Vector3::new(3.0 * (w).sin(), 1.5 * (2.0 * w).sin(), 0.0);
            let t_world = pivot - rot * pivot + sway;
            Translation3::from(t_world).to_homogeneous() * rot.to_homogeneous()
        })
        .collect()
}
