//! Fit options of the generative model (method note defaults).

use std::num::NonZeroUsize;

use super::ModelError;
use super::embedding::Embedding;
use super::grbf::{Kernel, SideConditions};

/// How a [`super::FaceModel`] is fitted.
#[derive(Clone, Debug, PartialEq)]
pub struct FitConfig {
    /// Number of GRBF centres N_c (default 10).
    pub centres: usize,
    /// Radial kernel (default thin-plate).
    pub kernel: Kernel,
    /// Poggio-Girosi regularisation lambda (default 0).
    pub lambda: f64,
    /// Side conditions soft or exact (default soft).
    pub side: SideConditions,
    /// Embedding on the unit circle (default uniform).
    pub embedding: Embedding,
    /// Motion style dimension J per expression (None = P, exact).
    pub motion_dims: Option<usize>,
    /// Geometry style dimension J_g (None = P, exact).
    pub geometry_dims: Option<usize>,
    /// Most threads the fit runs on (None = one per core the process may run on). The
    /// fitted model is the same for every setting, bit for bit: this only trades fitting
    /// speed for cores left to other work, such as a real-time FAP stream. Not stored in
    /// model files.
    pub threads: Option<NonZeroUsize>,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            centres: 10,
            kernel: Kernel::ThinPlate,
            lambda: 0.0,
            side: SideConditions::Soft,
            embedding: Embedding::Uniform,
            motion_dims: None,
            geometry_dims: None,
            threads: None,
        }
    }
}

impl FitConfig {
    /// Checks the options on their own (dimensions are checked against the data at fit time).
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.centres < 3 || self.centres > 1000 {
            return Err(ModelError::Config(format!(
                "centres must be in 3..=1000, got {}",
                self.centres
            )));
        }
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return Err(ModelError::Config(format!(
                "lambda must be finite and >= 0, got {}",
                self.lambda
            )));
        }
        for (name, d) in [
            ("motion dims", self.motion_dims),
            ("geometry dims", self.geometry_dims),
        ] {
            if d == Some(0) {
                return Err(ModelError::Config(format!("{name} must be at least 1")));
            }
        }
        Ok(())
    }
}
