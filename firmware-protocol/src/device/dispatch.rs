//! [`Device`]: the protocol side of a head's firmware around the device core ([`Head`]): the
//! order of the receive checks, the routing of each message by its source (the session's
//! or another, `PROTOCOL.md` §13), the stream to the head or through the optional playout
//! delay (`device/playout.rs`). The host session and the commands are in
//! `device/session.rs`, what the device sends in `device/outgoing.rs`.

use super::command::{ApplyOutcome, Mode};
use super::convert::head_values;
use super::counters::{Counters, bump};
use super::handled::Handled;
use super::head::Head;
use super::info::DeviceInfo;
use super::playout::{Offered, Playout, PlayoutError, Stream};
use super::session::LastCommand;
use super::source::Source;
use crate::error::Error;
use crate::message::{BROADCAST_HEAD, Body, Header, Message, MessageType, Packet};
use crate::playout::{PlayoutConfig, PlayoutCounters};
use crate::signing::{AuthError, DeviceAuth, SigningPolicy};
use crate::time_sync::{ClockMap, TimeSync, TimeSyncConfig};

mod auth;

/// Keys a device holds at once (the current one and the next, for rotation).
pub const DEVICE_KEYS: usize = 2;
/// Time-sync samples a device keeps.
pub const TIME_SYNC_SAMPLES: usize = 8;
/// How often [`Device::poll`] starts a clock exchange when the device has
/// [`capabilities::TIME_SYNC`](crate::message::capabilities::TIME_SYNC) (or a playout delay), once it holds
/// [`TIME_SYNC_FAST_SAMPLES`] samples, µs (`PROTOCOL.md` §11.1 T3).
pub const TIME_SYNC_INTERVAL_US: u64 = 1_000_000;
/// How often [`Device::poll`] starts a clock exchange after a new host session until it holds
/// [`TIME_SYNC_FAST_SAMPLES`] samples, µs (T3).
pub const TIME_SYNC_FAST_INTERVAL_US: u64 = 100_000;
/// Samples a device gathers at [`TIME_SYNC_FAST_INTERVAL_US`] after a new host session (T3).
pub const TIME_SYNC_FAST_SAMPLES: u32 = 4;

/// The message types a device with a key accepts only signed (`PROTOCOL.md` §10): every
/// type that changes what the head does or when.
pub const SIGNED_TYPES: SigningPolicy = SigningPolicy::OPTIONAL
    .require(MessageType::Hello as u8)
    .require(MessageType::FapFrame as u8)
    .require(MessageType::ChannelTargets as u8)
    .require(MessageType::Command as u8)
    .require(MessageType::TimeSyncReply as u8);

/// Sequence spaces of the messages a device sends (`PROTOCOL.md` §2): one counter each.
pub(super) const DEVICE_TYPES: [MessageType; 5] = [
    MessageType::Hello,
    MessageType::Heartbeat,
    MessageType::TimeSyncRequest,
    MessageType::CommandAck,
    MessageType::Telemetry,
];

/// One head's firmware protocol state around its device core (`PROTOCOL.md` §5, §9, §11)
/// with room for `N` channels and `P` stream messages held for playout (0, the default: no
/// playout delay possible; see [`Device::set_playout`]).
///
/// Allocation-free and panic-free like the core: it can live in a `static`. Each held
/// message takes about 340 bytes (a FAP frame's values), so `P` = 24 costs about 8 KB
/// (`Device<6>` 1.9 KB, `Device<6, 24>` 10.1 KB on x86-64, `PROTOCOL.md` §11.3).
#[derive(Clone, Debug)]
pub struct Device<const N: usize, const P: usize = 0> {
    pub(super) head: Head<N>,
    pub(super) info: DeviceInfo,
    /// The adopted host session (0: none yet).
    pub(super) session: u32,
    /// The source of the Hello that adopted the session (`None`: no session, no binding).
    pub(super) bound: Option<Source>,
    pub(super) last_command: Option<LastCommand>,
    /// The stop id: advanced by every stop carried out, named by a Resume (§13.2).
    pub(super) stop_id: u32,
    /// The replay floor the firmware set (from non-volatile storage).
    pub(super) replay_floor: u64,
    pub(super) tx_seq: [u16; DEVICE_TYPES.len()],
    /// The counters the device (not the head) keeps: link drops, signature failures and the
    /// refusals by reason (the head's fields stay 0 here).
    pub(super) refused: Counters,
    pub(super) started_us: Option<u64>,
    pub(super) announced: bool,
    pub(super) next_heartbeat_us: u64,
    pub(super) next_telemetry_us: u64,
    /// When the last clock exchange was started (`None`: start one at the next poll).
    pub(super) last_sync_us: Option<u64>,
    pub(super) page: u8,
    pub(super) auth: DeviceAuth<DEVICE_KEYS>,
    pub(super) time_sync: TimeSync<TIME_SYNC_SAMPLES>,
    /// `time_sync`'s sample count at its last reset (for the T3 schedule).
    pub(super) sync_base: u32,
    pub(super) playout: Playout<P>,
}

