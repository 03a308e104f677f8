//! [`FaceModel`]: the fitted decomposable generative model (method note §1-3) and its
//! accessors. Fitting (`FaceModel::fit` and the reusable [`Fitter`](super::Fitter)) lives in
//! `fitter`, which builds the model; this module does not import it.

use std::sync::OnceLock;

use faer::Mat;

use super::ModelError;
use super::bilinear::{GeometryBasis, MotionBasis};
use super::config::FitConfig;
use super::grbf::Grbf;
use crate::face::{FeatureMap, Polygons};
use crate::fap::FapuDistances;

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
    pub(crate) fapu: Option<FapuDistances>,
    /// Per expression, the Gram matrix of the unstacked motion basis (new-person fits).
    pub(crate) basis_gram: Vec<OnceLock<Mat<f64>>>,
}

impl FaceModel {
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

    /// The FAPU distances recorded with the model, if any (mm).
    pub fn fapu_distances(&self) -> Option<FapuDistances> {
        self.fapu
    }

    /// Records FAPU distances (mm) to be stored in the model file.
    pub fn set_fapu_distances(&mut self, distances: Option<FapuDistances>) {
        self.fapu = distances;
    }
}
