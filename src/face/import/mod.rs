//! Builds datasets in the paper's form (people x expressions, each sequence neutral -> peak
//! -> neutral) from the real face models in `../shared/data/faces/`: the Surrey Face Model,
//! the ICT-FaceKit face region and CANDIDE-3.
//!
//! Each model is read into a common [`ShapeModel`] (mean face, identity basis,
//! expression shapes, topology, feature points). Every person gets identity coefficients drawn
//! from the seed and a style of their own (a performance style): timing (onset, apex, hold,
//! release), ease curves, per-shape lags, shape mixing, intensity, left-right asymmetry and
//! optional rigid head motion. The same seed always gives the same dataset; a person's
//! sequences do not depend on how many people or which other expressions are asked for.

pub mod candide;
pub mod ict;
mod landmarks;
mod recipes;
pub mod sfm;
mod shapes;
mod style;
mod synth;

use std::path::Path;

use super::dataset::{Dataset, Sequence, Units};
use super::features::FeatureMap;
pub use shapes::{Recipe, Shape, ShapeModel, ShapeSide};

/// Lengths of the FAP units of a neutral face, for the importers whose motion is given per
/// FAPU (CANDIDE's FAP units). The FAP layer owns the FAPU definition and implements this
/// (`fap::FapuLengths`); the face layer, below it, sees only a length per FAPU tag.
pub trait UnitLengths {
    /// Measures `neutral` (flat x,y,z per vertex, mm) with its feature points: the length of
    /// one unit of each FAPU, by its tag (`IRISD`, `ES`, `ENS`, `MNS`, `MW`, `AU`), or why
    /// the face cannot be measured.
    fn measure(
        &self,
        neutral: &[f64],
        features: &FeatureMap,
    ) -> Result<Vec<(&'static str, f64)>, Box<dyn std::error::Error + Send + Sync>>;
}

/// Which real face model to import.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// Surrey Face Model, 3448 vertices (`sfm/`).
    Sfm,
    /// ICT-FaceKit face region, 9409 vertices (`ict/`).
    Ict,
    /// CANDIDE-3.1.6, 113 vertices (`candide/`).
    Candide,
}

impl ModelKind {
    /// The command-line name: `sfm`, `ict` or `candide`.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Sfm => "sfm",
            ModelKind::Ict => "ict",
            ModelKind::Candide => "candide",
        }
    }
}

/// A name that is not one of [`ModelKind`]'s.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a face model (use sfm, ict or candide)")]
pub struct UnknownModelKind(pub String);

impl std::str::FromStr for ModelKind {
    type Err = UnknownModelKind;
    fn from_str(s: &str) -> Result<Self, UnknownModelKind> {
        match s.to_ascii_lowercase().as_str() {
            "sfm" => Ok(ModelKind::Sfm),
            "ict" => Ok(ModelKind::Ict),
            "candide" => Ok(ModelKind::Candide),
            _ => Err(UnknownModelKind(s.into())),
        }
    }
}

/// Options of [`build_dataset`].
#[derive(Clone, Debug, PartialEq)]
pub struct FromModelOptions {
    /// Number of people, ids `p0`, `p1`, ...
    pub people: usize,
    /// Expressions to build (recipe names or single shape names); `None` = the kind's
    /// defaults.
    pub expressions: Option<Vec<String>>,
    /// Frames per sequence (at least 8).
    pub frames: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Adds rigid head motion as `head_pose` (frames stay face-centred).
    pub head_motion: bool,
    /// Capture rate written to the dataset.
    pub fps: f64,
    /// Standard deviation of the identity coefficients (1 = the model's own spread).
    pub identity_scale: f64,
    /// Gaussian noise added to frames 1.. in mm (0 = none; frame 0 stays exactly neutral).
    pub noise_mm: f64,
}

impl Default for FromModelOptions {
    fn default() -> Self {
        FromModelOptions {
            people: 4,
            expressions: None,
            frames: 40,
            seed: 1,
            head_motion: false,
            fps: 25.0,
            identity_scale: 1.0,
            noise_mm: 0.0,
        }
    }
}

