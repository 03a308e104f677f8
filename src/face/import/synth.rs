//! Turns a model, a person and a recipe into a mesh sequence.

use nalgebra::{Matrix4, Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::FromModelOptions;
use super::shapes::{Recipe, ShapeModel, ShapeSide};
use super::style::{PerformanceStyle, Timing, name_hash, normal, uniform};
use crate::face::mesh::MeshSequence;

/// One synthetic person: neutral face and style.
pub(crate) struct Person {
    pub neutral: Vec<f64>,
    pub style: PerformanceStyle,
    seed: u64,
    index: u64,
}

/// The random stream of person `index` for purpose `tag` (independent of other people).
fn stream(seed: u64, index: u64, tag: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ tag.rotate_left(17));
    rng.set_stream(index);
    rng
}

impl Person {
    /// Person `index`: identity coefficients ~ N(0, identity_scale^2), clamped to +-3 sd.
    pub(crate) fn new(model: &ShapeModel, opts: &FromModelOptions, index: usize) -> Self {
        let index = index as u64;
        let mut rng = stream(opts.seed, index, name_hash("identity"));
        let mut neutral = model.mean.clone();
        for mode in &model.identity {
            let c = (normal(&mut rng) * opts.identity_scale).clamp(-3.0, 3.0);
            for (n, d) in neutral.iter_mut().zip(mode) {
                *n += c * d;
            }
        }
        let mut srng = stream(opts.seed, index, name_hash("style"));
        Person {
            neutral,
            style: PerformanceStyle::draw(&mut srng),
            seed: opts.seed,
            index,
        }
    }
}

/// Neck pivot relative to the face, as a fraction of the face height (below and behind).
fn pivot(neutral: &[f64]) -> Vector3<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in neutral.chunks_exact(3) {
        lo = lo.min(v[1]);
        hi = hi.max(v[1]);
        zlo = zlo.min(v[2]);
        zhi = zhi.max(v[2]);
    }
    let h = (hi - lo).max(1e-9);
    Vector3::new(0.0, lo - 0.2 * h, zhi - 0.9 * h.max(zhi - zlo))
}

/// Builds the sequence of `person` performing `recipe`.
pub(crate) fn sequence(
    model: &ShapeModel,
    person: &Person,
    recipe: &Recipe,
    opts: &FromModelOptions,
) -> MeshSequence {
    let mut rng = stream(person.seed, person.index, name_hash(&recipe.name));
    let style = person.style.for_expression(&mut rng);
    // Per shape: index, weight and timing. Later parts lag; the two sides of a part lag each
    // other by the person's side lead, so the mix changes along the sequence.
    let mut active: Vec<(usize, f64, Timing)> = Vec::new();
    let n_parts = recipe.parts.len().max(1) as f64;
    for (k, part) in recipe.parts.iter().enumerate() {
        let include = !part.optional || uniform(&mut rng, 0.0, 1.0) < 0.5;
        let jitter = uniform(&mut rng, 1.0 - style.mix_jitter, 1.0 + style.mix_jitter);
        let amount = if part.optional {
            uniform(&mut rng, 0.3, 1.0)
        } else {
            1.0
        };
        let lag_k = style.lag * (k as f64 + uniform(&mut rng, 0.0, 1.0)) / n_parts;
        let w = part.weight * jitter * amount * style.intensity;
        for &s in &part.shapes {
            let (gain, lead) = match model.shapes[s].side {
                ShapeSide::Left => (1.0 + style.asymmetry, -0.5 * style.side_lead),
                ShapeSide::Right => (1.0 - style.asymmetry, 0.5 * style.side_lead),
                ShapeSide::Centre => (1.0, 0.0),
            };
            let timing = Timing::for_part(&style, lag_k + lead, &mut rng);
            if include {
                active.push((s, w * gain, timing));
            }
        }
    }
    let t_len = opts.frames;
    let mut frames = Vec::with_capacity(t_len);
    let mut envelope = Vec::with_capacity(t_len);
    for t in 0..t_len {
        let u = t as f64 / (t_len - 1) as f64;
        let mut f = person.neutral.clone();
        let mut env: f64 = 0.0;
        for (s, w, timing) in &active {
            let a = timing.activation(u);
            env = env.max(a);
            if a == 0.0 {
                continue;
            }
            let aw = a * w;
            for (x, d) in f.iter_mut().zip(&model.shapes[*s].delta) {
                *x += aw * d;
            }
        }
        if t > 0 && opts.noise_mm > 0.0 {
            for x in f.iter_mut() {
                *x += opts.noise_mm * normal(&mut rng);
            }
        }
        envelope.push(env);
        frames.push(f);
    }
    let n = model.n_vertices();
    let seq = MeshSequence::new(n, frames).expect("frames built with the model's vertex count");
    if !opts.head_motion {
        return seq;
    }
    let h = style.head;
    let phases: Vec<f64> = (0..6)
        .map(|_| uniform(&mut rng, 0.0, std::f64::consts::TAU))
        .collect();
    let p = pivot(&person.neutral);
    let poses: Vec<Matrix4<f64>> = (0..t_len)
        .map(|t| {
            let u = t as f64 / (t_len - 1) as f64;
            // Sways that start at zero, so frame 0's pose is the identity.
            let sway = |k: usize| {
                let w = std::f64::consts::TAU * h.cycles * (1.0 + 0.3 * k as f64);
                (w * u + phases[k]).sin() - phases[k].sin()
            };
            let yaw = (h.yaw_deg * sway(0)).to_radians();
            let pitch = (h.pitch_deg * sway(1) + h.nod_deg * envelope[t]).to_radians();
            let roll = (h.roll_deg * sway(2)).to_radians();
            let r = Rotation3::from_euler_angles(pitch, yaw, roll);
            let shift = Vector3::new(sway(3), sway(4), sway(5)) * h.shift_mm;
            let tr = p - r * p + shift;
            let mut m = r.to_homogeneous();
            m[(0, 3)] = tr.x;
            m[(1, 3)] = tr.y;
            m[(2, 3)] = tr.z;
            m
        })
        .collect();
    seq.with_head_pose(poses)
        .expect("one pose per frame by construction")
}
