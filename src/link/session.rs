//! The protocol session over one link (`PROTOCOL.md` §2, §5, §9): sequence numbers, the
//! Hello exchange at start and after every reconnect, key frames at an interval and after
//! every (re)connect or device restart, heartbeats, commands, and what the device says back.
//!
//! [`Session`] is plain state with no I/O: it builds the [`OutMessage`]s a link sends and
//! digests the [`Message`]s a link yields. [`super::ProtocolSink`] drives it.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use super::address::SessionParams;
use super::wire::{
    AckResult, AuthError, Body, Command, CommandAck, CommandKind, FapFrame, FapMask, FapValues,
    Header, Heartbeat, Hello, Identity, Message, MessageType, OutMessage, PROTOCOL_VERSION,
    ProtocolError, Signer, SigningPolicy, Telemetry, TimeSyncReply, TimeSyncRequest, Verifier,
    capabilities, timestamp_from_unix_us,
};
use crate::sink::{HeadCommand, OutFrame, StreamInfo};
use fapstream_protocol::device::session_newer;

/// How often an unanswered Hello is repeated after a (re)connect, and how many times.
pub const HELLO_RETRY: Duration = Duration::from_secs(1);
/// Hello attempts per (re)connect (the first included).
pub const HELLO_ATTEMPTS: u32 = 3;

/// How often an unacknowledged command is repeated (with the same sequence number, so the
/// device carries it out once and acknowledges every copy), and how many times.
pub const COMMAND_RETRY: Duration = Duration::from_millis(100);
/// Command attempts (the first included) for every command but an emergency stop, which is
/// repeated without a limit while the stream runs.
pub const COMMAND_ATTEMPTS: u32 = 10;

/// How far ahead of this host's clock a verified device signature may be and still raise
/// the host's signing floor (`PROTOCOL.md` §10.4, P4): one day, in 10 µs units.
pub const MAX_FLOOR_AHEAD: u64 = 24 * 3600 * 100_000;

/// The device-to-host types a host with a key accepts only signed: every one but Heartbeat
/// (as the device accepts the host's Heartbeat unsigned, `PROTOCOL.md` §10.3).
pub const HOST_SIGNED_TYPES: SigningPolicy = SigningPolicy::OPTIONAL
    .require(MessageType::Hello as u8)
    .require(MessageType::TimeSyncRequest as u8)
    .require(MessageType::CommandAck as u8)
    .require(MessageType::Telemetry as u8);

/// This host's signing clock: the wall clock in 10 µs units since 2015 (`PROTOCOL.md` §10.1,
/// S4), which keeps timestamps increasing across host restarts (P4) as long as the clock is
/// right.
pub fn signing_clock() -> u64 {
    let unix_us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros().min(u128::from(u64::MAX)) as u64);
    timestamp_from_unix_us(unix_us)
}

/// Why a reply was not accepted by signature checking (`PROTOCOL.md` §10.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyRejected {
    /// The verifier's verdict.
    Auth(AuthError),
    /// The link gave the message without its bytes, so a signature cannot be checked.
    Unverifiable,
}

impl std::fmt::Display for ReplyRejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplyRejected::Auth(AuthError::UnknownKey(id)) => write!(
                f,
                "signed under key id {id}, which this link does not hold (give it keyfile=)"
            ),
            ReplyRejected::Auth(e) => write!(f, "{e}"),
            ReplyRejected::Unverifiable => {
                f.write_str("this link cannot check signatures of what it receives")
            }
        }
    }
}

/// A new host session id from the wall clock, in 10 ms units since 2015 (wrapping, never
/// 0): a host that restarts picks a session newer, in u32 serial-number order, than the one
/// it had (within 248 days), as the safety model's ordered sessions ask. A device that
/// refuses it as older answers with the session it keeps, and the host takes the next one
/// ([`Session::accept`]).
fn clock_session() -> u32 {
    nonzero((signing_clock() / 1000) as u32)
}

