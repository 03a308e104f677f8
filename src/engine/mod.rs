//! Real time: turning a model and a style into FAP frames, tick by tick.
//!
//! [`ModelFapSource`] is the synthesise -> convert stage of the pipeline: it folds a style
//! into the model's feature-point fast path once, then each frame is one small mat-vec
//! ([`crate::model::Prepared::frame`]) plus FAP extraction
//! ([`crate::fap::FapExtractor::extract_compact`]), with no allocation.

pub mod fap_source;

pub use fap_source::{FapSourceError, ModelFapSource};
