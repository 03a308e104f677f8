//! Model-fitting options shared by `train` and `eval`: GRBF centres, kernel, regularisation,
//! side conditions, embedding, kept style dimensions and the threads to fit on.

use std::num::NonZeroUsize;

use fapstream::model::{Embedding, FitConfig, Kernel, SideConditions};

/// How to fit the generative model (defaults: the method note's).
#[derive(clap::Args, Debug, Clone)]
pub struct FitArgs {
    /// Number of GRBF centres on the unit circle.
    #[arg(long, default_value_t = 10)]
    pub centres: usize,
    /// Radial kernel: tps (thin-plate spline) or gauss.
    #[arg(long, default_value = "tps", value_parser = parse_kernel)]
    pub kernel: Kernel,
    /// Poggio-Girosi regularisation weight lambda (>= 0).
    #[arg(long, default_value_t = 0.0)]
    pub lambda: f64,
    /// Side conditions: soft (least-squares rows) or exact.
    #[arg(long, default_value = "soft", value_parser = parse_side)]
    pub side: SideConditions,
    /// Embedding on the circle: uniform, arclength or peak.
    #[arg(long, default_value = "uniform", value_parser = parse_embedding)]
    pub embedding: Embedding,
    /// Motion style dimensions kept per expression (default: all = number of people).
    #[arg(long)]
    pub dims: Option<usize>,
    /// Geometry style dimensions kept (default: all = number of people).
    #[arg(long)]
    pub geometry_dims: Option<usize>,
    /// Threads to fit on (default: one per core). The model does not depend on it.
    #[arg(long)]
    pub threads: Option<NonZeroUsize>,
}

impl FitArgs {
    /// The validated fitting configuration.
    pub fn config(&self) -> anyhow::Result<FitConfig> {
        let cfg = FitConfig {
            centres: self.centres,
            kernel: self.kernel,
            lambda: self.lambda,
            side: self.side,
            embedding: self.embedding,
            motion_dims: self.dims,
            geometry_dims: self.geometry_dims,
            threads: self.threads,
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

fn parse_kernel(s: &str) -> Result<Kernel, String> {
    Kernel::parse(s).ok_or_else(|| format!("{s:?}: expected tps or gauss"))
}

fn parse_side(s: &str) -> Result<SideConditions, String> {
    SideConditions::parse(s).ok_or_else(|| format!("{s:?}: expected soft or exact"))
}

fn parse_embedding(s: &str) -> Result<Embedding, String> {
    Embedding::parse(s).ok_or_else(|| format!("{s:?}: expected uniform, arclength or peak"))
}