fn nonzero(id: u32) -> u32 {
    if id == 0 { 1 } else { id }
}

/// Host heartbeat states (`PROTOCOL.md` §5.2).
const HOST_IDLE: u8 = 0;
const HOST_STREAMING: u8 = 1;

/// What the device said, digested by [`Session::accept`].
#[derive(Clone, Debug, PartialEq)]
pub enum DeviceEvent {
    /// The device's Hello: a reply to ours, or its own after it restarted (then the next
    /// frame is a key frame).
    Hello(Hello),
    /// Telemetry.
    Telemetry(Telemetry),
    /// A heartbeat: the device's mode and uptime in ms.
    Heartbeat(Heartbeat),
    /// The device's answer to a command (`acked`: a verified answer to the command being
    /// repeated that ends its repeats).
    CommandAck {
        /// The answer.
        ack: CommandAck,
        /// Whether it ended the pending command's repeats.
        acked: bool,
    },
    /// The device asks for the host's clock (`PROTOCOL.md` §11): answer with
    /// [`Session::time_sync_reply`].
    TimeSyncRequest {
        /// The request.
        request: TimeSyncRequest,
        /// When it arrived.
        received: Instant,
    },
    /// A message a device must not send (a FapFrame, a Command, ...): counted as rejected.
    Unexpected(&'static str),
}

#[derive(Clone, Debug)]
struct PendingCommand {
    command: HeadCommand,
    message: OutMessage,
    /// The command as built, re-signed for every repeat (a signed repeat with the same bytes
    /// would be rejected as a replay, `PROTOCOL.md` §10.2 V5; same `seq`, so the device still
    /// carries it out once).
    plain: Message,
    attempts: u32,
    next_at: Instant,
}

/// The host side of the protocol on one link.
#[derive(Clone, Debug)]
pub struct Session {
    params: SessionParams,
    rate_hz: u16,
    origin: Instant,
    /// This host's session id (`PROTOCOL.md` §5.1): nonzero, new for every session.
    session_id: u32,
    links: u8,
    /// One counter per sequence space (indexed by [`MessageType::sequence_space`]).
    seqs: [u16; 256],
    pending_command: Option<PendingCommand>,
    /// A command given while an emergency stop is still unanswered: sent once the stop is
    /// (a later one replaces it), so nothing overtakes a stop.
    waiting_command: Option<HeadCommand>,
    key_interval: Duration,
    last_key: Option<Instant>,
    key_pending: bool,
    hello_attempts: u32,
    next_hello: Option<Instant>,
    device: Option<Hello>,
    /// The device's stop id as last reported (Hello, CommandAck, Telemetry): what a Resume
    /// names (`PROTOCOL.md` §13.2).
    stop_id: u32,
    incompatible: Option<String>,
    last_mask: FapMask,
    streaming: bool,
    signer: Option<Signer>,
    verifier: Verifier<1>,
}

impl Session {
    /// A session with `params` for a stream at `stream.rate_hz` over a link of kind `links`
    /// (the Hello's `links` bits), with a fresh random session id.
    pub fn new(params: SessionParams, stream: &StreamInfo, links: u8) -> Self {
        let rate = stream.rate_hz;
        let rate_hz = if rate.is_finite() && rate >= 0.5 {
            rate.round().min(f64::from(u16::MAX)) as u16
        } else {
            0
        };
        Session {
            params,
            rate_hz,
            origin: stream.origin,
            session_id: clock_session(),
            links,
            seqs: [0; 256],
            pending_command: None,
            waiting_command: None,
            key_interval: Duration::from_millis(u64::from(params.key_interval_ms)),
            last_key: None,
            key_pending: true,
            hello_attempts: 0,
            next_hello: None,
            device: None,
            stop_id: 0,
            incompatible: None,
            last_mask: FapMask::empty(),
            streaming: false,
            signer: params.signing.map(|k| Signer::new(k.signing_key(), 0)),
            verifier: {
                let mut v = Verifier::new(SigningPolicy::OPTIONAL);
                if let Some(k) = params.signing {
                    // A table of one cannot be full.
                    let _ = v.add_key(k.signing_key(), 0);
                    v.set_policy(HOST_SIGNED_TYPES);
                    // A host bounds device timestamps by its clock, not by the last one: a
                    // device signs from 1 until it hears a host (S4, §10.2 V6).
                    v.set_max_jump(u64::MAX);
                }
                v
            },
        }
    }

