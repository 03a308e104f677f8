//! [`ProtocolSink`]: a [`Session`] over a [`Link`], run by the sink base
//! ([`crate::sink::SinkBase`], which owns the worker thread, its current-thread tokio
//! runtime, the order of inputs and the shutdown drain).
//!
//! The sink's own input is what the device sends back ([`Link::recv`]); its tick is the
//! earliest of the heartbeat, the Hello and command retries, and reopening a lost link.

use std::future::Future;
use std::time::{Duration, Instant};

use tokio::time::Instant as TokioInstant;

use super::address::SessionParams;
use super::backoff::Backoff;
use super::evidence;
use super::session::{COMMAND_ATTEMPTS, DeviceEvent, ReplyRejected, Session};
use super::wire::{AuthError, BROADCAST_HEAD, Body, Incoming, Message, OutMessage};
use super::{DropReason, Link, LinkError, Sent};
use crate::sink::{HeadCommand, OutFrame, SinkError, SinkIo, StatsRecorder, StreamInfo};

/// First and longest delay between attempts to reopen a lost link.
const RECONNECT_FIRST: Duration = Duration::from_millis(50);
const RECONNECT_MAX: Duration = Duration::from_secs(2);
/// Neutral key frames sent at shutdown (two, in case one is lost).
const NEUTRAL_FRAMES: usize = 2;
/// How long an emergency stop without a verified answer keeps being repeated after the
/// stream ends (it is repeated without a limit while the stream runs).
const STOP_DRAIN: Duration = Duration::from_secs(1);

/// A protocol link as a [`SinkIo`]: opens `L` on the worker thread, runs the [`Session`],
/// reopens the link with backoff when it is lost, records device replies, executes device
/// commands, and at shutdown sends neutral key frames, a last idle heartbeat and flushes.
pub struct ProtocolSink<L: Link> {
    address: String,
    config: L::Config,
    params: SessionParams,
    worker: Option<Worker<L>>,
}

impl<L: Link> std::fmt::Debug for ProtocolSink<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ProtocolSink")
            .field("address", &self.address)
            .field("params", &self.params)
            .finish()
    }
}

impl<L: Link> ProtocolSink<L> {
    /// A sink for `address` that opens `L` with `config`.
    pub fn new(address: &str, config: L::Config, params: SessionParams) -> Self {
        ProtocolSink {
            address: address.to_string(),
            config,
            params,
            worker: None,
        }
    }
}

fn link_to_sink_error(e: LinkError) -> SinkError {
    match e {
        LinkError::NotFound(what) => SinkError::NotFound(what),
        LinkError::Lost { link, source } | LinkError::Io { link, source } => SinkError::Io {
            context: link,
            source,
        },
    }
}

impl<L: Link + Send + 'static> SinkIo for ProtocolSink<L> {
    type Event = Result<Incoming, LinkError>;

    fn address(&self) -> &str {
        &self.address
    }

    fn supports_commands(&self) -> bool {
        true
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let link = L::open(&self.config).await.map_err(link_to_sink_error)?;
        stats.set_connected(true);
        // A protocol link: its device's verdict is judged from here on (silent until it
        // answers).
        stats.update_device(|d| {
            d.link.get_or_insert_with(Default::default);
        });
        let mut worker = Worker::<L> {
            config: self.config.clone(),
            session: Session::new(self.params, stream, L::LINKS),
            stats: stats.clone(),
            origin: stream.origin,
            link: Some(link),
            backoff: Backoff::new(RECONNECT_FIRST, RECONNECT_MAX),
            reconnect_at: None,
            heartbeat_at: None,
        };
        worker.start().await;
        self.worker = Some(worker);
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        if let Some(w) = self.worker.as_mut() {
            w.frame(frame).await;
        }
    }

    async fn command(&mut self, command: HeadCommand) {
        if let Some(w) = self.worker.as_mut() {
            match w.session.command(command, Instant::now()) {
                Ok(Some(m)) => w.transmit(&m).await,
                Ok(None) => {}
                Err(e) => w.stats.error(format!("command not encodable: {e}")),
            }
        }
    }

    fn next_tick(&self) -> Option<Instant> {
        self.worker.as_ref().and_then(Worker::next_tick)
    }

    async fn tick(&mut self, now: Instant) {
        if let Some(w) = self.worker.as_mut() {
            w.tick(now).await;
        }
    }

    async fn wait(&mut self) -> Self::Event {
        match self.worker.as_mut() {
            Some(w) => recv_opt(&mut w.link).await,
            None => std::future::pending().await,
        }
    }

    async fn event(&mut self, event: Self::Event) {
        if let Some(w) = self.worker.as_mut() {
            w.incoming(event).await;
        }
    }

    async fn finish(&mut self) {
        if let Some(w) = self.worker.as_mut() {
            let heartbeats = w.session.params().heartbeat_ms > 0;
            w.finish(heartbeats).await;
        }
    }
}

