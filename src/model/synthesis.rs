//! Synthesis, eqs. 8-12: v(theta) = T[D(gamma(s_g - s_bar) + s_bar) + tau C_e(s_b)^T psi(theta)],
//! the geometry alone, and the prepared fast path for repeated frames of one style.

use nalgebra::{Isometry3, Matrix3, Vector3};

use super::kernels::synth_frame;
use super::{FaceModel, Grbf, ModelError};

/// A synthesis style: weights over the training people for geometry (alpha) and motion
/// (beta), caricature gamma, intensity tau and an optional rigid head pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Style {
    /// Geometry weights, one per training person (eq. 9; sum 1).
    pub alpha: Vec<f64>,
    /// Motion weights, one per training person (eq. 9; sum 1).
    pub beta: Vec<f64>,
    /// Caricature (eq. 11): 0 mean face, 1 the face, > 1 exaggerated.
    pub gamma: f64,
    /// Motion intensity (eq. 12).
    pub tau: f64,
    /// Head pose T_alpha (face -> world); None = identity.
    pub head_pose: Option<Isometry3<f64>>,
}

impl Style {
    /// Equal weights over `p` people, gamma = tau = 1: the mean face with the mean motion.
    pub fn mean(p: usize) -> Style {
        Style::weighted(vec![1.0 / p.max(1) as f64; p])
    }

    /// Training person `i` of `p` (geometry and motion), gamma = tau = 1.
    pub fn person(p: usize, i: usize) -> Style {
        let mut w = vec![0.0; p];
        if let Some(x) = w.get_mut(i) {
            *x = 1.0;
        }
        Style::weighted(w)
    }

    /// The same weights `w` for geometry and motion, gamma = tau = 1.
    fn weighted(w: Vec<f64>) -> Style {
        Style {
            alpha: w.clone(),
            beta: w,
            gamma: 1.0,
            tau: 1.0,
            head_pose: None,
        }
    }

    /// A style from named person weights (None = the mean style); each list must name known
    /// people at most once and sum to 1 (eq. 9).
    pub fn from_weights(
        model: &FaceModel,
        geometry: Option<&[(String, f64)]>,
        motion: Option<&[(String, f64)]>,
        gamma: f64,
        tau: f64,
    ) -> Result<Style, ModelError> {
        let p = model.people().len();
        let mean = Style::mean(p);
        let weights =
            |list: Option<&[(String, f64)]>, what: &str| -> Result<Vec<f64>, ModelError> {
                let Some(list) = list else {
                    return Ok(mean.alpha.clone());
                };
                let mut w = vec![0.0; p];
                let mut seen = vec![false; p];
                for (name, x) in list {
                    let i = model.require_person(name)?;
                    if seen[i] {
                        return Err(ModelError::Input(format!(
                            "{what} weights name {name} twice"
                        )));
                    }
                    if !x.is_finite() {
                        return Err(ModelError::Input(format!(
                            "{what} weight of {name} is not finite"
                        )));
                    }
                    seen[i] = true;
                    w[i] = *x;
                }
                let sum: f64 = w.iter().sum();
                if (sum - 1.0).abs() > 1e-6 {
                    return Err(ModelError::Input(format!(
                        "{what} weights sum to {sum}, they must sum to 1 (eq. 9)"
                    )));
                }
                Ok(w)
            };
        if !gamma.is_finite() || !tau.is_finite() {
            return Err(ModelError::Input(format!(
                "gamma ({gamma}) and tau ({tau}) must be finite"
            )));
        }
        Ok(Style {
            alpha: weights(geometry, "geometry")?,
            beta: weights(motion, "motion")?,
            gamma,
            tau,
            head_pose: None,
        })
    }
}

/// sum_i w_i s^i over style vectors (missing weights count as 0).
pub(crate) fn mix(weights: &[f64], styles: &[Vec<f64>], dim: usize) -> Vec<f64> {
    let mut s = vec![0.0; dim];
    for (w, st) in weights.iter().zip(styles) {
        for (a, b) in s.iter_mut().zip(st) {
            *a += w * b;
        }
    }
    s
}

impl FaceModel {
    /// Geometry style gamma(s_g - s_bar) + s_bar for weights `alpha`.
    pub fn geometry_style(&self, alpha: &[f64], gamma: f64) -> Vec<f64> {
        let g = &self.geometry;
        let s = mix(alpha, &g.styles, g.mean.len());
        s.iter()
            .zip(&g.mean)
            .map(|(s, m)| gamma * (s - m) + m)
            .collect()
    }

    /// The face D(gamma(s_g - s_bar) + s_bar) for geometry weights `alpha` (eq. 11), flat 3N mm.
    pub fn geometry(&self, alpha: &[f64], gamma: f64) -> Vec<f64> {
        self.geometry.face(&self.geometry_style(alpha, gamma))
    }

    /// Motion style s_b = sum_j beta_j s_b^{j,e}.
    ///
    /// # Panics
    /// If `expression` is out of range.
    pub fn motion_style(&self, expression: usize, beta: &[f64]) -> Vec<f64> {
        let mb = &self.motion[expression];
        mix(beta, &mb.styles, mb.mean.len())
    }

    /// Full synthesis (eqs. 8-12) of `expression` at phase `theta`: flat 3N mm.
    ///
    /// # Panics
    /// If `expression >= expressions().len()` (use [`FaceModel::expression_index`]).
    pub fn synthesize(&self, expression: usize, style: &Style, theta: f64) -> Vec<f64> {
        let mut v = self.geometry(&style.alpha, style.gamma);
        let s = self.motion_style(expression, &style.beta);
        self.add_motion(expression, &s, theta, style.tau, &mut v);
        if let Some(pose) = &style.head_pose {
            apply_pose(pose, &mut v);
        }
        v
    }