    /// Whether this session signs what it sends (a key was given).
    pub fn signs(&self) -> bool {
        self.signer.is_some()
    }

    /// The last signature timestamp used (0 before the first, or unsigned).
    pub fn last_signature_timestamp(&self) -> u64 {
        self.signer.as_ref().map_or(0, Signer::last_timestamp)
    }

    /// Checks a received message's signature before it is acted on (`PROTOCOL.md` §10.2):
    /// `bytes` as the link delivered them (`None` if the link does not keep them). With a
    /// key, every device type but Heartbeat must be signed with it, covering the device's
    /// identity (§10.1 S3: the key file's `device`, or else the `unique_id` of the first
    /// device Hello that verifies under it, which this session's signatures then cover too,
    /// §10.4 P5); without one, signed messages are rejected (V3). A verified signature also
    /// raises this host's signing floor past the device's timestamp (P4: the device signs
    /// above the highest host timestamp it accepted, and its Hello above its replay floor).
    /// A device timestamp more than [`MAX_FLOOR_AHEAD`] ahead of this host's clock is
    /// rejected ([`AuthError::TooFarAhead`], §10.2 V6) and moves nothing.
    pub fn verify(&mut self, bytes: Option<&[u8]>) -> Result<(), ReplyRejected> {
        let Some(bytes) = bytes else {
            return if self.signer.is_some() {
                Err(ReplyRejected::Unverifiable)
            } else {
                Ok(())
            };
        };
        // V6 for a receiver with a calendar clock: not more than a day ahead of it.
        if self.signer.is_some()
            && let Ok((_, Some(sig))) = fapstream_protocol::signing::split(bytes)
            && sig.timestamp > signing_clock().saturating_add(MAX_FLOOR_AHEAD)
        {
            return Err(ReplyRejected::Auth(AuthError::TooFarAhead));
        }
        let verified = match self.identity_candidate(bytes) {
            Some(identity) => {
                // Tried bound to the identity the Hello names; kept only if it verifies.
                let mut trial = self.verifier.clone();
                trial.bind(identity);
                let v = trial.verify(bytes).map_err(ReplyRejected::Auth)?;
                self.verifier = trial;
                if let Some(signer) = self.signer.as_mut() {
                    let key = signer.key().bound(identity);
                    signer.set_key(key);
                }
                v
            }
            None => self.verifier.verify(bytes).map_err(ReplyRejected::Auth)?,
        };
        if let (Some(sig), Some(signer)) = (verified.signature, self.signer.as_mut()) {
            signer.advance_past(sig.timestamp);
        }
        Ok(())
    }

    /// The identity a device Hello in `bytes` names, when this session signs, its key file
    /// pins no device and its keys cover another identity (§10.4 P5).
    fn identity_candidate(&self, bytes: &[u8]) -> Option<u64> {
        let signer = self.signer.as_ref()?;
        if self.params.signing.is_some_and(|k| k.device.is_some()) {
            return None;
        }
        match Message::decode(bytes) {
            Ok(Message {
                header,
                body: Body::Hello(h),
            }) if header.from_device && h.identity.unique_id != signer.key().identity() => {
                Some(h.identity.unique_id)
            }
            _ => None,
        }
    }

