//! [`FaceModel`]: fitting the decomposable generative model from a dataset (method note
//! §1-3) and its accessors.

use std::collections::HashMap;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use super::ModelError;
use super::bilinear::{Decomposition, GeometryBasis, MotionBasis, SvdMethod, decompose};
use super::config::FitConfig;
use super::embedding::angles_of;
use super::grbf::{Grbf, MappingSolver};
use crate::face::{Dataset, FeatureMap, Polygons};

/// The fitted model: geometry basis D with per-person styles, and for each expression a
/// motion basis E_e with per-person styles, over one GRBF basis.
#[derive(Clone, Debug)]
pub struct FaceModel {
    pub(crate) config: FitConfig,
    pub(crate) grbf: Grbf,
    pub(crate) people: Vec<String>,
    pub(crate) expressions: Vec<String>,
    pub(crate) n_vertices: usize,
    pub(crate) fps: f64,
    pub(crate) features: FeatureMap,
    pub(crate) topology: Polygons,
    /// [person][expression] -> every frame's angle.
    pub(crate) thetas: Vec<Vec<Vec<f64>>>,
    pub(crate) geometry: GeometryBasis,
    pub(crate) motion: Vec<MotionBasis>,
    pub(crate) fapu: Option<Vec<(String, f64)>>,
    /// Per expression, the Gram matrix of the unstacked motion basis (new-person fits).
    pub(crate) basis_gram: Vec<OnceLock<Mat<f64>>>,
}

/// Receives (sequences done, sequences in all) while fitting; called from worker threads.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

impl FaceModel {
    /// Fits the model on every frame of every sequence.
    pub fn fit(data: &Dataset, cfg: &FitConfig) -> Result<FaceModel, ModelError> {
        Self::fit_with_progress(data, cfg, &|_, _| true, &|_, _| {})
    }

    /// Fits using only the frames for which `keep(t, T)` is true (the held-out protocol); the
    /// kept frames keep their original theta_t (the embedding is of the whole sequence) and
    /// the geometry is still each person's frame-0 neutral.
    pub fn fit_with_frames(
        data: &Dataset,
        cfg: &FitConfig,
        keep: &dyn Fn(usize, usize) -> bool,
    ) -> Result<FaceModel, ModelError> {
        Self::fit_with_progress(data, cfg, keep, &|_, _| {})
    }

