//! [`Handled`]: what [`Device::handle`](super::Device::handle) did with one message.

#[cfg(doc)]
use super::Device;
use super::command::ApplyOutcome;
use super::playout::PlayoutDrop;
#[cfg(doc)]
use crate::message::AckResult;
use crate::message::{Body, CommandAck, Hello, Telemetry};
use crate::signing::AuthError;

/// What [`Device::handle`] did with a message, and the answer to send if any
/// ([`Handled::reply`]).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Handled {
    /// A FapFrame was offered to the head; what became of it.
    Frame(ApplyOutcome),
    /// ChannelTargets were offered to the head; what became of them.
    Targets(ApplyOutcome),
    /// A FapFrame or ChannelTargets went into the playout buffer (`PROTOCOL.md` §11.2): the
    /// head gets it at `due_us` (device time), in [`Device::poll`] or a later
    /// [`Device::handle`].
    Held {
        /// When it is due, µs.
        due_us: u64,
    },
    /// A FapFrame or ChannelTargets the playout buffer dropped (counted in
    /// [`Device::playout_counters`]).
    PlayoutDropped(PlayoutDrop),
    /// A command was considered; the acknowledgement (`answer` false for a broadcast the
    /// device does not answer). An emergency stop from any source is carried out.
    Command {
        /// The acknowledgement.
        ack: CommandAck,
        /// Whether it is to be sent.
        answer: bool,
        /// It came from the session's source (verified where signing is required) and
        /// carried the adopted session (`PROTOCOL.md` §13.4).
        from_session: bool,
    },
    /// A host Hello: whether it started a new session, and the device's Hello to answer with
    /// (`None` for a broadcast the device does not answer).
    Hello {
        /// A new host session was adopted (stream and command history cleared).
        new_session: bool,
        /// The answer.
        reply: Option<Hello>,
    },
    /// A host Hello refused as older than the adopted session (`PROTOCOL.md` §13.5):
    /// nothing changed, counted in `stale_hellos`; the device's Hello to answer with (it
    /// carries the adopted session, so the host can pick a newer one).
    HelloRefused {
        /// The answer (`None` for a broadcast the device does not answer).
        reply: Option<Hello>,
    },
    /// A stream message, Heartbeat or TimeSyncReply from a source that is not the
    /// session's (or, on a keyed device before any session, unsigned): ignored, counted in
    /// `foreign_source` (`PROTOCOL.md` §13.4).
    Foreign,
    /// A host Hello that failed signature checking (counted in `auth_rejected`): nothing
    /// adopted; the device answers with its own Hello, so the host learns the identity its
    /// signatures must cover and the replay floor to sign above (`PROTOCOL.md` §10.4 P5).
    HelloUnauthenticated {
        /// Why it was refused.
        error: AuthError,
        /// The device's Hello to answer with.
        reply: Hello,
    },
    /// A host Heartbeat; on request (telemetry interval 0) a Telemetry page to answer with.
    Heartbeat(Option<Telemetry>),
    /// A TimeSyncReply: whether it was taken as a sample of the clock offset.
    TimeSync(bool),
    /// Rejected by signature checking (counted in `auth_rejected`). A command addressed to
    /// this head is answered instead, with [`AckResult::Unauthenticated`].
    Unauthenticated(AuthError),
    /// Nothing for this device (a message for another head, or one only a host receives).
    Ignored,
}

impl Handled {
    /// The body to send back, if any (give it to [`Device::message`]).
    pub fn reply(&self) -> Option<Body> {
        match self {
            Handled::Command {
                ack, answer: true, ..
            } => Some(Body::CommandAck(*ack)),
            Handled::Hello {
                reply: Some(hello), ..
            }
            | Handled::HelloRefused { reply: Some(hello) } => Some(Body::Hello(*hello)),
            Handled::HelloUnauthenticated { reply, .. } => Some(Body::Hello(*reply)),
            Handled::Heartbeat(Some(t)) => Some(Body::Telemetry(t.clone())),
            _ => None,
        }
    }

    /// Whether the link may move its reply address (UDP, §6.2) to this message's source
    /// (`PROTOCOL.md` §13.4): only for a message of the current session from the session's
    /// source (a Hello that adopted or repeated the session included), never for a refused,
    /// foreign, unauthenticated or ignored one. The reply to *this* message (if any) goes
    /// to its source either way.
    pub fn moves_reply(&self) -> bool {
        match self {
            Handled::Frame(_)
            | Handled::Targets(_)
            | Handled::Held { .. }
            | Handled::PlayoutDropped(_)
            | Handled::Hello { .. }
            | Handled::Heartbeat(_)
            | Handled::TimeSync(_) => true,
            Handled::Command { from_session, .. } => *from_session,
            Handled::HelloRefused { .. }
            | Handled::HelloUnauthenticated { .. }
            | Handled::Foreign
            | Handled::Unauthenticated(_)
            | Handled::Ignored => false,
        }
    }
}
