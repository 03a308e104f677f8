//! [`FaceModel`]: fitting the decomposable generative model from a dataset (method note
//! §1-3) and its accessors.

use std::collections::HashMap;
use std::sync::OnceLock;

use faer::Mat;

use super::ModelError;
use super::bilinear::{Decomposition, GeometryBasis, MotionBasis, decompose_with_gram, gram_of};
use super::column_major::ColumnMajor;
use super::config::FitConfig;
use super::embedding::angles_of;
use super::fit_pass::{SequenceFit, Stacked, stacked_coefficients};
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

/// Receives (work blocks done, work blocks in all) while fitting; called from worker
/// threads.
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

    /// [`FaceModel::fit_with_frames`] reporting progress as work blocks finish.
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

        // Every frame must be finite. The frames the fit uses are checked for free: a
        // non-finite one makes its F_e Gram matrix non-finite. Only the frames left out are
        // scanned up front; either way the error comes from one ordered scan.
        let unused_bad = tasks.iter().flatten().any(|(si, _, kept)| {
            let frames = data.sequences[*si].frames.frames();
            (0..frames.len())
                .filter(|t| kept.binary_search(t).is_err())
                .any(|t| frames[t].iter().any(|v| !v.is_finite()))
        });
        if unused_bad {
            return Err(first_non_finite(data));
        }

        // Each solver's operator row-major, as the fitting kernels read it.
        let operators: Vec<Vec<f64>> = solvers
            .iter()
            .map(|s| {
                let a = s.operator();
                (0..a.nrows())
                    .flat_map(|r| (0..a.ncols()).map(move |c| a[(r, c)]))
                    .collect()
            })
            .collect();
        let sequences: Vec<Vec<SequenceFit<'_>>> = (0..ne)
            .map(|e| {
                (0..np)
                    .map(|p| {
                        let (si, solver, kept) = &tasks[p][e];
                        let frames = data.sequences[*si].frames.frames();
                        SequenceFit {
                            frames: kept.iter().map(|&t| frames[t].as_slice()).collect(),
                            neutral: &gamma[p * d..(p + 1) * d],
                            operator: &operators[*solver],
                        }
                    })
                    .collect()
            })
            .collect();
        let stacked = stacked_coefficients(&sequences, d, k, progress);
        drop(sequences);
        if stacked
            .iter()
            .any(|s| !super::linalg::all_finite(s.gram.as_ref()))
        {
            return Err(first_non_finite(data));
        }

        let gamma = ColumnMajor::new(gamma, d, np).expect("gamma is 3N x P");
        let gram = gram_of(&gamma);
        let geo = decompose_with_gram(gamma, gram.as_ref(), cfg.geometry_dims)?;
        let geometry = GeometryBasis {
            d: geo.basis,
            styles: geo.styles,
            mean: geo.mean,
        };
        let mut motion = Vec::with_capacity(ne);
        for Stacked { f, gram } in stacked {
            let Decomposition {
                basis,
                styles,
                mean,
                ..
            } = decompose_with_gram(f, gram.as_ref(), cfg.motion_dims)?;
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

/// The first non-finite coordinate of the dataset, in sequence, frame and vertex order, as
/// an error (a generic numeric error if there is none, i.e. the fit overflowed).
fn first_non_finite(data: &Dataset) -> ModelError {
    for (i, s) in data.sequences.iter().enumerate() {
        for (t, f) in s.frames.frames().iter().enumerate() {
            if let Some(j) = f.iter().position(|v| !v.is_finite()) {
                return ModelError::Data(format!(
                    "sequence {} ({}/{}): frame {t}, vertex {}: non-finite coordinate",
                    i,
                    s.person,
                    s.expression,
                    j / 3
                ));
            }
        }
    }
    ModelError::Numeric("the fit overflowed: the mapping coefficients are not finite".into())
}

/// Checks the dataset is a complete people x expressions grid of same-size frames and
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
