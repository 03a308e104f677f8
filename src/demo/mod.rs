//! The demo (`fapstream demo`): the main job end to end with no data, as a library.
//!
//! 1. [`fit_builtin`]: the built-in dataset is built and the generative model trained on it; its
//!    training error is measured.
//! 2. [`programme`]: a short programme at the demo's frame rate — two expressions, each with
//!    its own style mix, gamma and tau, then a spoken sentence ([`spoken`]: espeak-ng
//!    through `fapstream-espeak`, or the built-in phoneme timeline when that is missing).
//! 3. the stream: the programme streamed in real time through the engine to the 12-channel
//!    example head on the loopback simulator over a 115,200 baud link with light loss, a UDP
//!    device end, a player relay (`fba+udp` into an in-process FBA decoder), the recording
//!    `demo.fap`, on Unix two emulated servo boards on pseudo-terminals (a Pololu Mini
//!    Maestro through `head12-maestro.toml` and twelve Dynamixel X-series servos through
//!    `head12-dynamixel.toml`, [`crate::sim::emulators`]; the built-in profiles are written to
//!    the output directory for their sinks, and what each board took to CSV beside them), and
//!    whatever the caller adds ([`Extra`]: `--to`, the live view); each receiver's frames are
//!    checked against what was sent ([`receivers`]), each board's record against its profile
//!    (targets taken within the limits, no error, neutral then released).
//! 4. [`figures`], [`curves`] and [`page`]: the paper's Figs. 1, 2 and 3(b), the programme's
//!    FAP curves, the head's commanded and actual positions and an `index.html` showing them.
//!
//! The demo prints nothing itself: report lines and progress go to the caller's
//! [`Observer`] ([`console::Console`] writes them to a terminal).
//!
//! Layer: above [`crate::registry`], [`crate::sim`], [`crate::servo`] (the boards' settings
//! from their profiles), [`crate::engine`], [`crate::model`], [`crate::speech`] and
//! [`crate::render`]; nothing below imports it.

#[cfg(unix)]
mod boards;
pub mod budget;
pub mod console;
#[cfg(feature = "plot")]
pub mod curves;
pub mod figures;
pub mod page;
pub mod programme;
pub mod receivers;
pub mod report;
pub mod spoken;
mod stream;
mod synth;

mod error;
mod run;

use std::path::PathBuf;

use fapstream_protocol::FapValues;
use fapstream_protocol::message::{Body, Message};

pub use error::DemoError;
pub use run::{DemoReport, run};
pub use stream::Extra;
pub use synth::{StyleChoice, default_programme, fit_builtin};

use crate::engine::Pipeline;

/// What the demo runs.
#[derive(Clone, Debug)]
pub struct DemoConfig {
    /// Frames of each expression of the programme (neutral -> peak -> neutral), at least 8.
    pub frames: u16,
    /// People of the built-in face to learn from, at least 4 (the styles mix p0..p3).
    pub people: usize,
    /// The expressions of the programme, in order, each with its style.
    pub programme: Vec<StyleChoice>,
    /// The sentence spoken at the end of the programme.
    pub sentence: String,
    /// Frames per second (timestamps, the engine's clock, the programme's sampling).
    pub rate: u16,
    /// Head id the frames are addressed to (`None`: the example head's own, 1).
    pub head_id: Option<u8>,
    /// The simulated link to the head, in [`crate::sim::link::LinkSpec`]'s syntax.
    pub link: String,
    /// Where the recording, the pictures and `index.html` are written (created if missing).
    pub out: PathBuf,
    /// The `--to` devices may be one-way receivers: their silence does not fail the run
    /// (a refusal still does).
    pub one_way: bool,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig {
            frames: 100,
            people: 6,
            programme: default_programme(),
            sentence: spoken::DEFAULT_SENTENCE.into(),
            rate: 50,
            head_id: None,
            link: "baud=115200,loss=0.01,latency=2ms,jitter=1ms".into(),
            out: PathBuf::from("demo-out"),
            one_way: false,
        }
    }
}

/// Where the demo's report and progress go (the CLI's is [`console::Console`]).
pub trait Observer {
    /// One line of the report (the CLI prints it on standard output).
    fn line(&mut self, line: &str);
    /// A new stage of the work begins, of `steps` steps (0: of unknown length).
    fn stage(&mut self, what: &str, steps: u64) {
        let _ = (what, steps);
    }
    /// `done` steps of the current stage are done.
    fn advance(&mut self, done: u64) {
        let _ = done;
    }
    /// The pipeline streams now (the CLI shows it in the live view).
    fn streaming(&mut self, pipeline: &Pipeline) {
        let _ = pipeline;
    }
    /// Whether the user asked to stop (the stream then ends early, as `stream`'s does).
    fn stop_requested(&mut self) -> bool {
        false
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
