//! Live control: the [`Controller`] handle (play, enqueue, neutral, set, stop, status, the
//! operator's stop) and how a performing pipeline is started ([`Pipeline::perform`]).
//!
//! Everything that allocates or folds a style happens here, on the caller's thread: a clip is
//! checked and prepared ([`Repertoire::clip`]), a style change folded into a new
//! [`Stage`](super::Stage), and only then the finished value is handed to the clock thread
//! through a bounded channel with `try_send`. A full channel is an error ([`ControlError::Busy`]),
//! never a wait, and a refused command changes nothing (the repertoire's style is adopted only
//! once the clock has the new stage queued). A controller made by
//! [`Controller::with_own_queue`] has a queue of its own ([`CLIENT_QUEUE_DEPTH`] commands,
//! taken one per tick), so that another client's flood cannot delay it.
//!
//! The operator's stop ([`Controller::operator`], [`OperatorCommand`]) bypasses every queue;
//! see [`super::operator`].

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crossbeam_channel::{Sender, TrySendError};

use super::clip::ClipSpec;
use super::lanes::{CLIENT_QUEUE_DEPTH, CLIENT_QUEUES, EngineCommand, OperatorState};
use super::operator::{OperatorCommand, OperatorReport, Pending, SinkOutcome, await_answers};
use super::performer::{
    Performer, PerformerCommand, PerformerError, PerformerState, Repertoire, StyleChange,
};
use super::pipeline::{COMMAND_QUEUE, EngineConfig, EngineError, Pipeline, Shared};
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
    /// This controller's command queue is full (the clock takes its commands one per tick);
    /// try again.
    #[error("busy: {0} commands already wait for the clock in this queue; try again")]
    Busy(usize),
    /// Every client queue of the pipeline is taken.
    #[error("busy: all {CLIENT_QUEUES} client command queues are taken")]
    NoQueue,
    /// The operator's stop holds: plays are refused until a resume.
    #[error("refused: the operator's {0} holds (send resume first)")]
    Latched(&'static str),
    /// The stream has ended.
    #[error("the stream has ended")]
    Stopped,
}

struct Inner {
    repertoire: Mutex<Repertoire>,
    shared: Arc<Shared>,
    state: Arc<PerformerState>,
    /// Serialises operator commands (their latch, device commands and lane raise).
    operator: Mutex<()>,
}

/// Where a controller's commands wait for the clock.
enum Queue {
    /// The pipeline's own channel ([`COMMAND_QUEUE`] commands, up to 8 taken per tick).
    Pipeline(Sender<EngineCommand>),
    /// A client queue of its own, emptied (after draining) when the last clone is dropped.
    Client {
        index: usize,
        tx: Sender<EngineCommand>,
        shared: Arc<Shared>,
    },
}

impl Queue {
    fn sender(&self) -> &Sender<EngineCommand> {
        match self {
            Queue::Pipeline(tx) | Queue::Client { tx, .. } => tx,
        }
    }

    fn depth(&self) -> usize {
        match self {
            Queue::Pipeline(_) => COMMAND_QUEUE,
            Queue::Client { .. } => CLIENT_QUEUE_DEPTH,
        }
    }
}

impl Drop for Queue {
    fn drop(&mut self) {
        if let Queue::Client { index, tx, shared } = self {
            let runs = || {
                shared
                    .clock
                    .running
                    .load(std::sync::atomic::Ordering::Relaxed)
            };
            shared.clients.close(*index, tx, &runs);
        }
    }
}

