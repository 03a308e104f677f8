//! The protocol session over one link (`PROTOCOL.md` §2, §5, §9): sequence numbers, the
//! Hello exchange at start and after every reconnect, key frames at an interval and after
//! every (re)connect or device restart, heartbeats, commands, and what the device says back.
//!
//! [`Session`] is plain state with no I/O: it builds the [`OutMessage`]s a link sends and
//! digests the [`Message`]s a link yields. [`super::ProtocolSink`] drives it.

use std::time::{Duration, Instant};

use super::address::SessionParams;
use super::wire::{
    Body, Command, FapFrame, FapMask, FapValues, Header, Heartbeat, Hello, Message, OutMessage,
    PROTOCOL_VERSION, ProtocolError, Telemetry, capabilities,
};
use crate::sink::{DeviceCommand, OutFrame, StreamInfo};

/// How often an unanswered Hello is repeated after a (re)connect, and how many times.
pub const HELLO_RETRY: Duration = Duration::from_secs(1);
/// Hello attempts per (re)connect (the first included).
pub const HELLO_ATTEMPTS: u32 = 3;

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
    /// A message a device must not send (a FapFrame, a Command, ...): counted as rejected.
    Unexpected(&'static str),
}

/// The host side of the protocol on one link.
#[derive(Clone, Debug)]
pub struct Session {
    params: SessionParams,
    rate_hz: u16,
    origin: Instant,
    seq: u16,
    key_interval: Duration,
    last_key: Option<Instant>,
    key_pending: bool,
    hello_attempts: u32,
    next_hello: Option<Instant>,
    device: Option<Hello>,
    incompatible: Option<String>,
    last_mask: FapMask,
    streaming: bool,
}

impl Session {
    /// A session with `params` for a stream at `stream.rate_hz`.
    pub fn new(params: SessionParams, stream: &StreamInfo) -> Self {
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
            seq: 0,
            key_interval: Duration::from_millis(u64::from(params.key_interval_ms)),
            last_key: None,
            key_pending: true,
            hello_attempts: 0,
            next_hello: None,
            device: None,
            incompatible: None,
            last_mask: FapMask::empty(),
            streaming: false,
        }
    }

    /// The session parameters.
    pub fn params(&self) -> SessionParams {
        self.params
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
    /// unlike [`DeviceCommand::Neutral`] it does not park the head).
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

    /// A device command.
    pub fn command(
        &mut self,
        command: DeviceCommand,
        now: Instant,
    ) -> Result<OutMessage, ProtocolError> {
        let c = match command {
            DeviceCommand::Neutral => Command::GoNeutral,
            DeviceCommand::EmergencyStop => Command::EmergencyStop,
            DeviceCommand::Resume => Command::Resume,
        };
        let stamp = self.stamp(now);
        self.encode(Body::Command(c), stamp)
    }

    /// Digests a message from the device.
    pub fn accept(&mut self, message: &Message) -> DeviceEvent {
        match &message.body {
            Body::Hello(h) => {
                // A reply to ours or the device's own after a restart: either way the next
                // frame is a key frame (§5.3: after every Hello).
                self.key_pending = true;
                self.next_hello = None;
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
                self.device = Some(*h);
                DeviceEvent::Hello(*h)
            }
            Body::Telemetry(t) => DeviceEvent::Telemetry(t.clone()),
            Body::Heartbeat(h) => DeviceEvent::Heartbeat(*h),
            Body::FapFrame(_) => DeviceEvent::Unexpected("FapFrame from the device"),
            Body::ChannelTargets(_) => DeviceEvent::Unexpected("ChannelTargets from the device"),
            Body::Command(_) => DeviceEvent::Unexpected("Command from the device"),
        }
    }

    fn stamp(&self, now: Instant) -> u32 {
        now.saturating_duration_since(self.origin).as_micros() as u32
    }

    /// Encodes one message with the next sequence number (used only when it encodes).
    fn encode(&mut self, body: Body, timestamp_us: u32) -> Result<OutMessage, ProtocolError> {
        let header = Header {
            head_id: self.params.head_id,
            seq: self.seq,
            timestamp_us,
            from_device: false,
        };
        let message = OutMessage::encode(&Message::new(header, body))?;
        self.seq = self.seq.wrapping_add(1);
        Ok(message)
    }
}
