//! [`Fitter`]: fitting the decomposable generative model from a dataset (method note §1-3),
//! step by step, with buffers that can be kept from one fit to the next.
//!
//! A fit writes its stacked coefficient matrices F_e (30 MB on the benchmark case) once and
//! turns them into the model's bases in place. Fresh memory for them costs a page fault per
//! 4 KB page on first write: about 8,000 faults, a third of a 60 ms fit on a 2-core VM. A
//! caller that fits again and again (the evaluation protocols fit 2 + 2P models) hands each
//! model it is done with back to the [`Fitter`] ([`Fitter::recycle`]), and the next fit writes
//! into that model's memory, already resident, instead. Nothing about the process's
//! allocator is changed.

use std::collections::HashMap;
use std::sync::OnceLock;

use super::ModelError;
use super::bilinear::{Decomposition, GeometryBasis, MotionBasis, decompose_with_gram, gram_of};
use super::column_major::ColumnMajor;
use super::config::FitConfig;
use super::embedding::angles_of;
use super::fit_pass::{Scratch, SequenceFit, Stacked, stacked_coefficients};
use super::generative::FaceModel;
use super::grbf::{Grbf, MappingSolver};
use super::parallel::thread_count;
use crate::face::Dataset;

/// Fits [`FaceModel`]s, keeping the memory of models handed back with [`Fitter::recycle`]
/// for the next fit. A fit's result does not depend on what was recycled.
///
/// ```no_run
/// # use fapstream::face::Dataset;
/// # use fapstream::model::{FitConfig, Fitter};
/// # fn folds(data: &[Dataset]) -> Result<(), fapstream::model::ModelError> {
/// let mut fitter = Fitter::new();
/// for fold in data {
///     let model = fitter.fit(fold, &FitConfig::default())?;
///     // ... use the model ...
///     fitter.recycle(model);
/// }
/// # Ok(()) }
/// ```
#[derive(Debug, Default)]
pub struct Fitter {
    /// Spare buffers from recycled models, their contents stale.
    spare: Vec<Vec<f64>>,
    /// The fitting pass's per-thread buffers, kept from the last fit.
    scratch: Vec<Scratch>,
}

/// One sequence's part of the fit: its dataset index, its solver and the frames it keeps.
struct Task {
    sequence: usize,
    solver: usize,
    kept: Vec<usize>,
}

/// The fit's plan: every sequence's angles, kept frames and solver (one per distinct set of
/// kept angles).
struct Plan {
    /// [person][expression] -> every frame's angle.
    thetas: Vec<Vec<Vec<f64>>>,
    /// [person][expression] -> the sequence's task.
    tasks: Vec<Vec<Task>>,
    solvers: Vec<MappingSolver>,
}

/// Receives (work blocks done, work blocks in all) while fitting; called from worker
/// threads.
pub type FitProgress<'a> = &'a (dyn Fn(usize, usize) + Sync);

impl FaceModel {
    /// Fits the model on every frame of every sequence, in fresh memory (a caller that fits
    /// repeatedly keeps a [`Fitter`] instead).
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
        progress: FitProgress<'_>,
    ) -> Result<FaceModel, ModelError> {
        Fitter::new().fit_with_progress(data, cfg, keep, progress)
    }
}

impl Fitter {
    /// A fitter with no spare memory yet.
    pub fn new() -> Fitter {
        Fitter::default()
    }

    /// Keeps `model`'s bases for reuse by the next fits (the model is consumed).
    pub fn recycle(&mut self, model: FaceModel) {
        self.spare.push(model.geometry.d.into_vec());
        for mb in model.motion {
            self.spare.push(mb.e.into_vec());
        }
        // The largest first, so that [`Fitter::buffer`] finds one quickly.
        self.spare.sort_by_key(|b| std::cmp::Reverse(b.capacity()));
    }

    /// Fits the model on every frame of every sequence.
    pub fn fit(&mut self, data: &Dataset, cfg: &FitConfig) -> Result<FaceModel, ModelError> {
        self.fit_with_progress(data, cfg, &|_, _| true, &|_, _| {})
    }