impl<const N: usize> Device<N> {
    /// A device around `head`, announcing `info`, with no room for a playout delay: stream
    /// messages are applied on arrival. It has adopted no host session yet.
    pub fn new(head: Head<N>, info: DeviceInfo) -> Self {
        Self::build(head, info)
    }
}

impl<const N: usize, const P: usize> Device<N, P> {
    /// A device around `head`, announcing `info`, holding up to `P` stream messages for the
    /// playout delay `config` ([`Device::set_playout`], `PROTOCOL.md` §11.2), e.g.
    /// `Device::<6, 24>::with_playout(head, info, config)`. It has adopted no host session
    /// yet. Errors as [`Device::set_playout`].
    pub fn with_playout(
        head: Head<N>,
        info: DeviceInfo,
        config: PlayoutConfig,
    ) -> Result<Self, PlayoutError> {
        let mut device = Self::build(head, info);
        device.set_playout(config)?;
        Ok(device)
    }

    fn build(head: Head<N>, info: DeviceInfo) -> Self {
        Device {
            head,
            info,
            session: 0,
            bound: None,
            last_command: None,
            stop_id: 1,
            replay_floor: 0,
            tx_seq: [0; DEVICE_TYPES.len()],
            refused: Counters::default(),
            started_us: None,
            announced: false,
            next_heartbeat_us: 0,
            next_telemetry_us: 0,
            last_sync_us: None,
            page: 0,
            auth: DeviceAuth::new(info.identity.unique_id),
            time_sync: TimeSync::new(TimeSyncConfig::default()),
            sync_base: 0,
            playout: Playout::new(),
        }
    }

    /// Sets the playout delay and its limits (`PROTOCOL.md` §11.2): with `delay_us` above 0,
    /// FapFrame and ChannelTargets are held (at most `P`) and reach the head at the device
    /// time their timestamp maps to plus the delay, released by [`Device::poll`] (and by
    /// [`Device::handle`]); the device runs the clock exchange (§11.1) and its Hello
    /// announces the delay (rounded up to ms) and capability bits 4 and 5. A `delay_us` of 0
    /// switches playout off: messages are applied on arrival, as by default. Held messages
    /// are dropped either way.
    ///
    /// Errors: [`PlayoutError::NoCapacity`] for a delay when `P` is 0,
    /// [`PlayoutError::DelayTooLong`] above 65 535 ms, [`PlayoutError::MaxAheadBelowDelay`].
    pub fn set_playout(&mut self, config: PlayoutConfig) -> Result<(), PlayoutError> {
        self.playout.configure(config)
    }

    /// The playout configuration in force, `None` when messages are applied on arrival.
    pub fn playout(&self) -> Option<PlayoutConfig> {
        self.playout.config()
    }

    /// The counters of the playout rules P1-P5 (`PROTOCOL.md` §11.2). Telemetry has no field
    /// for them in protocol version 1: its counters count what the head did with released
    /// messages; these count what the buffer did before.
    pub fn playout_counters(&self) -> PlayoutCounters {
        self.playout.counters()
    }

    /// Stream messages held for playout now.
    pub fn playout_held(&self) -> usize {
        self.playout.len()
    }

    /// When the next held stream message is due (device time, µs), if any: the firmware may
    /// sleep until then (or its next heartbeat) before calling [`Device::poll`].
    pub fn next_playout_due(&self) -> Option<u64> {
        self.playout.next_due()
    }

    /// The host-to-device clock mapping from the time-sync exchange, if one is known.
    pub fn clock_map(&self, now_us: u64) -> Option<ClockMap> {
        self.time_sync.clock_map(now_us)
    }

    /// Sets the stop id the device starts from (`PROTOCOL.md` §13.2): a random or persisted
    /// value from the firmware, so a Resume recorded before a restart names no stop of
    /// this run. 0 (never a stop id) becomes 1. Call it before the first message.
    pub fn set_stop_id(&mut self, stop_id: u32) {
        self.stop_id = stop_id.max(1);
    }

    /// The current stop id: the one a Resume must name to release the stop in force.
    pub fn stop_id(&self) -> u32 {
        self.stop_id
    }