    /// [`FaceModel::fit_with_frames`] reporting progress per fitted sequence.
    pub fn fit_with_progress(
        data: &Dataset,
        cfg: &FitConfig,
        keep: &dyn Fn(usize, usize) -> bool,
        progress: Progress<'_>,
    ) -> Result<FaceModel, ModelError> {
        cfg.validate()?;
        let people = data.people();
        let expressions = data.expressions();
        let grid = check_dataset(data, &people, &expressions)?;
        let n = data.n_vertices();
        let d = 3 * n;
        let grbf = Grbf::new(cfg.centres, cfg.kernel);
        let k = grbf.dim();
        let l = k * d;
        let (np, ne) = (people.len(), expressions.len());

        // Geometry: mean over expressions of each person's neutral frame.
        let mut gamma = vec![0.0; d * np];
        for (p, row) in grid.iter().enumerate() {
            let col = &mut gamma[p * d..(p + 1) * d];
            for &si in row {
                for (g, y) in col.iter_mut().zip(data.sequences[si].frames.neutral()) {
                    *g += y;
                }
            }
            col.iter_mut().for_each(|g| *g /= ne as f64);
        }

        // Angles, kept frames and one solver per distinct set of kept angles.
        let mut thetas = vec![vec![Vec::new(); ne]; np];
        let mut solvers: Vec<MappingSolver> = Vec::new();
        let mut solver_of: HashMap<Vec<u64>, usize> = HashMap::new();
        let mut tasks: Vec<Vec<(usize, usize, Vec<usize>)>> = vec![Vec::with_capacity(ne); np];
        for (p, row) in grid.iter().enumerate() {
            for (e, &si) in row.iter().enumerate() {
                let seq = &data.sequences[si];
                let frames = seq.frames.frames();
                let th = angles_of(cfg.embedding, frames);
                let kept: Vec<usize> = (0..frames.len())
                    .filter(|&t| keep(t, frames.len()))
                    .collect();
                if kept.is_empty() {
                    return Err(ModelError::Data(format!(
                        "sequence {}/{}: no frame left to fit",
                        seq.person, seq.expression
                    )));
                }
                let kept_th: Vec<f64> = kept.iter().map(|&t| th[t]).collect();
                let key: Vec<u64> = kept_th.iter().map(|t| t.to_bits()).collect();
                let s = match solver_of.get(&key) {
                    Some(&s) => s,
                    None => {
                        solvers.push(MappingSolver::new(&grbf, &kept_th, cfg.side, cfg.lambda)?);
                        solver_of.insert(key, solvers.len() - 1);
                        solvers.len() - 1
                    }
                };
                tasks[p].push((si, s, kept));
                thetas[p][e] = th;
            }
        }

        // Mapping coefficients straight into F_e (column p = row-major vec of C^{p,e}).
        let mut f: Vec<Vec<f64>> = (0..ne).map(|_| vec![0.0; l * np]).collect();
        let mut jobs: Vec<Job<'_>> = Vec::with_capacity(np * ne);
        for (e, fe) in f.iter_mut().enumerate() {
            for (p, col) in fe.chunks_mut(l).enumerate() {
                let (si, solver, kept) = &tasks[p][e];
                jobs.push(Job {
                    col,
                    person: p,
                    sequence: *si,
                    solver: *solver,
                    kept,
                });
            }
        }
        let done = AtomicUsize::new(0);
        let total = jobs.len();
        let threads = std::thread::available_parallelism()
            .map(|t| t.get())
            .unwrap_or(1)
            .min(total)
            .max(1);
        let per = total.div_ceil(threads);
        let (gamma, solvers, done) = (&gamma, &solvers, &done);
        std::thread::scope(|scope| {
            let mut rest = jobs;
            while !rest.is_empty() {
                let tail = rest.split_off(per.min(rest.len()));
                let chunk = std::mem::replace(&mut rest, tail);
                scope.spawn(move || {
                    for job in chunk {
                        let frames = data.sequences[job.sequence].frames.frames();
                        let used: Vec<&[f64]> =
                            job.kept.iter().map(|&t| frames[t].as_slice()).collect();
                        let g = &gamma[job.person * d..(job.person + 1) * d];
                        fit_sequence(job.col, solvers[job.solver].operator(), &used, g, k);
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                    }
                });
            }
        });

        let geo = decompose(
            MatRef::from_column_major_slice(gamma, d, np),
            cfg.geometry_dims,
            SvdMethod::Gram,
        )?;
        let geometry = GeometryBasis {
            d: geo.basis,
            styles: geo.styles,
            mean: geo.mean,
        };
        let mut motion = Vec::with_capacity(ne);
        for fe in &f {
            let Decomposition {
                basis,
                styles,
                mean,
                ..
            } = decompose(
                MatRef::from_column_major_slice(fe, l, np),
                cfg.motion_dims,
                SvdMethod::Gram,
            )?;
            motion.push(MotionBasis {
                e: basis,
                styles,
                mean,
                dim: k,
            });
        }
        Ok(FaceModel {
            config: cfg.clone(),
            grbf,
            people,
            expressions,
            n_vertices: n,
            fps: data.fps,
            features: data.features.clone(),
            topology: data.topology.clone(),
            thetas,
            geometry,
            motion,
            fapu: None,
            basis_gram: (0..ne).map(|_| OnceLock::new()).collect(),
        })
    }

    /// The options the model was fitted with.
    pub fn config(&self) -> &FitConfig {
        &self.config
    }

    /// Training people, in dataset order.
    pub fn people(&self) -> &[String] {
        &self.people
    }

    /// Expressions, in dataset order.
    pub fn expressions(&self) -> &[String] {
        &self.expressions
    }

    /// Vertex count N.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Capture rate of the training data, frames per second.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// MPEG-4 feature point -> vertex map of the training data.
    pub fn features(&self) -> &FeatureMap {
        &self.features
    }

    /// Polygons of the training meshes (empty when unknown).
    pub fn topology(&self) -> &Polygons {
        &self.topology
    }

    /// The GRBF basis.
    pub fn grbf(&self) -> &Grbf {
        &self.grbf
    }

    /// Angle of every frame of training person `person`'s sequence of `expression` (frame t
    /// at index t; the fit used the kept frames at these angles). Empty for a bad index.
    pub fn thetas(&self, person: usize, expression: usize) -> &[f64] {
        self.thetas
            .get(person)
            .and_then(|r| r.get(expression))
            .map(|v| v.as_slice())
            .unwrap_or(&[])
    }

    /// Geometry basis D, styles s_g^p and their mean.
    pub fn geometry_basis(&self) -> &GeometryBasis {
        &self.geometry
    }

    /// Motion basis E_e of `expression`, styles s_b^{p,e} and their mean.
    ///
    /// # Panics
    /// If `expression >= expressions().len()` (use [`FaceModel::expression_index`]).
    pub fn motion_basis(&self, expression: usize) -> &MotionBasis {
        &self.motion[expression]
    }

