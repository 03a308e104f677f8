//! The operator's stop: [`OperatorCommand`] (emergency stop, neutral stop, resume), what a
//! [`Controller`](super::Controller) does with one, and [`OperatorReport`], what each sink did
//! with it.
//!
//! An operator command does not queue behind anything: the controller latches it at once
//! (plays are refused from then on), sends the device command straight to every sink that
//! takes device commands ([`crate::sink::SinkHandle::command`], which the sink sends ahead of
//! any queued frame), and raises it in the clock's operator lane, which the clock reads
//! before any queued command at its next tick.

use std::time::{Duration, Instant};

use fapstream_protocol::message::CommandAck;
use serde::Serialize;

use super::lanes::OperatorState;
use crate::sink::HeadCommand;

/// Default fade of a resume: from the pose held to what plays next.
pub const RESUME_FADE: Duration = Duration::from_millis(300);

/// What an operator orders.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperatorCommand {
    /// The performer freezes on the pose of the moment, its clip and queue are dropped and
    /// plays are refused until [`OperatorCommand::Resume`]; every device is sent
    /// [`HeadCommand::EmergencyStop`] (it freezes at once and holds).
    EmergencyStop,
    /// The performer fades to the neutral face over `fade`, its clip and queue are dropped
    /// and plays are refused until [`OperatorCommand::Resume`]; every device is sent
    /// [`HeadCommand::Neutral`] (it ramps to neutral and parks).
    Neutral {
        /// The performer's fade to the neutral face.
        fade: Duration,
    },
    /// Ends the stop: plays are taken again, the performer cross-fades over `fade` from the
    /// pose held to what it plays (the neutral face until the next play); every device is
    /// sent [`HeadCommand::Resume`].
    Resume {
        /// The performer's fade out of the pose held.
        fade: Duration,
    },
}

impl OperatorCommand {
    /// What every device is sent.
    pub fn device_command(self) -> HeadCommand {
        match self {
            OperatorCommand::EmergencyStop => HeadCommand::EmergencyStop,
            OperatorCommand::Neutral { .. } => HeadCommand::Neutral,
            OperatorCommand::Resume { .. } => HeadCommand::Resume,
        }
    }

    pub(crate) fn lane_state(self) -> (OperatorState, u64) {
        match self {
            OperatorCommand::EmergencyStop => (OperatorState::Stopped, 0),
            OperatorCommand::Neutral { fade } => (OperatorState::Neutral, fade.as_nanos() as u64),
            OperatorCommand::Resume { fade } => (OperatorState::Running, fade.as_nanos() as u64),
        }
    }
}

/// The wire code of a device command (`PROTOCOL.md` §5.5), to match its CommandAck.
fn wire_code(command: HeadCommand) -> u8 {
    match command {
        HeadCommand::Neutral => 1,
        HeadCommand::EmergencyStop => 2,
        HeadCommand::Resume => 3,
    }
}

/// What became of an operator command at one sink.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "device", rename_all = "snake_case")]
pub enum SinkOutcome {
    /// The sink has no device to command (a file, a player): only its frames show the stop.
    NoDeviceCommands,
    /// The command could not be handed to the sink (its worker has stopped).
    NotSent {
        /// Why.
        error: String,
    },
    /// Sent; the device had not answered when the report was made (the link keeps retrying).
    InFlight,
    /// The device answered.
    Answered {
        /// Its answer (`Accepted`, `Duplicate`, `Stale`, `NotPermitted`, ...).
        result: String,
        /// Whether it carried the command out (now or before).
        done: bool,
        /// Its mode code afterwards (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency
        /// stop).
        mode: u8,
        /// How long after the command was handed to the sink the answer was seen, ms.
        after_ms: f64,
    },
}

/// One sink's part of an [`OperatorReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SinkReport {
    /// The sink's address.
    pub address: String,
    /// What became of the command there.
    #[serde(flatten)]
    pub outcome: SinkOutcome,
}

/// What an operator command did: at every sink, and to the performer.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OperatorReport {
    /// One entry per running sink, in the order of the `--to` addresses.
    pub sinks: Vec<SinkReport>,
}

/// A command handed to a sink, waiting for the device's answer.
#[derive(Debug)]
pub(crate) struct Pending {
    pub(crate) address: String,
    pub(crate) sent_at: Instant,
    /// The device's answer before the command was sent (a new one differs from it).
    pub(crate) previous: Option<CommandAck>,
    pub(crate) outcome: SinkOutcome,
}

/// Polls the sinks' devices (`latest_ack(address)`) until every command in flight is
/// answered or `wait` has passed; the report.
pub(crate) fn await_answers(
    command: HeadCommand,
    mut pending: Vec<Pending>,
    wait: Duration,
    latest_ack: impl Fn(&str) -> Option<CommandAck>,
) -> OperatorReport {
    let code = wire_code(command);
    let deadline = Instant::now() + wait;
    loop {
        for p in pending
            .iter_mut()
            .filter(|p| p.outcome == SinkOutcome::InFlight)
        {
            if let Some(ack) = latest_ack(&p.address)
                && Some(ack) != p.previous
                && ack.code == code
            {
                p.outcome = SinkOutcome::Answered {
                    result: format!("{:?}", ack.result),
                    done: ack.result.is_done(),
                    mode: ack.mode,
                    after_ms: p.sent_at.elapsed().as_secs_f64() * 1e3,
                };
            }
        }
        let waiting = pending.iter().any(|p| p.outcome == SinkOutcome::InFlight);
        if !waiting || Instant::now() >= deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    OperatorReport {
        sinks: pending
            .into_iter()
            .map(|p| SinkReport {
                address: p.address,
                outcome: p.outcome,
            })
            .collect(),
    }
}
