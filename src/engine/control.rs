//! Live control: the [`Controller`] handle (play, enqueue, neutral, set, stop, status) and
//! how a performing pipeline is started ([`Pipeline::perform`]).
//!
//! Everything that allocates or folds a style happens here, on the caller's thread: a clip is
//! checked and prepared ([`Repertoire::clip`]), a style change folded into a new
//! [`Stage`](super::Stage), and only then the finished value is handed to the clock thread
//! through a bounded channel with `try_send`. A full channel is an error ([`ControlError::Busy`]),
//! never a wait, and a refused command changes nothing (the repertoire's style is adopted only
//! once the clock has the new stage queued).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crossbeam_channel::{Sender, TrySendError};

use super::clip::ClipSpec;
use super::performer::{
    Performer, PerformerCommand, PerformerError, PerformerState, Repertoire, StyleChange,
};
use super::pipeline::{EngineCommand, EngineConfig, EngineError, Pipeline, Shared};
use super::stats::{EngineStatus, PerformerStatus};
use crate::model::Style;
use crate::sink::{HeadCommand, SinkError, SinkRegistry};

/// Why a control command was refused. A refused command changes nothing.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The clip or style is invalid for the model (unknown expression or person, bad timing).
    #[error(transparent)]
    Performer(#[from] PerformerError),
    /// The command itself is malformed.
    #[error("{0}")]
    Invalid(String),
    /// The clock's command queue is full; try again.
    #[error("the engine is busy (command queue full); try again")]
    Busy,
    /// The stream has ended.
    #[error("the stream has ended")]
    Stopped,
}

struct Inner {
    repertoire: Mutex<Repertoire>,
    commands: Sender<EngineCommand>,
    shared: Arc<Shared>,
    state: Arc<PerformerState>,
}

/// A cloneable handle on a performing pipeline: what a program (or the control port) uses to
/// say "smile now, stronger" while it streams.
#[derive(Clone)]
pub struct Controller {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Controller")
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Default fade of [`Controller::neutral`] and [`Controller::set`].
pub const DEFAULT_FADE: Duration = Duration::from_millis(300);

impl Pipeline {
    /// Starts a pipeline whose frames come from a performer over `repertoire` (idle, on the
    /// neutral face of its style) and returns it with its [`Controller`].
    pub fn perform(
        repertoire: Repertoire,
        registry: &SinkRegistry,
        addresses: &[String],
        cfg: &EngineConfig,
    ) -> Result<(Pipeline, Controller), EngineError> {
        let stage = repertoire
            .stage()
            .map_err(|e| EngineError::Config(e.to_string()))?;
        let performer = Performer::new(stage);
        let state = performer.state();
        let pipeline = Pipeline::start(Box::new(performer), registry, addresses, cfg)?;
        let controller = Controller::attach(&pipeline, repertoire, state);
        Ok((pipeline, controller))
    }
}

fn weights(model_people: &[String], w: &[f64]) -> BTreeMap<String, f64> {
    model_people
        .iter()
        .cloned()
        .zip(w.iter().copied())
        .collect()
}

impl Controller {
    /// A controller for `pipeline`, whose source is (or forwards its commands to) the
    /// performer whose state is `state`, built from a stage of `repertoire`.
    /// [`Pipeline::perform`] does all of this; this is for sources that wrap a performer.
    pub fn attach(
        pipeline: &Pipeline,
        repertoire: Repertoire,
        state: Arc<PerformerState>,
    ) -> Controller {
        Controller {
            inner: Arc::new(Inner {
                repertoire: Mutex::new(repertoire),
                commands: pipeline.command_sender(),
                shared: pipeline.shared(),
                state,
            }),
        }
    }

    fn send(&self, cmd: PerformerCommand) -> Result<(), ControlError> {
        if !self
            .inner
            .shared
            .clock
            .running
            .load(std::sync::atomic::Ordering::Relaxed)
        {
            return Err(ControlError::Stopped);
        }
        match self.inner.commands.try_send(EngineCommand::Source(cmd)) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => Err(ControlError::Busy),
            Err(TrySendError::Disconnected(_)) => Err(ControlError::Stopped),
        }
    }