    /// Fits using only the frames for which `keep(t, T)` is true (the held-out protocol); the
    /// kept frames keep their original theta_t (the embedding is of the whole sequence) and
    /// the geometry is still each person's frame-0 neutral.
    pub fn fit_with_frames(
        &mut self,
        data: &Dataset,
        cfg: &FitConfig,
        keep: &dyn Fn(usize, usize) -> bool,
    ) -> Result<FaceModel, ModelError> {
        self.fit_with_progress(data, cfg, keep, &|_, _| {})
    }

    /// [`Fitter::fit_with_frames`] reporting progress as work blocks finish.
    pub fn fit_with_progress(
        &mut self,
        data: &Dataset,
        cfg: &FitConfig,
        keep: &dyn Fn(usize, usize) -> bool,
        progress: FitProgress<'_>,
    ) -> Result<FaceModel, ModelError> {
        cfg.validate()?;
        let people = data.people();
        let expressions = data.expressions();
        let grid = check_dataset(data, &people, &expressions)?;
        let grbf = Grbf::new(cfg.centres, cfg.kernel);
        let plan = Plan::new(data, &grid, &grbf, cfg, keep)?;
        plan.check_left_out_frames(data)?;
        let threads = thread_count(cfg.threads);
        let gamma = self.neutral_geometries(data, &grid);
        let stacked = self.stacked(data, &plan, &gamma, grbf.dim(), threads, progress);
        if stacked
            .iter()
            .any(|s| !super::linalg::all_finite(s.gram.as_ref()))
        {
            return Err(first_non_finite(data));
        }
        let geometry = geometry_basis(gamma, people.len(), cfg, threads)?;
        let motion = motion_bases(stacked, grbf.dim(), cfg, threads)?;
        let ne = expressions.len();
        Ok(FaceModel {
            config: cfg.clone(),
            grbf,
            people,
            expressions,
            n_vertices: data.n_vertices(),
            fps: data.fps,
            features: data.features.clone(),
            topology: data.topology.clone(),
            thetas: plan.thetas,
            geometry,
            motion,
            fapu: None,
            basis_gram: (0..ne).map(|_| OnceLock::new()).collect(),
        })
    }

    /// An empty buffer with room for `len` values: a spare one if one is large enough.
    fn buffer(&mut self, len: usize) -> Vec<f64> {
        // The smallest spare buffer that fits (spares are sorted largest first).
        match self.spare.iter().rposition(|b| b.capacity() >= len) {
            Some(i) => {
                let mut b = self.spare.remove(i);
                b.clear();
                b
            }
            None => Vec::with_capacity(len),
        }
    }

    /// Gamma (3N x P, column p flat): the mean over expressions of each person's neutral
    /// frame.
    fn neutral_geometries(&mut self, data: &Dataset, grid: &[Vec<usize>]) -> Vec<f64> {
        let d = 3 * data.n_vertices();
        let mut gamma = self.buffer(d * grid.len());
        gamma.resize(d * grid.len(), 0.0);
        for (p, row) in grid.iter().enumerate() {
            let col = &mut gamma[p * d..(p + 1) * d];
            for &si in row {
                for (g, y) in col.iter_mut().zip(data.sequences[si].frames.neutral()) {
                    *g += y;
                }
            }
            col.iter_mut().for_each(|g| *g /= row.len() as f64);
        }
        gamma
    }

