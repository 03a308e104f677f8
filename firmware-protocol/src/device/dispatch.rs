//! [`Device`]: the protocol side of a head's firmware around the device core ([`Head`]): the
//! host session, command ordering and acknowledgements, the emergency stop's priority, the
//! device's Hello, Heartbeat and paged Telemetry, the clock exchange and the optional playout
//! delay (`device/playout.rs`), and the sequence numbers of everything the device sends
//! (`PROTOCOL.md` §2, §5, §9, §11).

use heapless::Vec;

use super::command::{ApplyOutcome, DeviceCommand, Mode};
use super::convert::head_values;
use super::counters::bump;
use super::handled::Handled;
use super::head::Head;
use super::info::DeviceInfo;
use super::playout::{Offered, Playout, PlayoutError, Stream};
use crate::error::Error;
use crate::fap_set::FapMask;
use crate::message::{
    AckResult, BROADCAST_HEAD, Body, Command, CommandAck, CommandKind, Header, Heartbeat, Hello,
    MAX_CHANNELS, Message, MessageType, PROTOCOL_VERSION, Packet, SeqOrder, Telemetry,
    capabilities, seq_order,
};
use crate::playout::{PlayoutConfig, PlayoutCounters};
use crate::signing::{AuthError, DeviceAuth, SigningPolicy, UnsignedStopPolicy};
use crate::time_sync::{ClockMap, TimeSync, TimeSyncConfig};

mod auth;

