//! Hardware-in-the-loop trials in virtual time: a host streams real FapFrames (encoded by the
//! protocol crate) through a [`SimLink`](super::link::SimLink) to a [`SimHead`](super::head::SimHead), Telemetry comes back through a
//! second [`SimLink`](super::link::SimLink), and the trial measures what the head did.
//!
//! The host sends Hello at the start (repeated every 500 ms until the head's Hello comes
//! back), then one FapFrame per period of `fps`, a key frame once a second, numbered with
//! one sequence counter for every message. Every message sent is recorded in a
//! [`Ledger`](ledger::Ledger); every frame the device core applies is compared with it: a frame that differs
//! from what was sent under its number counts as corrupted, one that is not newer in send
//! order than the previously applied frame as stale. Both are measured, never assumed.
//!
//! Everything runs in 1 ms steps of virtual time (arrivals are handled at their exact µs),
//! so a 10 s trial takes a fraction of a second and the same seed gives the same summary.

pub mod ledger;
pub mod programme;
mod runner;
mod summary;

use fapstream_protocol::FapValues;
use fapstream_protocol::message::links;

use super::link::LinkSpec;
use crate::head::{Profile, ProfileError};
pub use summary::{ChannelSummary, LatencyMs, OutageSummary, Trace, TrialSummary};

/// Trial step, µs.
pub const STEP_US: u64 = 1000;
/// The host repeats its Hello this often until the head answers, µs.
pub const HELLO_RETRY_US: u64 = 500_000;
/// Link stream numbers: host to head and head to host.
const STREAM_TO_HEAD: u64 = 1;
const STREAM_TO_HOST: u64 = 2;

/// How to run a trial.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialConfig {
    /// The link (both directions behave alike, with independent random streams).
    pub link: LinkSpec,
    /// Simulated time, µs.
    pub duration_us: u64,
    /// Host frame rate, Hz (> 0).
    pub fps: u32,
    /// Seed of the link's random streams.
    pub seed: u64,
    /// Interval of the recorded [`Trace`], µs (0: no trace).
    pub trace_interval_us: u64,
}

impl Default for TrialConfig {
    fn default() -> Self {
        TrialConfig {
            link: LinkSpec::default(),
            duration_us: 10_000_000,
            fps: 100,
            seed: 1,
            trace_interval_us: 0,
        }
    }
}

/// Why a trial could not run.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The profile does not make a head.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The frame source failed.
    #[error("frame source at {t_ms} ms: {message}")]
    Frames {
        /// Simulated time, ms.
        t_ms: f64,
        /// Its message.
        message: String,
    },
    /// A message could not be encoded.
    #[error("encoding a message: {0}")]
    Encode(fapstream_protocol::Error),
    /// A bad configuration value.
    #[error("trial: {0}")]
    Config(String),
}

/// A trial's summary and, when asked for, its trace.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialReport {
    /// The figures.
    pub summary: TrialSummary,
    /// Positions over time (empty unless `trace_interval_us > 0`).
    pub trace: Trace,
}

/// The host's session id for a trial seeded with `seed` (never 0, as `PROTOCOL.md` §5.1
/// requires).
pub fn host_session(seed: u64) -> u32 {
    let folded = (seed ^ (seed >> 32)) as u32;
    (folded ^ 0x5EED_F00D).max(1)
}

/// The [`links`] bit of a transport.
pub fn link_bits(transport: super::link::Transport) -> u8 {
    match transport {
        super::link::Transport::Serial { .. } => links::SERIAL,
        super::link::Transport::Datagram { .. } => links::UDP,
        super::link::Transport::Can { .. } => links::CAN,
    }
}

/// Worst-case time to reach `neutral` at the slew limits from anywhere in the travel,
/// moving away from it at full speed at the start, seconds.
pub fn slew_bound_s(min: f32, neutral: f32, max: f32, v: f32, a: f32) -> f64 {
    let (v, a) = (f64::from(v), f64::from(a));
    let d = f64::from((max - neutral).max(neutral - min));
    let stop = v / a;
    let travel = if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    };
    stop + travel
}

/// Runs one trial of `profile` over `config.link`, with FapFrames from `frames` (called with
/// each frame's time in µs): the trial's steps (send, to the head, back to the host, measure) once per [`STEP_US`] of virtual time.
pub fn run_trial(
    profile: &Profile,
    config: &TrialConfig,
    frames: &mut dyn FnMut(u64) -> Result<FapValues, String>,
) -> Result<TrialReport, TrialError> {
    if config.fps == 0 || config.fps > 10_000 {
        return Err(TrialError::Config(format!(
            "fps = {} must be 1..=10000",
            config.fps
        )));
    }
    runner::Trial::new(profile, config)?.run(frames)
}