    /// The fitting pass: every expression's stacked coefficients F_e and F_e^T F_e.
    fn stacked(
        &mut self,
        data: &Dataset,
        plan: &Plan,
        gamma: &[f64],
        k: usize,
        threads: usize,
        progress: FitProgress<'_>,
    ) -> Vec<Stacked> {
        let d = 3 * data.n_vertices();
        let (np, ne) = (plan.tasks.len(), plan.tasks.first().map_or(0, Vec::len));
        // Each solver's operator row-major, as the fitting kernels read it.
        let operators: Vec<Vec<f64>> = plan
            .solvers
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
                        let task = &plan.tasks[p][e];
                        let frames = data.sequences[task.sequence].frames.frames();
                        SequenceFit {
                            frames: task.kept.iter().map(|&t| frames[t].as_slice()).collect(),
                            neutral: &gamma[p * d..(p + 1) * d],
                            operator: &operators[task.solver],
                        }
                    })
                    .collect()
            })
            .collect();
        let outputs = (0..ne).map(|_| self.buffer(k * d * np)).collect();
        stacked_coefficients(
            &sequences,
            d,
            k,
            threads,
            outputs,
            &mut self.scratch,
            progress,
        )
    }
}

impl Plan {
    /// Angles, kept frames and one solver per distinct set of kept angles.
    fn new(
        data: &Dataset,
        grid: &[Vec<usize>],
        grbf: &Grbf,
        cfg: &FitConfig,
        keep: &dyn Fn(usize, usize) -> bool,
    ) -> Result<Plan, ModelError> {
        let ne = grid.first().map_or(0, Vec::len);
        let mut thetas = vec![vec![Vec::new(); ne]; grid.len()];
        let mut solvers: Vec<MappingSolver> = Vec::new();
        let mut solver_of: HashMap<Vec<u64>, usize> = HashMap::new();
        let mut tasks: Vec<Vec<Task>> = (0..grid.len()).map(|_| Vec::with_capacity(ne)).collect();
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
                let solver = match solver_of.get(&key) {
                    Some(&s) => s,
                    None => {
                        solvers.push(MappingSolver::new(grbf, &kept_th, cfg.side, cfg.lambda)?);
                        solver_of.insert(key, solvers.len() - 1);
                        solvers.len() - 1
                    }
                };
                tasks[p].push(Task {
                    sequence: si,
                    solver,
                    kept,
                });
                thetas[p][e] = th;
            }
        }
        Ok(Plan {
            thetas,
            tasks,
            solvers,
        })
    }

    /// Every frame must be finite. The frames the fit uses are checked for free (a
    /// non-finite one makes its F_e Gram matrix non-finite); this scans only the frames left
    /// out. Either way the error comes from one ordered scan.
    fn check_left_out_frames(&self, data: &Dataset) -> Result<(), ModelError> {
        let bad = self.tasks.iter().flatten().any(|task| {
            let frames = data.sequences[task.sequence].frames.frames();
            (0..frames.len())
                .filter(|t| task.kept.binary_search(t).is_err())
                .any(|t| frames[t].iter().any(|v| !v.is_finite()))
        });
        if bad {
            Err(first_non_finite(data))
        } else {
            Ok(())
        }
    }
}

/// The geometry basis D and styles from Gamma (3N x P).
fn geometry_basis(
    gamma: Vec<f64>,
    np: usize,
    cfg: &FitConfig,
    threads: usize,
) -> Result<GeometryBasis, ModelError> {
    let d = gamma.len() / np.max(1);
    let gamma = ColumnMajor::new(gamma, d, np).expect("gamma is 3N x P");
    let gram = gram_of(&gamma);
    let geo = decompose_with_gram(gamma, gram.as_ref(), cfg.geometry_dims, threads)?;
    Ok(GeometryBasis {
        d: geo.basis,
        styles: geo.styles,
        mean: geo.mean,
    })
}