    /// The device identity this session's signatures cover (0 before it is known).
    pub fn signing_identity(&self) -> Option<u64> {
        self.signer.as_ref().map(|s| s.key().identity())
    }

    /// The session parameters.
    pub fn params(&self) -> SessionParams {
        self.params
    }

    /// This host's session id (sent in Hello and in every Command).
    pub fn session_id(&self) -> u32 {
        self.session_id
    }

    /// The device's Hello, once it answered.
    pub fn device(&self) -> Option<&Hello> {
        self.device.as_ref()
    }

    /// Why the device cannot be streamed to (its versions do not overlap ours), if so.
    pub fn incompatible(&self) -> Option<&str> {
        self.incompatible.as_deref()
    }

    /// The link was opened or reopened: the next frame is a key frame and the Hello
    /// exchange starts again. Returns the Hello to send.
    pub fn connected(&mut self, now: Instant) -> Result<OutMessage, ProtocolError> {
        self.key_pending = true;
        self.hello_attempts = 0;
        self.hello(now)
    }

    /// When an unanswered Hello should be repeated (`None`: answered or given up).
    pub fn hello_due(&self) -> Option<Instant> {
        self.next_hello
    }

    /// Our Hello (`PROTOCOL.md` §5.1); schedules a repeat while unanswered.
    pub fn hello(&mut self, now: Instant) -> Result<OutMessage, ProtocolError> {
        self.hello_attempts += 1;
        self.next_hello = (self.hello_attempts < HELLO_ATTEMPTS).then(|| now + HELLO_RETRY);
        let hello = Hello {
            min_version: PROTOCOL_VERSION,
            max_version: PROTOCOL_VERSION,
            channel_count: 0,
            max_rate_hz: self.rate_hz,
            capabilities: capabilities::FAP_FRAMES,
            faps_supported: FapMask::all(),
            session: self.session_id,
            identity: Identity::default(),
            links: self.links,
            heartbeat_interval_ms: self.params.heartbeat_ms.min(u32::from(u16::MAX)) as u16,
            telemetry_interval_ms: self.params.telemetry_ms.min(u32::from(u16::MAX)) as u16,
            playout_delay_ms: 0,
            stop_id: 0,
            replay_floor: 0,
        };
        let stamp = self.stamp(now);
        self.encode(Body::Hello(hello), stamp)
    }

    /// The FapFrame for `frame`, as a key frame when the producer asked, when one is due
    /// (interval, reconnect, a lost key frame, device restart). `None` when the device is
    /// incompatible (nothing but Hello may be sent then, §9); an error when the values do
    /// not encode (FAP 1/2 fields out of range).
    pub fn frame(
        &mut self,
        frame: &OutFrame,
        now: Instant,
    ) -> Result<Option<OutMessage>, ProtocolError> {
        if self.incompatible.is_some() {
            return Ok(None);
        }
        let due = self
            .last_key
            .is_none_or(|t| now.duration_since(t) >= self.key_interval);
        let key = frame.key_frame || self.key_pending || due;
        let message = self.encode(
            Body::FapFrame(FapFrame {
                key_frame: key,
                values: frame.values,
            }),
            frame.timestamp_us as u32,
        )?;
        if key {
            self.last_key = Some(now);
            self.key_pending = false;
        }
        self.last_mask = frame.values.mask;
        self.streaming = true;
        Ok(Some(message))
    }

    /// A frame built by [`Session::frame`] was not sent: if it was a key frame, the next
    /// frame is one.
    pub fn frame_not_sent(&mut self, message: &OutMessage) {
        if message.is_key_frame() {
            self.key_pending = true;
        }
    }

    /// A frame was dropped before the session saw it (the link was down): nothing to do
    /// beyond the key frame that follows every reconnect; kept for symmetry and clarity.
    pub fn frame_skipped(&mut self) {}