    /// Sets the replay floor the Hello reports (`PROTOCOL.md` §10.4 P4), e.g. the one
    /// restored from non-volatile storage; the verifier's high water is reported once
    /// higher.
    pub fn set_replay_floor(&mut self, floor: u64) {
        self.replay_floor = floor;
    }

    /// [`Device::receive_from`] for a point-to-point link ([`Source::PointToPoint`]).
    pub fn receive(&mut self, bytes: &[u8], now_us: u64) -> Result<Handled, Error> {
        self.receive_from(bytes, Source::PointToPoint, now_us)
    }

    /// Receives the bytes of one message (as the link delivered them: header, body, CRC and
    /// signature if any) from `source` at `now_us`, with the checks in the order of
    /// `PROTOCOL.md` §4 and §13.3: the message itself (lengths, CRC, header, body;
    /// transmission errors are counted as link drops and returned, so a bad CRC reaches
    /// `crc_errors`), its address (another head's or a device's message is ignored, not
    /// verified and not counted), its signature against the provisioned keys (§10;
    /// failures are counted and reported as [`Handled::Unauthenticated`], a command
    /// addressed here is acknowledged with
    /// [`AckResult::Unauthenticated`](crate::message::AckResult::Unauthenticated)), then its
    /// source and its meaning. [`Handled::moves_reply`] says whether the link may send its
    /// replies to `source` from now on.
    pub fn receive_from(
        &mut self,
        bytes: &[u8],
        source: Source,
        now_us: u64,
    ) -> Result<Handled, Error> {
        let decoded = crate::signing::split(bytes)
            .and_then(|(message, _)| Packet::new_checked(message))
            .and_then(|p| Message::from_packet(&p));
        let msg = match decoded {
            Ok(msg) => msg,
            Err(e) => {
                self.note_link_error(&e);
                return Err(e);
            }
        };
        if !self.addressed_here(&msg.header) {
            return Ok(Handled::Ignored);
        }
        // The signature check: one step of its own (`PROTOCOL.md` §10.2).
        let signed = match self.auth.verify(bytes) {
            Ok(v) => v.signature.is_some(),
            Err(AuthError::Message(e)) => {
                self.note_link_error(&e);
                return Err(e);
            }
            Err(e) => return Ok(self.reject(Some(&msg), e)),
        };
        Ok(self.dispatch(&msg, source, signed, now_us))
    }

    /// Whether a host message for this head (its id or broadcast).
    fn addressed_here(&self, h: &Header) -> bool {
        !h.from_device && (h.head_id == self.info.head_id || h.head_id == BROADCAST_HEAD)
    }

    /// The device core.
    pub fn head(&self) -> &Head<N> {
        &self.head
    }

    /// The device core, to seed positions or drive it directly.
    pub fn head_mut(&mut self) -> &mut Head<N> {
        &mut self.head
    }

    /// What the device announces.
    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// The host session adopted from the last host Hello (0 = none).
    pub fn session(&self) -> u32 {
        self.session
    }

    /// The source the adopted session is bound to (`None` before any host Hello).
    pub fn session_source(&self) -> Option<Source> {
        self.bound
    }

    /// Sequence number of the last command the device decided in this session (carried
    /// out or refused as NotPermitted or WrongStop).
    pub fn last_command_seq(&self) -> Option<u16> {
        self.last_command.map(|c| c.seq)
    }

    /// Every counter Telemetry reports: the head's, with the device's own (link drops,
    /// signature failures, refusals by reason).
    pub fn counters(&self) -> Counters {
        let mut c = self.head.counters();
        let r = &self.refused;
        c.link_dropped = r.link_dropped;
        c.auth_rejected = r.auth_rejected;
        c.foreign_source = r.foreign_source;
        c.stale_hellos = r.stale_hellos;
        c.wrong_session = r.wrong_session;
        c.stale_commands = r.stale_commands;
        c.wrong_stop = r.wrong_stop;
        c.not_permitted = r.not_permitted;
        c
    }

    /// Counts a frame or transfer the link layer threw away (serial receiver, CAN
    /// reassembler, UDP decode); a bad CRC also counts in `crc_errors`.
    pub fn note_link_error(&mut self, error: &Error) {
        bump(&mut self.refused.link_dropped);
        if *error == Error::BadCrc {
            self.head.note_crc_error();
        }
    }

    /// [`Device::handle_from`] for a point-to-point link ([`Source::PointToPoint`]).
    pub fn handle(&mut self, msg: &Message, now_us: u64) -> Handled {
        self.handle_from(msg, Source::PointToPoint, now_us)
    }

