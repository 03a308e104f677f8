//! Real time: a fixed-rate clock thread turns what a performer plays (or a recording) into
//! FAP frames and hands them to sinks, which a controller steers while it runs.
//!
//! ```text
//! Controller / ControlServer --bounded cmds--> clock thread --bounded, newest wins--> sinks
//!   (prepares clips and styles)                 (Ticker, FrameSource:               (crate::sink,
//!                                                Performer or FileSource)            by address)
//! ```
//!
//! - [`clock`]: absolute deadlines `t0 + n*T`, 1 ns timer slack, optional final spin,
//!   SCHED_FIFO when permitted, late ticks skipped and counted; [`LatencyHistogram`].
//! - [`ClipSpec`] / [`ClipTiming`] (clips), [`Timeline`] (queue and cross-fades),
//!   [`Performer`] (clips mixed over the style's neutral face, feature points only, FAPs out)
//!   and [`Repertoire`] (folds styles and clips, off the clock thread).
//! - [`Pipeline`]: the clock thread, one bounded channel per sink, [`StopHandle`],
//!   [`EngineStatus`] figures. [`Controller`] and [`ControlServer`]: live control from Rust
//!   and over newline-delimited JSON on TCP.
//! - [`ClipLoop`]: clips in turn, looping, at any growing virtual time (trials).
//! - [`control_client`]: one request to a running stream's control port.
//! - [`ModelFapSource`]: one expression in one style at any phase (the fast path alone).
//! - [`FileSource`] plays recorded frames; [`PackedRecording`] does the same from
//!   delta-encoded frames, for long recordings.
//!
//! `docs/engine.md` documents the control protocol and the figures measured.

mod clip;
mod clip_loop;
pub mod clock;
mod control;
pub mod control_client;
mod control_server;
pub mod fap_source;
mod histogram;
mod lanes;
pub mod operator;
mod packed;
mod performer;
mod pipeline;
mod source;
mod stats;
mod status_text;
mod timeline;

/// Clips in one `play` command, at most.
pub const MAX_SEQUENCE: usize = 256;

pub use clip::{ClipError, ClipSpec, ClipTiming, MAX_CLIP_MS};
pub use clip_loop::{ClipLoop, ClipLoopError};
pub use clock::{ClockConfig, ClockConfigError, ThreadSetup, Tick, Ticker};
pub use control::{ControlError, Controller, DEFAULT_FADE};
pub use control_server::{
    ControlServer, DEFAULT_ANSWER_WAIT, MAX_CLIENTS, MAX_LINE, MAX_REQUESTS_PER_SECOND,
    WRITE_TIMEOUT, handle_line,
};
pub use fap_source::{FapSourceError, ModelFapSource};
pub use histogram::LatencyHistogram;
pub use lanes::{CLIENT_QUEUE_DEPTH, CLIENT_QUEUES};
pub use operator::{OperatorCommand, OperatorReport, RESUME_FADE, SinkOutcome, SinkReport};
pub use packed::PackedRecording;
pub use performer::{
    Performer, PerformerCommand, PerformerError, PerformerState, PreparedClip, Repertoire, Stage,
    StyleChange,
};
pub use pipeline::{EngineConfig, EngineError, Pipeline, StatusHandle, StopHandle};
pub use source::{FileSource, FrameRateError, FrameSource};
pub use stats::{ClockStatus, EngineStatus, Percentiles, PerformerStatus};
pub use timeline::{MAX_FADING, Timeline};