    /// Index of the expression called `name`.
    pub fn expression_index(&self, name: &str) -> Option<usize> {
        self.expressions.iter().position(|e| e == name)
    }

    /// Index of the training person called `name`.
    pub fn person_index(&self, name: &str) -> Option<usize> {
        self.people.iter().position(|p| p == name)
    }

    /// [`FaceModel::expression_index`] with an error naming the known expressions.
    pub fn require_expression(&self, name: &str) -> Result<usize, ModelError> {
        self.expression_index(name)
            .ok_or_else(|| ModelError::UnknownExpression {
                name: name.to_string(),
                known: self.expressions.join(", "),
            })
    }

    /// [`FaceModel::person_index`] with an error naming the known people.
    pub fn require_person(&self, name: &str) -> Result<usize, ModelError> {
        self.person_index(name)
            .ok_or_else(|| ModelError::UnknownPerson {
                name: name.to_string(),
                known: self.people.join(", "),
            })
    }

    /// Raw FAPU distances (name, mm) recorded with the model, if any.
    pub fn fapu_distances(&self) -> Option<&[(String, f64)]> {
        self.fapu.as_deref()
    }

    /// Records raw FAPU distances (name, mm) to be stored in the model file.
    pub fn set_fapu_distances(&mut self, distances: Option<Vec<(String, f64)>>) {
        self.fapu = distances;
    }
}

/// One sequence's share of the fit: where its coefficients go and what they come from.
struct Job<'a> {
    col: &'a mut [f64],
    person: usize,
    sequence: usize,
    solver: usize,
    kept: &'a [usize],
}

/// Writes C (row-major, i.e. C^T column-major d x K) of one
/// sequence into `col`, C^T = M^T A^T with M^T the d x n motion of the used frames.
fn fit_sequence(col: &mut [f64], a: MatRef<'_, f64>, frames: &[&[f64]], g: &[f64], k: usize) {
    let d = g.len();
    let mut mt = Mat::<f64>::zeros(d, frames.len());
    for (t, f) in frames.iter().enumerate() {
        for ((o, y), gv) in mt.col_as_slice_mut(t).iter_mut().zip(f.iter()).zip(g) {
            *o = y - gv;
        }
    }
    let dst = MatMut::from_column_major_slice_mut(col, d, k);
    matmul(
        dst,
        Accum::Replace,
        mt.as_ref(),
        a.transpose(),
        1.0,
        Par::Seq,
    );
}

/// Checks the dataset is a complete people x expressions grid of finite, same-size frames and
/// returns grid[p][e] = sequence index.
fn check_dataset(
    data: &Dataset,
    people: &[String],
    expressions: &[String],
) -> Result<Vec<Vec<usize>>, ModelError> {
    if data.sequences.is_empty() {
        return Err(ModelError::Data("the dataset has no sequences".into()));
    }
    let n = data.n_vertices();
    if n == 0 {
        return Err(ModelError::Data("the dataset has no vertices".into()));
    }
    let mut grid = vec![vec![usize::MAX; expressions.len()]; people.len()];
    for (i, s) in data.sequences.iter().enumerate() {
        let name = format!("sequence {} ({}/{})", i, s.person, s.expression);
        if s.frames.n_vertices() != n {
            return Err(ModelError::Data(format!(
                "{name}: {} vertices, the first sequence has {n}",
                s.frames.n_vertices()
            )));
        }
        if s.frames.n_frames() == 0 {
            return Err(ModelError::Data(format!("{name}: no frames")));
        }
        for (t, f) in s.frames.frames().iter().enumerate() {
            if let Some(j) = f.iter().position(|v| !v.is_finite()) {
                return Err(ModelError::Data(format!(
                    "{name}: frame {t}, vertex {}: non-finite coordinate",
                    j / 3
                )));
            }
        }
        let p = people.iter().position(|x| *x == s.person).unwrap_or(0);
        let e = expressions
            .iter()
            .position(|x| *x == s.expression)
            .unwrap_or(0);
        if grid[p][e] != usize::MAX {
            return Err(ModelError::Data(format!(
                "{name}: a second sequence of {}/{}",
                s.person, s.expression
            )));
        }
        grid[p][e] = i;
    }
    for (p, row) in grid.iter().enumerate() {
        for (e, &si) in row.iter().enumerate() {
            if si == usize::MAX {
                return Err(ModelError::Data(format!(
                    "no sequence of person {} performing {} (the model needs every person in every expression)",
                    people[p], expressions[e]
                )));
            }
        }
    }
    if let Some(v) = data.features.max_vertex()
        && v >= n
    {
        return Err(ModelError::Data(format!(
            "feature map uses vertex {v} but meshes have {n} vertices"
        )));
    }
    Ok(grid)
}
