//! Evaluation protocols of the method note §6: training reconstruction, held-out frames and
//! leave-one-person-out new-person fits, with their baselines (PCA, neighbour interpolation,
//! mean style, a person-specific GRBF) and the improved estimator of
//! [`crate::model::fit_corrected`].
//!
//! [`run`] does everything and returns the [`EvalReport`] behind `fapstream eval`.

mod metrics;
mod neighbour;
mod pca;
mod protocols;
mod regions;
mod report;

pub use metrics::{ErrorAccumulator, Summary, percentile, vrmse};
pub use neighbour::{interpolate as neighbour_interpolate, is_heldout};
pub use pca::{matched_components, reconstruct_training};
pub use protocols::{EvalErrors, EvalOptions, NewPersonErrors, NewPersonSplit, evaluate, steps};
pub use regions::{EYE_BROW_RADIUS_MM, MOUTH_RADIUS_MM, REGIONS, Region, RegionMap};
pub use report::{
    Baselines, ConfigReport, Detail, EvalReport, Improved, RegionCounts, RegionSummaries,
};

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