/// Each expression's motion basis E_e and styles from its F_e, in place.
fn motion_bases(
    stacked: Vec<Stacked>,
    k: usize,
    cfg: &FitConfig,
    threads: usize,
) -> Result<Vec<MotionBasis>, ModelError> {
    let mut motion = Vec::with_capacity(stacked.len());
    for Stacked { f, gram } in stacked {
        let Decomposition {
            basis,
            styles,
            mean,
            ..
        } = decompose_with_gram(f, gram.as_ref(), cfg.motion_dims, threads)?;
        motion.push(MotionBasis {
            e: basis,
            styles,
            mean,
            dim: k,
        });
    }
    Ok(motion)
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

#[cfg(test)]
pub(crate) mod tests {
    use std::num::NonZeroUsize;

    use super::*;
    use crate::face::MeshSequence;

    /// A small smooth dataset: `people` x 2 expressions x 12 frames of 40 vertices.
    pub(crate) fn small_dataset(people: usize) -> Dataset {
        let (n, t_len) = (40, 12);
        let frame = |p: usize, e: usize, t: usize| -> Vec<f64> {
            let a = (std::f64::consts::PI * t as f64 / t_len as f64).sin();
            (0..3 * n)
                .map(|i| {
                    let x = i as f64 * 0.37 + p as f64;
                    x.sin() * (1.0 + 0.1 * p as f64)
                        + a * (1.0 + e as f64) * (0.5 * x + 0.3 * p as f64).cos()
                        + 0.01 * ((i * 7 + t * 13 + p * 5) % 11) as f64
                })
                .collect()
        };
        Dataset::from_grid(people, 2, n, |p, e| {
            (0..t_len).map(|t| frame(p, e, t)).collect()
        })
        .expect("frames")
    }

    fn same(a: &FaceModel, b: &FaceModel) {
        assert_eq!(a.geometry.d, b.geometry.d);
        assert_eq!(a.geometry.styles, b.geometry.styles);
        for (x, y) in a.motion.iter().zip(&b.motion) {
            assert_eq!(x.e, y.e);
            assert_eq!(x.styles, y.styles);
            assert_eq!(x.mean, y.mean);
        }
        assert_eq!(a.thetas, b.thetas);
    }

    /// Where a fitter's pass scratch is, in no particular order.
    fn scratch_buffers(fitter: &Fitter) -> Vec<*const f64> {
        let mut v: Vec<_> = fitter.scratch.iter().flat_map(|s| s.buffers()).collect();
        v.sort();
        v
    }

    /// Fits into recycled memory equal fresh fits bit for bit, for a larger dataset after a
    /// smaller one and the other way round, on one thread and on several, and the recycled
    /// buffers (coefficients, and the pass's per-thread scratch) are the ones reused.
    #[test]
    fn recycled_fits_equal_fresh_ones() {
        for threads in [None, NonZeroUsize::new(1), NonZeroUsize::new(3)] {
            let cfg = FitConfig {
                threads,
                ..FitConfig::default()
            };
            let (small, large) = (small_dataset(3), big_dataset(4));
            let fresh_small = FaceModel::fit(&small, &cfg).unwrap();
            let fresh_large = FaceModel::fit(&large, &cfg).unwrap();
            let mut fitter = Fitter::new();
            let m = fitter.fit(&large, &cfg).unwrap();
            same(&m, &fresh_large);
            let big_buffer = m.motion[0].e.as_slice().as_ptr();
            let scratch = scratch_buffers(&fitter);
            assert!(!scratch.is_empty());
            fitter.recycle(m);
            let m = fitter.fit(&small, &cfg).unwrap();
            same(&m, &fresh_small);
            let reused = (0..2).any(|e| m.motion[e].e.as_slice().as_ptr() == big_buffer);
            assert!(reused, "the recycled coefficient buffer was not reused");
            fitter.recycle(m);
            for _ in 0..2 {
                let m = fitter.fit(&large, &cfg).unwrap();
                same(&m, &fresh_large);
                assert_eq!(
                    scratch_buffers(&fitter),
                    scratch,
                    "the pass scratch was not reused"
                );
                fitter.recycle(m);
            }
        }
    }

    /// [`small_dataset`] with 1,500 vertices: several blocks of the fitting pass, so that
    /// more than one thread runs it.
    fn big_dataset(people: usize) -> Dataset {
        let mut data = small_dataset(people);
        for s in &mut data.sequences {
            let frames = s.frames.frames().iter().map(|f| {
                (0..1500 * 3)
                    .map(|i| f[i % f.len()] + 0.001 * i as f64)
                    .collect()
            });
            s.frames = MeshSequence::new(1500, frames.collect()).expect("frames");
        }
        data
    }
}