struct Worker<L: Link> {
    config: L::Config,
    session: Session,
    stats: StatsRecorder,
    /// The stream's origin: a frame's intended time is `origin + timestamp_us`.
    origin: Instant,
    link: Option<L>,
    backoff: Backoff,
    reconnect_at: Option<tokio::time::Instant>,
    /// When the next heartbeat is due (`None`: heartbeats are off).
    heartbeat_at: Option<TokioInstant>,
}

async fn recv_opt<L: Link>(link: &mut Option<L>) -> Result<Incoming, LinkError> {
    match link {
        Some(l) => l.recv().await,
        None => std::future::pending().await,
    }
}

/// Sleeps until `deadline`, or forever without one.
async fn at(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

impl<L: Link> Worker<L> {
    /// Sends the first Hello and anchors the heartbeat (the link has just opened).
    async fn start(&mut self) {
        let params = self.session.params();
        if params.head_id == BROADCAST_HEAD
            && let Some(key) = params.signing
        {
            let device_known = key.device.is_some();
            self.stats
                .update_device(|d| evidence::keyed_broadcast(d, device_known));
        }
        let now = Instant::now();
        let hello = self.session.connected(now);
        self.transmit_result(hello).await;
        let hb = self.session.params().heartbeat_ms;
        self.heartbeat_at = (hb > 0).then(|| TokioInstant::now() + heartbeat_period(hb));
    }

    /// The earliest of the heartbeat, the Hello and command retries (while the link is
    /// open) and reopening (while it is lost).
    fn next_tick(&self) -> Option<Instant> {
        let open = self.link.is_some();
        let when_open = [
            self.heartbeat_at.map(TokioInstant::into_std),
            self.session.hello_due(),
            self.session.command_due(),
        ];
        let when_lost = self.reconnect_at.map(TokioInstant::into_std);
        if open {
            when_open.into_iter().flatten().min()
        } else {
            when_lost
        }
    }

    /// Does what is due at `now`: heartbeat, Hello, command retry, reopening, in that order;
    /// then the far end's latest figures.
    async fn tick(&mut self, now: Instant) {
        let due = |t: Option<Instant>| t.is_some_and(|t| t <= now);
        if self.link.is_some() && due(self.heartbeat_at.map(TokioInstant::into_std)) {
            let m = self.session.heartbeat(Instant::now(), false);
            self.transmit_result(m).await;
            let hb_period = heartbeat_period(self.session.params().heartbeat_ms);
            let next = self.heartbeat_at.unwrap_or_else(TokioInstant::now) + hb_period;
            // After a stall, re-anchor instead of sending a burst of heartbeats.
            self.heartbeat_at = Some(next.max(TokioInstant::now()));
        }
        if self.link.is_some() && due(self.session.hello_due()) {
            let m = self.session.hello(Instant::now());
            self.transmit_result(m).await;
        }
        if self.link.is_some() && due(self.session.command_due()) {
            self.retry_command().await;
        }
        if self.link.is_none() && due(self.reconnect_at.map(TokioInstant::into_std)) {
            self.reconnect().await;
        }
        self.publish_peer_figures();
    }

    /// Repeats the unanswered command (or sends the one that waited behind a stop).
    async fn retry_command(&mut self) {
        match self.session.command_retry(Instant::now()) {
            Ok(Some(m)) => self.transmit(&m).await,
            Ok(None) => {}
            Err(()) => {
                self.stats.update_device(|d| d.commands_unacknowledged += 1);
                self.stats.error(format!(
                    "the device did not acknowledge a command ({COMMAND_ATTEMPTS} attempts)"
                ));
            }
        }
    }

    async fn frame(&mut self, frame: &OutFrame) {
        if self.link.is_none() {
            self.stats.frame_dropped();
            self.session.frame_skipped();
            return;
        }
        match self.session.frame(frame, Instant::now()) {
            Ok(Some(m)) => {
                self.record_lag(frame);
                self.transmit(&m).await;
            }
            Ok(None) => {
                self.stats.frame_dropped();
            }
            Err(e) => {
                self.stats.frame_dropped();
                self.stats
                    .error(format!("frame {} not encodable: {e}", frame.tick));
            }
        }
    }

    /// How late `frame` leaves against its intended time, for a device with a playout
    /// delay (`PROTOCOL.md` §11.2): the frame carries its intended time (its tick's stream
    /// time), never the time it is sent, so the device shows it `delay` after that time.
    fn record_lag(&self, frame: &OutFrame) {
        let intended = self.origin + Duration::from_micros(frame.timestamp_us);
        let lag = Instant::now().saturating_duration_since(intended);
        let delay = self.session.device().map_or(0, |h| h.playout_delay_ms);
        self.stats
            .update_device(|d| evidence::frame_lag(d, lag, delay));
    }

    async fn transmit_result(&mut self, message: Result<OutMessage, super::wire::ProtocolError>) {
        match message {
            Ok(m) => self.transmit(&m).await,
            Err(e) => self.stats.error(format!("message not encodable: {e}")),
        }
    }

    async fn transmit(&mut self, message: &OutMessage) {
        let Some(link) = self.link.as_mut() else {
            if message.is_frame() {
                self.stats.frame_dropped();
            }
            return;
        };
        match link.send(message).await {
            Ok(Sent::Wire(n)) => {
                self.stats.wrote(n);
                if message.is_frame() {
                    self.stats.frame_sent(message.is_key_frame());
                }
            }
            Ok(Sent::Dropped(reason)) => {
                if message.is_frame() {
                    self.stats.frame_dropped();
                    self.session.frame_not_sent(message);
                }
                if reason.is_fault() {
                    self.stats.error(format!("{}: {reason}", link.describe()));
                }
                if reason == DropReason::NoPeer {
                    self.stats.update_device(evidence::no_peer);
                }
            }
            Err(e) => {
                if message.is_frame() {
                    self.stats.frame_dropped();
                    self.session.frame_not_sent(message);
                }
                self.failed(e);
            }
        }
    }

    /// Checks a received message's signature (`PROTOCOL.md` §10.2) and counts a rejection
    /// by reason; true if it may be acted on.
    fn authentic(&mut self, m: &Message, bytes: Option<&[u8]>) -> bool {
        let Err(why) = self.session.verify(bytes) else {
            return true;
        };
        // An unsigned "Unauthenticated" answer is the device telling a host without the
        // right key why it refuses: reported, not acted on (the command keeps repeating).
        let refusal = match &m.body {
            Body::CommandAck(ack)
                if ack.result == super::wire::AckResult::Unauthenticated
                    && why == ReplyRejected::Auth(AuthError::Unsigned) =>
            {
                self.stats
                    .update_device(|d| evidence::unverified_refusal(d, ack));
                Some(ack.code)
            }
            _ => None,
        };
        self.stats.update_device(|d| {
            d.rejected += 1;
            match why {
                ReplyRejected::Auth(AuthError::Unsigned) => d.auth.unsigned += 1,
                ReplyRejected::Auth(AuthError::UnknownKey(_)) => d.auth.unknown_key += 1,
                ReplyRejected::Auth(AuthError::Replayed) => d.auth.replayed += 1,
                ReplyRejected::Auth(AuthError::BadTag) => d.auth.bad_tag += 1,
                ReplyRejected::Auth(_) | ReplyRejected::Unverifiable => d.auth.unverifiable += 1,
            }
            if refusal.is_some() {
                d.unauthenticated_acks += 1;
            }
        });
        match refusal {
            Some(code) => self.stats.error(format!(
                "the device refused command {code} as Unauthenticated (check this link's keyfile)"
            )),
            None => self.stats.error(format!(
                "rejected a {:?} from the device: {why}",
                m.body.msg_type()
            )),
        }
        false
    }

    async fn incoming(&mut self, r: Result<Incoming, LinkError>) {
        let (m, bytes) = match r {
            Ok(Incoming::Message(m)) => (m, None),
            Ok(Incoming::Received(m, raw)) => (m, Some(raw)),
            Ok(other) => return self.incoming_other(Ok(other)),
            Err(e) => return self.incoming_other(Err(e)),
        };
        if !self.authentic(&m, bytes.as_ref().map(|b| b.as_bytes())) {
            return;
        }
        let event = self.session.accept(&m);
        let session = self.session.session_id();
        self.stats
            .update_device(|d| evidence::verified(d, &m, session));
        if let DeviceEvent::TimeSyncRequest { request, received } = &event {
            let reply = self
                .session
                .time_sync_reply(request, *received, Instant::now());
            self.transmit_result(reply).await;
        }
        let now = Instant::now();
        self.stats.update_device(|d| match event {
            DeviceEvent::Hello(h) => {
                d.messages += 1;
                let id = h.identity;
                d.identity = Some(format!(
                    "vendor {:04x} model {:04x} firmware {}.{}.{} id {:016x}",
                    id.vendor_id,
                    id.model_id,
                    id.firmware[0],
                    id.firmware[1],
                    id.firmware[2],
                    id.unique_id
                ));
                d.hello = Some(h);
                d.hello_at = Some(now);
            }
            DeviceEvent::CommandAck { ack, .. } => {
                d.messages += 1;
                d.last_ack = Some(ack);
            }
            DeviceEvent::Telemetry(t) => {
                d.messages += 1;
                d.telemetry = Some(t);
                d.telemetry_at = Some(now);
            }
            DeviceEvent::Heartbeat(h) => {
                d.messages += 1;
                d.heartbeat = Some((h.state, h.uptime_ms));
            }
            DeviceEvent::TimeSyncRequest { .. } => d.messages += 1,
            DeviceEvent::Unexpected(_) => d.rejected += 1,
        });
        if let Some(ack) = self.stats.device().and_then(|d| d.last_ack)
            && matches!(m.body, Body::CommandAck(_))
            && !ack.result.is_done()
        {
            if ack.result == super::wire::AckResult::Unauthenticated {
                self.stats.update_device(|d| d.unauthenticated_acks += 1);
            }
            self.stats.error(format!(
                "the device refused command {}: {:?}",
                ack.code, ack.result
            ));
        }
        if let Body::Hello(h) = &m.body
            && let Some(want) = self.session.params().signing.and_then(|k| k.device)
            && h.identity.unique_id != want
        {
            self.stats.error(format!(
                "the key file is for device {want:016x}, the device announces {:016x}",
                h.identity.unique_id
            ));
        }
        if let Some(why) = self.session.incompatible() {
            self.stats.error(why.to_string());
        }
    }

    /// What a link yields besides messages.
    fn incoming_other(&mut self, r: Result<Incoming, LinkError>) {
        match r {
            Ok(Incoming::Message(_) | Incoming::Received(..)) => {}
            Ok(Incoming::Rejected(e)) => {
                self.stats.update_device(|d| d.rejected += 1);
                self.stats
                    .error(format!("rejected a message from the device: {e}"));
            }
            Ok(Incoming::Notice(text)) => self.stats.error(text),
            Err(e) => self.failed(e),
        }
    }

    /// Records an error; a lost link is dropped and reopened with backoff.
    fn failed(&mut self, e: LinkError) {
        let lost = e.is_lost();
        if let LinkError::Io { source, .. } = &e
            && source.kind() == std::io::ErrorKind::ConnectionRefused
        {
            self.stats.update_device(evidence::port_unreachable);
        }
        self.stats.error(crate::error_text::chain(&e));
        if lost {
            self.link = None;
            self.stats.set_connected(false);
            self.backoff.reset();
            self.reconnect_at = Some(tokio::time::Instant::now() + self.backoff.next_delay());
        }
    }

    async fn reconnect(&mut self) {
        match L::open(&self.config).await {
            Ok(link) => {
                self.link = Some(link);
                self.stats.set_connected(true);
                self.stats.reconnected();
                self.backoff.reset();
                self.reconnect_at = None;
                let hello = self.session.connected(Instant::now());
                self.transmit_result(hello).await;
            }
            Err(e) => {
                // Keep the first error of a loss visible, but do not flood the counters:
                // each failed attempt is one error.
                self.stats.error(format!("reopening: {e}"));
                self.reconnect_at = Some(tokio::time::Instant::now() + self.backoff.next_delay());
            }
        }
    }

    async fn finish(&mut self, heartbeats: bool) {
        self.drain_stop().await;
        if self.link.is_none() {
            return;
        }
        for _ in 0..NEUTRAL_FRAMES {
            match self.session.neutral_frame(Instant::now()) {
                Ok(Some(m)) => self.transmit_control(&m).await,
                Ok(None) => break,
                Err(e) => self
                    .stats
                    .error(format!("neutral frame not encodable: {e}")),
            }
        }
        if heartbeats && let Ok(m) = self.session.heartbeat(Instant::now(), true) {
            self.transmit_control(&m).await;
        }
        if let Some(link) = self.link.as_mut()
            && let Err(e) = bounded(link.flush()).await
        {
            self.stats.error(crate::error_text::chain(&e));
        }
        self.publish_peer_figures();
    }

    /// The far end's own figures (a simulated head's), as this sink's.
    fn publish_peer_figures(&self) {
        if let Some(own) = self.link.as_ref().and_then(L::peer_figures) {
            self.stats.publish_own(own);
        }
    }

    /// At shutdown, an emergency stop still without a verified answer is repeated for
    /// [`STOP_DRAIN`] more (answers read meanwhile); if it still has none, that is counted
    /// and reported.
    async fn drain_stop(&mut self) {
        let until = tokio::time::Instant::now() + STOP_DRAIN;
        while self.session.stop_pending() && self.link.is_some() {
            let due = self
                .session
                .command_due()
                .map(tokio::time::Instant::from_std);
            tokio::select! {
                biased;
                r = recv_opt(&mut self.link) => self.incoming(r).await,
                _ = at(due) => self.retry_command().await,
                _ = tokio::time::sleep_until(until) => break,
            }
        }
        if self.session.stop_pending() {
            self.stats.update_device(|d| d.commands_unacknowledged += 1);
            self.stats
                .error("the emergency stop had no verified answer when the stream ended");
        }
    }

    /// Sends a message that is not one of the pipeline's frames (neutral frames at
    /// shutdown are counted as messages, not as frames sent).
    async fn transmit_control(&mut self, message: &OutMessage) {
        let Some(link) = self.link.as_mut() else {
            return;
        };
        match link.send(message).await {
            Ok(Sent::Wire(n)) => self.stats.wrote(n),
            Ok(Sent::Dropped(_)) => {}
            Err(e) => self.failed(e),
        }
    }
}

/// The heartbeat period of `hb_ms` (non-zero).
fn heartbeat_period(hb_ms: u32) -> Duration {
    Duration::from_millis(u64::from(hb_ms))
}

/// Flushing at shutdown waits at most a second.
async fn bounded(f: impl Future<Output = Result<(), LinkError>>) -> Result<(), LinkError> {
    match tokio::time::timeout(Duration::from_secs(1), f).await {
        Ok(r) => r,
        Err(_) => Ok(()),
    }
}
