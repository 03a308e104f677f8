//! [`DemoError`]: why the demo stopped.

use crate::engine::{EngineError, FapSourceError, FrameRateError};
use crate::face::builtin::BuiltinError;
use crate::fap::DeformError;
use crate::fap::ExtractError;
use crate::fap::text::FapReadError;
use crate::head::ProfileError;
use crate::link::LinkError;
use crate::model::ModelError;
use crate::render::ImageError;
use crate::sim::link::SpecError;
use crate::sim::loopback::AttachError;
use crate::speech::measure::MeasureError;
use crate::speech::pho::PhoError;

/// Why the demo stopped.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// A setting the demo cannot run with.
    #[error("{0}")]
    Config(String),
    /// Building the built-in face failed.
    #[error("building the built-in face")]
    Builtin(#[from] BuiltinError),
    /// Fitting the model failed.
    #[error("fitting the model")]
    Fit(#[source] ModelError),
    /// Choosing the expression or the style failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Synthesis or FAP extraction failed.
    #[error(transparent)]
    FapSource(#[from] FapSourceError),
    /// FAP extraction could not be set up for a figure.
    #[error("FAP extraction for Fig. 3(b)")]
    Extract(#[from] ExtractError),
    /// The FAP-driven deformation could not be set up.
    #[error("the FAP-driven re-synthesis (Fig. 3(b))")]
    Deform(#[from] DeformError),
    /// The frame rate was refused.
    #[error(transparent)]
    FrameRate(#[from] FrameRateError),
    /// The recording did not read back.
    #[error("re-reading {what}")]
    FapRead {
        /// Which file.
        what: String,
        /// The reader's error.
        source: FapReadError,
    },
    /// The engine did not start.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// The UDP device end failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The simulated head could not be attached.
    #[error("attaching the simulated head")]
    Attach(#[from] AttachError),
    /// The simulated link's spec was refused.
    #[error(transparent)]
    LinkSpec(#[from] SpecError),
    /// A message failed to encode or decode.
    #[error("{what}")]
    Protocol {
        /// Which message.
        what: String,
        /// The protocol crate's error.
        source: fapstream_protocol::Error,
    },
    /// The example head's profile was refused.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The mouth shapes could not be measured on the built-in face.
    #[error("measuring the visemes on the built-in face")]
    Visemes(#[from] MeasureError),
    /// The built-in phoneme timeline did not parse.
    #[error("the built-in phoneme timeline")]
    Pho(#[from] PhoError),
    /// A picture could not be written.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// A plot could not be drawn or written.
    #[cfg(feature = "plot")]
    #[error(transparent)]
    Plot(#[from] crate::sim::plot::PlotError),
    /// A file or socket operation failed.
    #[error("{what}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A check of the demo failed: a receiver did not get exactly the frames sent.
    #[error("{0}")]
    Check(String),
    /// Destinations given with `--to` never answered or refused (as `stream` fails).
    #[error("{} device link(s) without a verified answer:\n  {}", .0.len(), .0.join("\n  "))]
    Devices(Vec<String>),
}

impl DemoError {
    /// A mapper from an I/O error to [`DemoError::Io`] saying `what`.
    pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> DemoError {
        let what = what.into();
        move |source| DemoError::Io { what, source }
    }
}