    /// v += tau C_e(s)^T psi(theta).
    pub(crate) fn add_motion(
        &self,
        expression: usize,
        s: &[f64],
        theta: f64,
        tau: f64,
        v: &mut [f64],
    ) {
        let mb = &self.motion[expression];
        let b = mb.coefficient_vec(s);
        let psi = self.grbf.psi_vec(theta);
        let d = 3 * self.n_vertices;
        for (k, p) in psi.iter().enumerate() {
            let w = tau * p;
            for (o, c) in v.iter_mut().zip(&b[k * d..(k + 1) * d]) {
                *o += w * c;
            }
        }
    }

    /// The fast path: C(s_b) scaled by tau and the styled geometry (head pose folded in) for
    /// `vertices` (None = all), in f32, computed once; each frame is then one small mat-vec.
    ///
    /// # Panics
    /// If `expression` or a vertex index is out of range (see [`FaceModel::try_prepare`]).
    pub fn prepare(
        &self,
        expression: usize,
        style: &Style,
        vertices: Option<&[usize]>,
    ) -> Prepared {
        match self.try_prepare(expression, style, vertices) {
            Ok(p) => p,
            Err(e) => panic!("FaceModel::prepare: {e}"),
        }
    }

    /// [`FaceModel::prepare`] returning an error for a bad expression or vertex index.
    pub fn try_prepare(
        &self,
        expression: usize,
        style: &Style,
        vertices: Option<&[usize]>,
    ) -> Result<Prepared, ModelError> {
        let n = self.n_vertices;
        if expression >= self.motion.len() {
            return Err(ModelError::Input(format!(
                "expression index {expression} out of range ({} expressions)",
                self.motion.len()
            )));
        }
        let verts: Vec<usize> = match vertices {
            Some(v) => {
                if let Some(&bad) = v.iter().find(|&&i| i >= n) {
                    return Err(ModelError::Input(format!(
                        "vertex {bad} out of range ({n} vertices)"
                    )));
                }
                v.to_vec()
            }
            None => (0..n).collect(),
        };
        let len = 3 * verts.len();
        let d = 3 * n;
        let k = self.grbf.dim();
        let mb = &self.motion[expression];
        let s = self.motion_style(expression, &style.beta);
        let sg = self.geometry_style(&style.alpha, style.gamma);
        let geo = &self.geometry.d;
        // Rows of D and E for the chosen coordinates only.
        let row_dot = |m: &super::ColumnMajor, row: usize, w: &[f64]| -> f64 {
            w.iter().enumerate().map(|(j, x)| m[(row, j)] * x).sum()
        };
        let mut base = vec![0.0f64; len];
        let mut coef = vec![0.0f64; k * len];
        for (vi, &v) in verts.iter().enumerate() {
            for c in 0..3 {
                base[3 * vi + c] = row_dot(geo, 3 * v + c, &sg);
                for kk in 0..k {
                    coef[kk * len + 3 * vi + c] =
                        style.tau * row_dot(&mb.e, kk * d + 3 * v + c, &s);
                }
            }
        }
        if let Some(pose) = &style.head_pose {
            apply_pose(pose, &mut base);
            let r = pose.rotation.to_rotation_matrix().into_inner();
            for kk in 0..k {
                rotate(&r, &mut coef[kk * len..(kk + 1) * len]);
            }
        }
        Ok(Prepared {
            grbf: self.grbf.clone(),
            base: base.iter().map(|&x| x as f32).collect(),
            coef: coef.iter().map(|&x| x as f32).collect(),
            len,
            vertices: verts,
        })
    }
}

/// p <- R p + t for every vertex of a flat frame.
pub(crate) fn apply_pose(pose: &Isometry3<f64>, v: &mut [f64]) {
    for c in v.chunks_exact_mut(3) {
        let p = pose.transform_point(&nalgebra::Point3::new(c[0], c[1], c[2]));
        c.copy_from_slice(&[p.x, p.y, p.z]);
    }
}

fn rotate(r: &Matrix3<f64>, v: &mut [f64]) {
    for c in v.chunks_exact_mut(3) {
        let p = r * Vector3::new(c[0], c[1], c[2]);
        c.copy_from_slice(&[p.x, p.y, p.z]);
    }
}

/// Style-dependent coefficients of one expression for a vertex subset, ready for per-frame
/// evaluation: frame(theta) = base + sum_k psi_k(theta) coef_k, in f32.
#[derive(Clone, Debug)]
pub struct Prepared {
    grbf: Grbf,
    base: Vec<f32>,
    coef: Vec<f32>,
    len: usize,
    vertices: Vec<usize>,
}

impl Prepared {
    /// Writes the frame at phase `theta` (flat xyz of the chosen vertices, mm) into `out`;
    /// writes min(out.len(), len()) values.
    pub fn frame(&self, theta: f64, out: &mut [f32]) {
        let k = self.grbf.dim();
        let mut stack = [0.0f32; 64];
        let mut heap = Vec::new();
        let p32: &mut [f32] = if k <= stack.len() {
            &mut stack[..k]
        } else {
            heap.resize(k, 0.0);
            &mut heap
        };
        self.grbf.psi_f32(theta, p32);
        synth_frame(out, &self.base, &self.coef, p32, self.len);
    }

    /// Values per frame: 3 x the number of vertices.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no vertex was chosen.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The vertices evaluated, in output order.
    pub fn vertices(&self) -> &[usize] {
        &self.vertices
    }

    /// Bytes read per frame (coefficients and base), for bandwidth figures.
    pub fn bytes_per_frame(&self) -> usize {
        4 * (self.coef.len() + self.base.len())
    }
}
