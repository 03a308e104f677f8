//! Evaluation protocols of the method note §6: training reconstruction, held-out frames and
//! leave-one-person-out new-person fits, with their baselines (PCA, neighbour interpolation,
//! mean style, a person-specific GRBF) and the improved estimator of
//! [`crate::model::improved`].
//!
//! [`run`] does everything and returns the [`EvalReport`] behind `fapstream eval`.

pub mod metrics;
pub mod neighbour;
pub mod pca;
pub mod protocols;
pub mod regions;
pub mod report;

pub use metrics::{ErrorAccumulator, Summary, vrmse};
pub use protocols::{EvalOptions, NewPersonSplit, evaluate, steps};
pub use regions::{Region, RegionMap};
pub use report::EvalReport;

use crate::face::Dataset;
use crate::model::ModelError;

/// Runs every protocol on `data` and builds the report; `progress(done, total, what)` is
/// called after each step (see [`steps`]).
pub fn run(
    data: &Dataset,
    opts: &EvalOptions,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<EvalReport, ModelError> {
    let regions = RegionMap::of_dataset(data);
    let errors = evaluate(data, opts, &regions, progress)?;
    Ok(EvalReport::new(data, opts, &regions, &errors))
}