/// A cloneable handle on a performing pipeline: what a program (or the control port) uses to
/// say "smile now, stronger" while it streams.
#[derive(Clone)]
pub struct Controller {
    inner: Arc<Inner>,
    queue: Arc<Queue>,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Controller")
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The stop that refuses plays in `state`, if any.
fn latched_name(state: OperatorState) -> Option<&'static str> {
    match state {
        OperatorState::Running => None,
        OperatorState::Stopped => Some("emergency stop"),
        OperatorState::Neutral => Some("neutral stop"),
    }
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
            .map_err(|e| EngineError::Config(crate::error_text::chain(&e)))?;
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
                shared: pipeline.shared(),
                state,
                operator: Mutex::new(()),
            }),
            queue: Arc::new(Queue::Pipeline(pipeline.command_sender())),
        }
    }

    /// A controller of the same pipeline with a command queue of its own
    /// ([`CLIENT_QUEUE_DEPTH`] commands; the clock takes one command from each client queue
    /// per tick), so that no other controller's commands delay its own by more than a tick.
    /// The control port gives one to each client. When its last clone is dropped, what it
    /// queued is given up to a second to reach the clock, then the queue is freed.
    pub fn with_own_queue(&self) -> Result<Controller, ControlError> {
        let shared = self.inner.shared.clone();
        let (index, tx) = shared.clients.open().ok_or(ControlError::NoQueue)?;
        Ok(Controller {
            inner: self.inner.clone(),
            queue: Arc::new(Queue::Client { index, tx, shared }),
        })
    }

    fn running(&self) -> bool {
        self.inner
            .shared
            .clock
            .running
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    fn send(&self, cmd: PerformerCommand) -> Result<(), ControlError> {
        if !self.running() {
            return Err(ControlError::Stopped);
        }
        let plays = matches!(
            cmd,
            PerformerCommand::Play(_) | PerformerCommand::Enqueue(_) | PerformerCommand::Neutral(_)
        );
        if plays && let Some(stop) = latched_name(self.inner.shared.operator.state()) {
            return Err(ControlError::Latched(stop));
        }
        match self.queue.sender().try_send(EngineCommand::Source(cmd)) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => Err(ControlError::Busy(self.queue.depth())),
            Err(TrySendError::Disconnected(_)) => Err(ControlError::Stopped),
        }
    }

    /// Carries out an operator command ahead of everything queued, and reports what each
    /// sink did, waiting up to `wait` for the devices' answers (0: report at once; a sink
    /// whose device has not answered yet is reported in flight, and its link keeps
    /// retrying).
    ///
    /// In order, under a lock that keeps operator commands in order: the stop is latched
    /// (from here [`Controller::play`], [`Controller::enqueue`] and [`Controller::neutral`]
    /// are refused with [`ControlError::Latched`] until a resume), the device command goes
    /// to every sink that takes device commands (sent ahead of its queued frames), and the
    /// performer is told through the clock's operator lane, which the clock reads before any
    /// queued command at its next tick (see [`OperatorCommand`] for what each does to the
    /// performer). Plays queued before the stop that reach the performer while it holds are
    /// dropped and counted ([`PerformerStatus::dropped_while_stopped`]).
    pub fn operator(
        &self,
        command: OperatorCommand,
        wait: Duration,
    ) -> Result<OperatorReport, ControlError> {
        if !self.running() {
            return Err(ControlError::Stopped);
        }
        let device = command.device_command();
        let pending = {
            let _order = lock(&self.inner.operator);
            let (state, fade) = command.lane_state();
            if state == OperatorState::Running {
                // A resume reaches the devices first, the performer after.
                let pending = self.dispatch(device);
                self.inner.shared.operator.raise(state, fade);
                pending
            } else {
                self.inner.shared.operator.raise(state, fade);
                self.dispatch(device)
            }
        };
        Ok(await_answers(device, pending, wait, |address| {
            self.inner.shared.sink_handles(|handles| {
                handles
                    .iter()
                    .find(|h| h.address() == address)
                    .and_then(|h| h.device())
                    .and_then(|d| d.last_ack)
            })
        }))
    }

    /// Hands `command` to every running sink that takes device commands.
    fn dispatch(&self, command: HeadCommand) -> Vec<Pending> {
        self.inner.shared.sink_handles(|handles| {
            handles
                .iter()
                .map(|h| {
                    let address = h.address().to_string();
                    let previous = h.device().and_then(|d| d.last_ack);
                    let outcome = if !h.supports_commands() {
                        SinkOutcome::NoDeviceCommands
                    } else {
                        match h.command(command) {
                            Ok(()) => SinkOutcome::InFlight,
                            Err(e) => SinkOutcome::NotSent {
                                error: e.to_string(),
                            },
                        }
                    };
                    Pending {
                        address,
                        sent_at: std::time::Instant::now(),
                        previous,
                        outcome,
                    }
                })
                .collect()
        })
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

    /// Fades to the neutral face over `fade` and clears the queue (the stream goes on; no
    /// device command, no latch: compare [`OperatorCommand::Neutral`]).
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

    /// Sends `command` to every sink with a device; returns one result per such sink. The
    /// performer is not told (compare [`Controller::operator`]).
    pub fn device_command(&self, command: HeadCommand) -> Vec<(String, Result<(), SinkError>)> {
        self.inner.shared.device_command(command)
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
            operator: match self.inner.shared.operator.state() {
                OperatorState::Running => "running",
                OperatorState::Stopped => "emergency_stop",
                OperatorState::Neutral => "neutral",
            }
            .to_string(),
            latched: st.latched(),
            dropped_while_stopped: st.dropped_while_stopped(),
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
