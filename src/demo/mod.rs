//! The demo (`fapstream demo`): the main job end to end on the built-in default, as a
//! library. It builds the built-in face, learns the generative model, synthesises a new
//! expression through the feature-point fast path ([`synth`]), checks a `.fap` text round
//! trip, streams the frames for real through the engine to a UDP device end, an in-process
//! loopback peer and a `.fap` recording ([`stream`]), checks that every receiver got exactly
//! the frames sent, prints the link budgets of the largest frame ([`budget`]) and drives the
//! demo's simulated head with what the loopback peer received ([`head`]).
//!
//! The demo does no printing of its own: each line of its report goes to the caller's `out`
//! as it happens (the CLI prints them).
//!
//! Layer: above [`crate::registry`] (it opens sinks by address), [`crate::sim`],
//! [`crate::engine`] and [`crate::model`]; nothing below imports it.

pub mod budget;
pub mod head;
pub mod stream;
pub mod synth;

use fapstream_protocol::FapValues;
use fapstream_protocol::message::{Body, Message};

use crate::engine::{EngineError, FapSourceError, FrameRateError};
use crate::face::builtin::BuiltinError;
use crate::fap::text::FapReadError;
use crate::head::ProfileError;
use crate::link::LinkError;
use crate::link::loopback::LoopbackError;
use crate::model::ModelError;

pub use synth::{StyleChoice, Synthesised, fit_builtin, synthesise, through_fap_text};

/// What the demo runs.
#[derive(Clone, Debug)]
pub struct DemoConfig {
    /// Frames in one expression cycle (neutral -> peak -> neutral), at least 1.
    pub frames: u16,
    /// People of the built-in face to learn from, at least 2.
    pub people: usize,
    /// The expression and style to synthesise.
    pub style: StyleChoice,
    /// Frames per second (timestamps, the engine's clock and the simulated head's clock).
    pub rate: u16,
    /// Head id the frames are addressed to.
    pub head_id: u8,
}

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
    /// The frame rate was refused.
    #[error(transparent)]
    FrameRate(#[from] FrameRateError),
    /// A `.fap` text did not read back.
    #[error("re-reading {what}")]
    FapRead {
        /// Which text.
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
    /// The loopback peer could not attach.
    #[error("loopback")]
    Loopback(#[from] LoopbackError),
    /// A message failed to encode or decode.
    #[error("{what}")]
    Protocol {
        /// Which message.
        what: String,
        /// The protocol crate's error.
        source: fapstream_protocol::Error,
    },
    /// The demo's head profile was refused.
    #[error(transparent)]
    Profile(#[from] ProfileError),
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
}

impl DemoError {
    fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> DemoError {
        let what = what.into();
        move |source| DemoError::Io { what, source }
    }
}

/// Fails with [`DemoError::Check`] saying `what` unless `ok`.
fn check(ok: bool, what: impl FnOnce() -> String) -> Result<(), DemoError> {
    if ok {
        Ok(())
    } else {
        Err(DemoError::Check(what()))
    }
}

/// The FapFrame values among `msgs`, in order.
pub fn frame_values(msgs: &[Message]) -> Vec<FapValues> {
    msgs.iter()
        .filter_map(|m| match &m.body {
            Body::FapFrame(f) => Some(f.values),
            _ => None,
        })
        .collect()
}

/// Runs the whole demo, giving each line of its report to `out` as it happens.
pub fn run(config: &DemoConfig, out: &mut dyn FnMut(&str)) -> Result<(), DemoError> {
    check(config.frames > 0, || "--frames must be at least 1".into())?;
    let rate = config.rate.max(1);
    let synth = synthesise(config.people, &config.style, config.frames, out)?;
    let values = synth.frames;
    let text_bytes = through_fap_text(&values, f64::from(rate))?;
    out(&format!(
        "  .fap text              {} frames written and re-read equal, {text_bytes} bytes",
        values.len()
    ));
    out(&format!(
        "streaming {} frames at {} Hz to head {} through the engine ({:.1} µs of a {:.0} µs frame period spent synthesising)",
        values.len(),
        rate,
        config.head_id,
        synth.per_frame.as_secs_f64() * 1e6,
        1e6 / f64::from(rate)
    ));
    let streamed = stream::stream_frames(&values, rate, config.head_id)?;
    for line in stream::check_and_report(&streamed, &values)? {
        out(&line);
    }
    let largest = values
        .iter()
        .max_by_key(|v| v.mask.count())
        .copied()
        .unwrap_or_default();
    for line in budget::report(&largest)? {
        out(&line);
    }
    // The simulated head runs on what the loopback peer received.
    let frames: Vec<Message> = streamed
        .loopback
        .iter()
        .filter(|m| matches!(m.body, Body::FapFrame(_)))
        .take(values.len())
        .cloned()
        .collect();
    let (profile, positions) = head::drive_head(&frames, config.head_id, rate)?;
    for line in head::report(&profile, &positions) {
        out(&line);
    }
    Ok(())
}