/// Keys a device holds at once (the current one and the next, for rotation).
pub const DEVICE_KEYS: usize = 2;
/// Time-sync samples a device keeps.
pub const TIME_SYNC_SAMPLES: usize = 8;
/// How often [`Device::poll`] starts a clock exchange when the device has
/// [`capabilities::TIME_SYNC`] (or a playout delay), once it holds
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
const DEVICE_TYPES: [MessageType; 5] = [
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
/// (`Device<6>` 1.7 KB, `Device<6, 24>` 10.0 KB on x86-64, `PROTOCOL.md` §11.3).
#[derive(Clone, Debug)]
pub struct Device<const N: usize, const P: usize = 0> {
    head: Head<N>,
    info: DeviceInfo,
    session: u32,
    last_command: Option<u16>,
    tx_seq: [u16; DEVICE_TYPES.len()],
    link_dropped: u32,
    auth_rejected: u32,
    started_us: Option<u64>,
    announced: bool,
    next_heartbeat_us: u64,
    next_telemetry_us: u64,
    /// When the last clock exchange was started (`None`: start one at the next poll).
    last_sync_us: Option<u64>,
    page: u8,
    auth: DeviceAuth<DEVICE_KEYS>,
    time_sync: TimeSync<TIME_SYNC_SAMPLES>,
    /// `time_sync`'s sample count at its last reset (for the T3 schedule).
    sync_base: u32,
    playout: Playout<P>,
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
            last_command: None,
            tx_seq: [0; DEVICE_TYPES.len()],
            link_dropped: 0,
            auth_rejected: 0,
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

    /// Receives the bytes of one message (as the link delivered them: header, body, CRC and
    /// signature if any) at `now_us`: checks the signature against the provisioned keys
    /// (`PROTOCOL.md` §10), decodes and handles it. Transmission errors are counted as link
    /// drops and returned; signature failures are counted and reported as
    /// [`Handled::Unauthenticated`] (a command addressed here is acknowledged with
    /// [`AckResult::Unauthenticated`]).
    pub fn receive(&mut self, bytes: &[u8], now_us: u64) -> Result<Handled, Error> {
        let verified = match self.auth.verify(bytes) {
            Ok(v) => v,
            Err(AuthError::Message(e)) => {
                self.note_link_error(&e);
                return Err(e);
            }
            Err(e) => return Ok(self.reject(Message::decode(bytes).ok().as_ref(), e)),
        };
        match Packet::new_checked(verified.message).and_then(|p| Message::from_packet(&p)) {
            // On a keyed device the only unsigned command let through is an emergency stop
            // (the policy); unsigned Heartbeats go the usual way.
            Ok(msg)
                if self.auth.keyed()
                    && verified.signature.is_none()
                    && matches!(msg.body, Body::Command(_)) =>
            {
                Ok(self.unsigned_stop(&msg, now_us))
            }
            Ok(msg) => Ok(self.dispatch(&msg, now_us)),
            Err(e) => {
                self.note_link_error(&e);
                Err(e)
            }
        }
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

    /// Sequence number of the last command carried out (or refused as not permitted) in
    /// this session.
    pub fn last_command_seq(&self) -> Option<u16> {
        self.last_command
    }

    /// Counts a frame or transfer the link layer threw away (serial receiver, CAN
    /// reassembler, UDP decode); a bad CRC also counts in `crc_errors`.
    pub fn note_link_error(&mut self, error: &Error) {
        bump(&mut self.link_dropped);
        if *error == Error::BadCrc {
            self.head.note_crc_error();
        }
    }

    /// Applies one decoded message from the host at `now_us` (`PROTOCOL.md` §5, §9).
    /// Messages for another head (neither this id nor broadcast) and messages only a host
    /// receives are ignored. With a playout delay (§11.2), held stream messages due by
    /// `now_us` reach the head first, and a FapFrame or ChannelTargets is held
    /// ([`Handled::Held`]), dropped by a playout rule ([`Handled::PlayoutDropped`]) or, when
    /// already due, applied at once.
    ///
    /// A decoded message carries no signature, so once a key is provisioned the types that
    /// must be signed are rejected here as unsigned; use [`Device::receive`] with the bytes.
    pub fn handle(&mut self, msg: &Message, now_us: u64) -> Handled {
        if self.requires_signing()
            && self.auth.unsigned_stop_policy() == UnsignedStopPolicy::Accept
            && matches!(&msg.body, Body::Command(c) if c.kind == CommandKind::EmergencyStop)
        {
            return self.unsigned_stop(msg, now_us);
        }
        if self.requires_signing() && SIGNED_TYPES.requires(msg.body.msg_type() as u8) {
            let h = &msg.header;
            if h.from_device || (h.head_id != self.info.head_id && h.head_id != BROADCAST_HEAD) {
                return Handled::Ignored;
            }
            return self.reject(Some(msg), AuthError::Unsigned);
        }
        self.dispatch(msg, now_us)
    }

    fn dispatch(&mut self, msg: &Message, now_us: u64) -> Handled {
        let h = &msg.header;
        let broadcast = h.head_id == BROADCAST_HEAD;
        if h.from_device || (h.head_id != self.info.head_id && !broadcast) {
            return Handled::Ignored;
        }
        let answer = !broadcast || self.info.answer_broadcast;
        // Held messages due by now reach the head before this one is looked at.
        self.playout.release(&mut self.head, now_us, None);
        match &msg.body {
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
            Body::Command(c) => {
                let ack = self.command(h.seq, c, now_us);
                // Stopped or parked: nothing held may reach the head later (§11.2 P6).
                if matches!(self.head.mode(), Mode::EmergencyStop | Mode::Parked) {
                    self.playout.clear();
                }
                self.playout.note_trips(&self.head);
                Handled::Command { ack, answer }
            }
            Body::Hello(hello) => {
                let new_session = hello.session != self.session;
                if new_session {
                    self.session = hello.session;
                    self.last_command = None;
                    self.head.reset_sequence();
                    self.playout.clear();
                    // The host's clock may have restarted (§11.1 T7); sync again at once (T3).
                    self.time_sync.reset();
                    self.sync_base = self.time_sync.counters().samples;
                    self.last_sync_us = None;
                }
                self.head.set_frame_rate_hz(u32::from(hello.max_rate_hz));
                Handled::Hello {
                    new_session,
                    reply: answer.then(|| self.hello()),
                }
            }
            Body::Heartbeat(_) => Handled::Heartbeat(
                (self.info.telemetry_interval_ms == 0 && !broadcast).then(|| self.telemetry()),
            ),
            Body::TimeSyncReply(reply) => {
                Handled::TimeSync(self.time_sync.on_reply(reply, now_us).is_ok())
            }
            Body::CommandAck(_) | Body::Telemetry(_) | Body::TimeSyncRequest(_) => Handled::Ignored,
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

    /// Considers one command (`PROTOCOL.md` §5.5): the emergency stop is always carried out;
    /// anything else only in the adopted session and if newer than the last command.
    fn command(&mut self, seq: u16, c: &Command, now_us: u64) -> CommandAck {
        let in_session = c.session == self.session;
        let order = self.last_command.map(|last| seq_order(seq, last));
        let result = if c.kind == CommandKind::EmergencyStop {
            self.head.command(DeviceCommand::EmergencyStop, now_us);
            if in_session && matches!(order, None | Some(SeqOrder::Newer { .. })) {
                self.last_command = Some(seq);
            }
            AckResult::Accepted
        } else if !in_session {
            AckResult::WrongSession
        } else {
            match order {
                Some(SeqOrder::Duplicate) => AckResult::Duplicate,
                Some(SeqOrder::Older) => AckResult::Stale,
                None | Some(SeqOrder::Newer { .. }) => {
                    self.last_command = Some(seq);
                    if c.kind == CommandKind::GoNeutral && self.head.mode() == Mode::EmergencyStop {
                        AckResult::NotPermitted
                    } else {
                        self.head.command(c.kind.into(), now_us);
                        AckResult::Accepted
                    }
                }
            }
        };
        self.ack(seq, c, result)
    }

    fn ack(&self, seq: u16, c: &Command, result: AckResult) -> CommandAck {
        CommandAck {
            code: c.kind.code(),
            result,
            mode: self.head.mode().as_u8(),
            command_seq: seq,
            session: c.session,
            watchdog_timeout_ms: self.head.status().watchdog_timeout_ms,
        }
    }

    /// The device's Hello (`PROTOCOL.md` §5.1): its channels, the FAPs its calibration uses,
    /// its identity, rates and intervals, and the session it has adopted.
    pub fn hello(&self) -> Hello {
        let mut faps = FapMask::empty();
        for channel in self.head.channels() {
            for term in channel.config().terms.as_slice() {
                faps.set(usize::from(term.fap), true);
            }
        }
        let playout = if self.playout.config().is_some() {
            capabilities::TIME_SYNC | capabilities::PLAYOUT
        } else {
            0
        };
        Hello {
            min_version: PROTOCOL_VERSION,
            max_version: PROTOCOL_VERSION,
            channel_count: u8::try_from(self.head.channel_count()).unwrap_or(u8::MAX),
            max_rate_hz: self.info.max_rate_hz,
            capabilities: self.info.capabilities
                | playout
                | capabilities::FAP_FRAMES
                | capabilities::CHANNEL_TARGETS
                | capabilities::TELEMETRY
                | capabilities::SIGNING
                | if self.requires_signing() {
                    capabilities::SIGNING_REQUIRED
                } else {
                    0
                },
            faps_supported: faps,
            session: self.session,
            identity: self.info.identity,
            links: self.info.links,
            heartbeat_interval_ms: self.info.heartbeat_interval_ms,
            telemetry_interval_ms: self.info.telemetry_interval_ms,
            playout_delay_ms: self.playout.delay_ms(),
        }
    }

    /// The next Telemetry page (`PROTOCOL.md` §5.8): mode, counters, and the positions of up
    /// to [`MAX_CHANNELS`] channels; successive calls walk through all channels in pages.
    pub fn telemetry(&mut self) -> Telemetry {
        let count = self.head.channel_count().min(usize::from(u8::MAX));
        let first = usize::from(self.page) * MAX_CHANNELS;
        let first = if first >= count { 0 } else { first };
        let mut positions = Vec::new();
        for p in self.head.positions().skip(first).take(MAX_CHANNELS) {
            // `take` bounds the count to the capacity, so `push` cannot fail.
            let _ = positions.push(p);
        }
        let next = first + MAX_CHANNELS;
        self.page = if next >= count {
            0
        } else {
            u8::try_from(next / MAX_CHANNELS).unwrap_or(0)
        };
        let status = self.head.status();
        let mut counters = status.counters;
        counters.link_dropped = self.link_dropped;
        counters.auth_rejected = self.auth_rejected;
        Telemetry {
            mode: status.mode.as_u8(),
            last_applied_seq: status.last_applied_seq,
            counters,
            channel_count: count as u8,
            first_channel: first as u8,
            positions,
        }
    }

    /// Wraps a body the device sends in a header: its head id, the next sequence number of
    /// the body's sequence space, its clock `now_us` (mod 2^32), `FROM_DEVICE` set.
    pub fn message(&mut self, body: Body, now_us: u64) -> Message {
        let ty = body.msg_type();
        let mut seq = 0;
        for (space, counter) in DEVICE_TYPES.iter().zip(self.tx_seq.iter_mut()) {
            if *space == ty {
                seq = *counter;
                *counter = counter.wrapping_add(1);
            }
        }
        Message::new(
            Header {
                head_id: self.info.head_id,
                seq,
                timestamp_us: now_us as u32,
                from_device: true,
            },
            body,
        )
    }

    /// Gives the head every held stream message due by `now_us` (each at its due time),
    /// advances the head to `now_us` and returns the next message the device is due to send
    /// on its own, if any: its Hello once at start-up (so a host learns of a restart), then
    /// Heartbeat, TimeSyncRequest and Telemetry at their intervals. Call until it returns
    /// `None`.
    pub fn poll(&mut self, now_us: u64) -> Option<Message> {
        self.playout.release(&mut self.head, now_us, None);
        let mode = self.head.tick(now_us);
        self.playout.note_trips(&self.head);
        let start = *self.started_us.get_or_insert(now_us);
        if !self.announced {
            self.announced = true;
            self.next_heartbeat_us = now_us;
            self.next_telemetry_us = now_us;
            self.last_sync_us = None;
            let hello = self.hello();
            return Some(self.message(Body::Hello(hello), now_us));
        }
        let hb = u64::from(self.info.heartbeat_interval_ms) * 1000;
        if hb > 0 && now_us >= self.next_heartbeat_us {
            self.next_heartbeat_us = now_us.saturating_add(hb);
            let uptime_ms = (now_us.saturating_sub(start) / 1000) as u32;
            let body = Body::Heartbeat(Heartbeat {
                state: mode.as_u8(),
                uptime_ms,
            });
            return Some(self.message(body, now_us));
        }
        let syncs = self.info.capabilities & capabilities::TIME_SYNC != 0 || self.playout.active();
        let taken = self
            .time_sync
            .counters()
            .samples
            .wrapping_sub(self.sync_base);
        let interval = if taken < TIME_SYNC_FAST_SAMPLES {
            TIME_SYNC_FAST_INTERVAL_US
        } else {
            TIME_SYNC_INTERVAL_US
        };
        let sync_due = self
            .last_sync_us
            .is_none_or(|last| now_us >= last.saturating_add(interval));
        if syncs && sync_due {
            self.last_sync_us = Some(now_us);
            let body = Body::TimeSyncRequest(self.time_sync.request(now_us));
            return Some(self.message(body, now_us));
        }
        let tm = u64::from(self.info.telemetry_interval_ms) * 1000;
        if tm > 0 && now_us >= self.next_telemetry_us {
            self.next_telemetry_us = now_us.saturating_add(tm);
            let body = Body::Telemetry(self.telemetry());
            return Some(self.message(body, now_us));
        }
        None
    }
}