    /// The neutral key frame sent at shutdown: every FAP driven so far, at 0 (`PROTOCOL.md`
    /// §5.3: the device returns them to neutral within its slew limits and keeps following;
    /// unlike [`HeadCommand::Neutral`] it does not park the head).
    pub fn neutral_frame(&mut self, now: Instant) -> Result<Option<OutMessage>, ProtocolError> {
        if self.incompatible.is_some() || !self.streaming {
            return Ok(None);
        }
        let values = FapValues {
            mask: self.last_mask,
            ..FapValues::default()
        };
        let stamp = self.stamp(now);
        let message = self.encode(
            Body::FapFrame(FapFrame {
                key_frame: true,
                values,
            }),
            stamp,
        )?;
        self.last_key = Some(now);
        Ok(Some(message))
    }

    /// A heartbeat (`streaming` after the first frame, else idle; `idle` forces idle, for
    /// the last heartbeat at shutdown).
    pub fn heartbeat(&mut self, now: Instant, idle: bool) -> Result<OutMessage, ProtocolError> {
        let state = if self.streaming && !idle {
            HOST_STREAMING
        } else {
            HOST_IDLE
        };
        let uptime_ms = now.duration_since(self.origin).as_millis() as u32;
        let stamp = self.stamp(now);
        self.encode(Body::Heartbeat(Heartbeat { state, uptime_ms }), stamp)
    }

    /// A device command: its message, or `None` when it waits behind an emergency stop
    /// that has no verified answer yet (it is sent once the stop has one; a later command
    /// replaces it). A newer command supersedes any other one still being repeated (its
    /// answer no longer matters); an emergency stop supersedes anything.
    pub fn command(
        &mut self,
        command: HeadCommand,
        now: Instant,
    ) -> Result<Option<OutMessage>, ProtocolError> {
        if command != HeadCommand::EmergencyStop && self.stop_pending() {
            self.waiting_command = Some(command);
            return Ok(None);
        }
        if command == HeadCommand::EmergencyStop {
            self.waiting_command = None;
        }
        self.send_command(command, now).map(Some)
    }

    fn send_command(
        &mut self,
        command: HeadCommand,
        now: Instant,
    ) -> Result<OutMessage, ProtocolError> {
        let kind = match command {
            HeadCommand::Neutral => CommandKind::GoNeutral,
            HeadCommand::EmergencyStop => CommandKind::EmergencyStop,
            HeadCommand::Resume => CommandKind::Resume {
                stop_id: self.stop_id,
            },
        };
        let stamp = self.stamp(now);
        let (message, plain) =
            self.encode_keep(Body::Command(Command::new(kind, self.session_id)), stamp)?;
        self.pending_command = Some(PendingCommand {
            command,
            message: message.clone(),
            plain,
            attempts: 1,
            next_at: now + COMMAND_RETRY,
        });
        Ok(message)
    }

    /// Whether an emergency stop is being repeated (no verified answer yet).
    pub fn stop_pending(&self) -> bool {
        self.pending_command
            .as_ref()
            .is_some_and(|p| p.command == HeadCommand::EmergencyStop)
    }

    /// When the unacknowledged command is due to be repeated (or a waiting one to be sent).
    pub fn command_due(&self) -> Option<Instant> {
        match (&self.pending_command, self.waiting_command) {
            (Some(p), _) => Some(p.next_at),
            (None, Some(_)) => Some(Instant::now()),
            (None, None) => None,
        }
    }