    /// Applies one decoded message from `source` at `now_us` (`PROTOCOL.md` §5, §9, §13).
    /// Messages for another head (neither this id nor broadcast) and messages only a host
    /// receives are ignored. With a playout delay (§11.2), held stream messages due by
    /// `now_us` reach the head first, and a FapFrame or ChannelTargets is held
    /// ([`Handled::Held`]), dropped by a playout rule ([`Handled::PlayoutDropped`]) or, when
    /// already due, applied at once.
    ///
    /// A decoded message carries no signature, so once a key is provisioned the types that
    /// must be signed are rejected here as unsigned; use [`Device::receive_from`] with the
    /// bytes.
    pub fn handle_from(&mut self, msg: &Message, source: Source, now_us: u64) -> Handled {
        if !self.addressed_here(&msg.header) {
            return Handled::Ignored;
        }
        if self.requires_signing() && SIGNED_TYPES.requires(msg.body.msg_type() as u8) {
            return self.reject(Some(msg), AuthError::Unsigned);
        }
        self.dispatch(msg, source, false, now_us)
    }

    /// Routes one message addressed here that passed the signature check (`signed`: it
    /// carried a verified signature) by its source (`PROTOCOL.md` §13.4): the session's
    /// source (or any, while no session is adopted) reaches everything; another source
    /// reaches only the emergency stop and the Hello's session order.
    fn dispatch(&mut self, msg: &Message, source: Source, signed: bool, now_us: u64) -> Handled {
        let h = &msg.header;
        let broadcast = h.head_id == BROADCAST_HEAD;
        let answer = !broadcast || self.info.answer_broadcast;
        let trusted = signed || !self.requires_signing();
        let ours = match self.bound {
            Some(bound) => bound == source,
            // No session: any source, but on a keyed device only what was verified.
            None => trusted,
        };
        // Held messages due by now reach the head before this one is looked at.
        self.playout.release(&mut self.head, now_us, None);
        match &msg.body {
            Body::Hello(hello) => self.on_hello(hello, source, answer),
            Body::Command(c) => {
                let ack = self.command(h.seq, c, ours && trusted, now_us);
                // Stopped or parked: nothing held may reach the head later (§11.2 P6).
                if matches!(self.head.mode(), Mode::EmergencyStop | Mode::Parked) {
                    self.playout.clear();
                }
                self.playout.note_trips(&self.head);
                let from_session = ours && trusted && c.session == self.session;
                Handled::Command {
                    ack,
                    answer,
                    from_session,
                }
            }
            Body::CommandAck(_) | Body::Telemetry(_) | Body::TimeSyncRequest(_) => Handled::Ignored,
            _ if !ours => {
                bump(&mut self.refused.foreign_source);
                Handled::Foreign
            }
            Body::FapFrame(f) if !self.playout.active() => {
                Handled::Frame(
                    self.head
                        .apply(h.seq, h.timestamp_us, &head_values(f), now_us),
                )
            }
            Body::ChannelTargets(t) if !self.playout.active() => {
                Handled::Targets(self.head.apply_targets(
                    h.seq,
                    h.timestamp_us,
                    usize::from(t.first_channel),
                    &t.targets,
                    now_us,
                ))
            }
            Body::FapFrame(f) => {
                let body = Stream::Faps(head_values(f));
                self.stream(h, body, now_us, Handled::Frame)
            }
            Body::ChannelTargets(t) => {
                let body = Stream::Targets {
                    first_channel: t.first_channel,
                    targets: t.targets.clone(),
                };
                self.stream(h, body, now_us, Handled::Targets)
            }
            Body::Heartbeat(_) => Handled::Heartbeat(
                (self.info.telemetry_interval_ms == 0 && !broadcast).then(|| self.telemetry()),
            ),
            Body::TimeSyncReply(reply) => {
                Handled::TimeSync(self.time_sync.on_reply(reply, now_us).is_ok())
            }
        }
    }

    /// A FapFrame or ChannelTargets: to the head now, or through the playout buffer.
    fn stream(
        &mut self,
        h: &Header,
        body: Stream,
        now_us: u64,
        applied: fn(ApplyOutcome) -> Handled,
    ) -> Handled {
        let map = self.time_sync.clock_map(now_us);
        let seq_ts = (h.seq, h.timestamp_us);
        match self
            .playout
            .offer(&mut self.head, seq_ts, body, now_us, map.as_ref())
        {
            Offered::Applied(outcome) => applied(outcome),
            Offered::Held { due_us } => Handled::Held { due_us },
            Offered::Dropped(why) => Handled::PlayoutDropped(why),
        }
    }
}