/// Why a model could not be imported or a dataset built from it.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A model file could not be read.
    #[error("{path}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A model file is malformed.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong (with line or byte offset where known).
        message: String,
    },
    /// An array in a model file is unreadable or has the wrong shape.
    #[error(transparent)]
    Npy(#[from] super::npy::NpyError),
    /// An unknown expression was asked for.
    #[error("unknown expression {name:?} for {kind}; available: {available}")]
    UnknownExpression {
        /// The model kind.
        kind: &'static str,
        /// The name asked for.
        name: String,
        /// What exists.
        available: String,
    },
    /// Bad options.
    #[error("{0}")]
    Options(String),
}

/// Reads the model of `kind` from its folder (laid out as in `../shared/data/faces/`);
/// `units` measures FAPU for the models animated per FAPU (CANDIDE).
pub fn load_model(
    kind: ModelKind,
    source_dir: &Path,
    units: &dyn UnitLengths,
) -> Result<ShapeModel, ImportError> {
    match kind {
        ModelKind::Sfm => sfm::shape_model(source_dir),
        ModelKind::Ict => ict::shape_model(source_dir),
        ModelKind::Candide => candide::shape_model(source_dir, units),
    }
}

/// Expression names available for `kind`: the recipes first (the defaults), then every
/// single shape of the model (usable as an expression on its own).
pub fn list_expressions(
    kind: ModelKind,
    source_dir: &Path,
    units: &dyn UnitLengths,
) -> Result<Vec<String>, ImportError> {
    let model = load_model(kind, source_dir, units)?;
    Ok(expression_names(&model))
}

fn expression_names(model: &ShapeModel) -> Vec<String> {
    let mut out: Vec<String> = model.recipes.iter().map(|r| r.name.clone()).collect();
    for s in &model.shapes {
        if !out.contains(&s.name) {
            out.push(s.name.clone());
        }
    }
    out
}

/// The kind's default expressions (its recipes).
pub fn default_expressions(model: &ShapeModel) -> Vec<String> {
    model.recipes.iter().map(|r| r.name.clone()).collect()
}

/// Builds a dataset of `opts.people` people x expressions from the model of `kind`
/// (`units` as in [`load_model`]).
pub fn build_dataset(
    kind: ModelKind,
    source_dir: &Path,
    units: &dyn UnitLengths,
    opts: &FromModelOptions,
) -> Result<Dataset, ImportError> {
    let model = load_model(kind, source_dir, units)?;
    build_from_model(&model, opts, |_| {})
}

/// Builds a dataset from an already loaded model; `progress` is called after each sequence
/// with the number done.
pub fn build_from_model(
    model: &ShapeModel,
    opts: &FromModelOptions,
    mut progress: impl FnMut(usize),
) -> Result<Dataset, ImportError> {
    if opts.people == 0 {
        return Err(ImportError::Options("--people must be at least 1".into()));
    }
    if opts.frames < crate::face::manifest::MIN_FRAMES {
        return Err(ImportError::Options(format!(
            "--frames must be at least {} (got {})",
            crate::face::manifest::MIN_FRAMES,
            opts.frames
        )));
    }
    if !(opts.fps.is_finite() && opts.fps > 0.0) {
        return Err(ImportError::Options(format!("bad fps {}", opts.fps)));
    }
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(opts.noise_mm) && ok(opts.identity_scale)) {
        return Err(ImportError::Options(
            "noise and identity scale must be finite and >= 0".into(),
        ));
    }
    let names = match &opts.expressions {
        Some(v) if !v.is_empty() => v.clone(),
        _ => default_expressions(model),
    };
    let mut recipes = Vec::with_capacity(names.len());
    for n in &names {
        let r = model
            .recipe(n)
            .ok_or_else(|| ImportError::UnknownExpression {
                kind: model.kind.as_str(),
                name: n.clone(),
                available: expression_names(model).join(", "),
            })?;
        recipes.push(r);
    }
    let mut sequences = Vec::with_capacity(opts.people * recipes.len());
    for p in 0..opts.people {
        let person = synth::Person::new(model, opts, p);
        for r in &recipes {
            let frames = synth::sequence(model, &person, r, opts);
            sequences.push(Sequence {
                person: format!("p{p}"),
                expression: r.name.clone(),
                frames,
            });
            progress(sequences.len());
        }
    }
    Ok(Dataset {
        units: Units::Millimetres,
        fps: opts.fps,
        topology: model.topology.clone(),
        features: model.features.clone(),
        sequences,
    })
}