    /// The repeat of the unacknowledged command (same sequence number, re-signed on a keyed
    /// link), the command that waited behind a stop now answered, or `Err(())` when a
    /// command other than an emergency stop has been sent [`COMMAND_ATTEMPTS`] times
    /// without a verified answer (it is then given up). An emergency stop is repeated until
    /// a verified answer, without a limit. `Ok(None)` when nothing is pending.
    #[allow(clippy::result_unit_err)]
    pub fn command_retry(&mut self, now: Instant) -> Result<Option<OutMessage>, ()> {
        let Some(p) = self.pending_command.as_mut() else {
            return match self.waiting_command.take() {
                Some(c) => Ok(self.send_command(c, now).ok()),
                None => Ok(None),
            };
        };
        if p.attempts >= COMMAND_ATTEMPTS && p.command != HeadCommand::EmergencyStop {
            self.pending_command = None;
            return Err(());
        }
        p.attempts = p.attempts.saturating_add(1);
        p.next_at = now + COMMAND_RETRY;
        if let Some(signer) = self.signer.as_mut()
            && let Ok(m) = OutMessage::encode_signed(&p.plain, signer, signing_clock())
        {
            p.message = m;
        }
        Ok(Some(p.message.clone()))
    }

    /// What a verified CommandAck for the pending command (same seq and session) does to
    /// its retries: true if they end. The device's decision ends them (Accepted, Duplicate,
    /// NotPermitted, WrongStop, a Stale non-stop), except that Unauthenticated (our
    /// signature failed, e.g. overtaken by a later-signed frame, §10.2 V5) is answered by
    /// the next, re-signed repeat, and an emergency stop not carried out is never given up:
    /// WrongSession keeps it repeating while the Hello exchange starts again, and Stale
    /// re-issues it under a new sequence number.
    fn answered(&mut self, result: AckResult) -> bool {
        let stop = self.stop_pending();
        match result {
            AckResult::Unauthenticated => false,
            AckResult::WrongSession if stop => false,
            AckResult::Stale if stop => {
                self.restamp_pending();
                false
            }
            _ => true,
        }
    }

    /// Re-encodes the pending command under the next sequence number and the current
    /// session (its old number is Stale, or its session was refused), due at once (the
    /// worker's retry sends it).
    fn restamp_pending(&mut self) {
        let now = Instant::now();
        let Some(p) = self.pending_command.take() else {
            return;
        };
        match self.send_command(p.command, now) {
            Ok(_) => {
                if let Some(q) = self.pending_command.as_mut() {
                    q.next_at = now;
                }
            }
            Err(_) => self.pending_command = Some(p),
        }
    }

    /// The answer to a device's time-sync request: `t2` when it arrived, `t3` now, on the
    /// clock of every header's `timestamp_us`.
    pub fn time_sync_reply(
        &mut self,
        request: &TimeSyncRequest,
        received: Instant,
        now: Instant,
    ) -> Result<OutMessage, ProtocolError> {
        let reply = TimeSyncReply {
            device_send_us: request.device_send_us,
            host_receive_us: self.stamp(received),
            host_send_us: self.stamp(now),
        };
        let stamp = self.stamp(now);
        self.encode(Body::TimeSyncReply(reply), stamp)
    }