    fn prepare(
        &self,
        clips: &[ClipSpec],
    ) -> Result<Vec<(super::PreparedClip, super::ClipTiming)>, ControlError> {
        if clips.is_empty() {
            return Err(ControlError::Invalid("no clip to play".into()));
        }
        if clips.len() > super::MAX_SEQUENCE {
            return Err(ControlError::Invalid(format!(
                "{} clips: at most {} in one command",
                clips.len(),
                super::MAX_SEQUENCE
            )));
        }
        let rep = lock(&self.inner.repertoire);
        Ok(clips
            .iter()
            .map(|c| rep.clip(c))
            .collect::<Result<Vec<_>, _>>()?)
    }

    /// Plays `clips` in order now, cross-fading out of whatever plays; the queue is replaced.
    pub fn play(&self, clips: &[ClipSpec]) -> Result<(), ControlError> {
        let prepared = self.prepare(clips)?;
        self.send(PerformerCommand::Play(prepared))
    }

    /// Plays `clips` after the clips already queued.
    pub fn enqueue(&self, clips: &[ClipSpec]) -> Result<(), ControlError> {
        let prepared = self.prepare(clips)?;
        self.send(PerformerCommand::Enqueue(prepared))
    }

    /// Fades to the neutral face over `fade` and clears the queue (the stream goes on).
    pub fn neutral(&self, fade: Duration) -> Result<(), ControlError> {
        self.send(PerformerCommand::Neutral(fade.as_nanos() as u64))
    }

    /// Changes the style (geometry, motion, gamma, tau), cross-fading the FAPs over `fade`.
    /// Returns the new style.
    pub fn set(&self, change: &StyleChange, fade: Duration) -> Result<Style, ControlError> {
        if change.is_empty() {
            return Err(ControlError::Invalid(
                "set: nothing to change (geometry, motion, gamma, tau)".into(),
            ));
        }
        let mut rep = lock(&self.inner.repertoire);
        let (style, stage) = rep.stage_of(change)?;
        self.send(PerformerCommand::SetStage(
            Box::new(stage),
            fade.as_nanos() as u64,
        ))?;
        rep.adopt(style.clone());
        Ok(style)
    }

    /// Ends the stream: the face fades to neutral, the clock stops and the sinks shut down
    /// (heads to neutral, files closed complete) when the pipeline is waited on.
    pub fn stop(&self) {
        self.inner
            .shared
            .stop
            .store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Sends `command` to every sink with a device; returns one result per such sink.
    pub fn device_command(&self, command: HeadCommand) -> Vec<(String, Result<(), SinkError>)> {
        self.inner.shared.sink_handles(|handles| {
            handles
                .iter()
                .filter(|h| h.supports_commands())
                .map(|h| (h.address().to_string(), h.command(command)))
                .collect()
        })
    }

    /// The expressions the model knows.
    pub fn expressions(&self) -> Vec<String> {
        lock(&self.inner.repertoire).model().expressions().to_vec()
    }

    /// Every figure: clock, sinks (with device telemetry) and what the performer plays.
    pub fn status(&self) -> EngineStatus {
        let mut status = self.inner.shared.status();
        let rep = lock(&self.inner.repertoire);
        let model = rep.model();
        let style = rep.style();
        let st = &self.inner.state;
        status.performer = Some(PerformerStatus {
            playing: st
                .current()
                .and_then(|e| model.expressions().get(e).cloned()),
            queued: st.queued(),
            commands_applied: st.commands_applied(),
            style: serde_json::json!({
                "geometry": weights(model.people(), &style.alpha),
                "motion": weights(model.people(), &style.beta),
                "gamma": style.gamma,
                "tau": style.tau,
            }),
        });
        status
    }
}