    /// Digests a message from the device, once [`Session::verify`] passed it (on a keyed
    /// link only a verified CommandAck with the pending command's seq and session ends its
    /// repeats).
    pub fn accept(&mut self, message: &Message) -> DeviceEvent {
        match &message.body {
            Body::Hello(h) => {
                // A reply to ours or the device's own after a restart: either way the next
                // frame is a key frame (§5.3: after every Hello).
                self.key_pending = true;
                // Until the device has answered with our session, a Hello carrying another one
                // refuses ours.
                let awaiting = self.device.is_none_or(|d| d.session != self.session_id);
                self.next_hello = None;
                if awaiting
                    && h.session != 0
                    && h.session != self.session_id
                    && !session_newer(self.session_id, h.session)
                {
                    // Our Hello was refused as older than the session the device adopted
                    // (PROTOCOL.md §13.5): take the next session after it and say Hello again
                    // at once; a command still repeating goes again under it. (An adopted
                    // session older than ours means our Hello is not yet taken: nothing
                    // changes.)
                    self.session_id = nonzero(h.session.wrapping_add(1));
                    self.hello_attempts = 0;
                    self.next_hello = Some(Instant::now());
                    if self.pending_command.is_some() {
                        self.restamp_pending();
                    }
                }
                // A Hello that has still not adopted our session (the device refused ours:
                // signed for another identity or below its floor, §10.4 P5; or it restarted):
                // ours again at once, now signed as the device asked.
                if self.next_hello.is_none()
                    && h.session != self.session_id
                    && self.hello_attempts < HELLO_ATTEMPTS
                {
                    self.next_hello = Some(Instant::now());
                }
                self.incompatible = if h.min_version <= PROTOCOL_VERSION
                    && PROTOCOL_VERSION <= h.max_version
                {
                    None
                } else {
                    Some(format!(
                        "device speaks protocol versions {}..={}, this host {PROTOCOL_VERSION}: not streaming",
                        h.min_version, h.max_version
                    ))
                };
                self.stop_id = h.stop_id;
                self.device = Some(*h);
                DeviceEvent::Hello(*h)
            }
            Body::CommandAck(ack) => {
                // Only a verified answer gets here (the worker checks signatures first): on
                // a keyed link, no unauthenticated answer ends a retry.
                self.stop_id = ack.stop_id;
                let matches = self.pending_command.as_ref().is_some_and(|p| {
                    p.message.seq() == ack.command_seq && ack.session == self.session_id
                });
                let acked = matches && self.answered(ack.result);
                if acked {
                    self.pending_command = None;
                }
                if matches && ack.result == AckResult::WrongSession {
                    // The device has not adopted this session (it restarted, or our Hello
                    // was lost): start the Hello exchange again at once.
                    self.hello_attempts = 0;
                    self.next_hello = Some(Instant::now());
                }
                DeviceEvent::CommandAck { ack: *ack, acked }
            }
            Body::TimeSyncRequest(request) => DeviceEvent::TimeSyncRequest {
                request: *request,
                received: Instant::now(),
            },
            Body::TimeSyncReply(_) => DeviceEvent::Unexpected("TimeSyncReply from the device"),
            Body::Telemetry(t) => {
                self.stop_id = t.stop_id;
                DeviceEvent::Telemetry(t.clone())
            }
            Body::Heartbeat(h) => DeviceEvent::Heartbeat(*h),
            Body::FapFrame(_) => DeviceEvent::Unexpected("FapFrame from the device"),
            Body::ChannelTargets(_) => DeviceEvent::Unexpected("ChannelTargets from the device"),
            Body::Command(_) => DeviceEvent::Unexpected("Command from the device"),
        }
    }

    fn stamp(&self, now: Instant) -> u32 {
        now.saturating_duration_since(self.origin).as_micros() as u32
    }

    /// Encodes one message with the next sequence number of its type's sequence space
    /// (`PROTOCOL.md` §2; the number is used only when the message encodes), signed when
    /// the session has a key (`PROTOCOL.md` §10, S4 timestamps from [`signing_clock`]).
    fn encode(&mut self, body: Body, timestamp_us: u32) -> Result<OutMessage, ProtocolError> {
        self.encode_keep(body, timestamp_us).map(|(m, _)| m)
    }

    /// [`Session::encode`], also returning the message as built (before signing).
    fn encode_keep(
        &mut self,
        body: Body,
        timestamp_us: u32,
    ) -> Result<(OutMessage, Message), ProtocolError> {
        let space = usize::from(MessageType::sequence_space(body.msg_type()));
        let header = Header {
            head_id: self.params.head_id,
            seq: self.seqs[space],
            timestamp_us,
            from_device: false,
        };
        let message = Message::new(header, body);
        let out = match self.signer.as_mut() {
            Some(signer) => OutMessage::encode_signed(&message, signer, signing_clock())?,
            None => OutMessage::encode(&message)?,
        };
        self.seqs[space] = self.seqs[space].wrapping_add(1);
        Ok((out, message))
    }
}
