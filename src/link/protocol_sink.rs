//! [`ProtocolSink`]: a [`Session`] over a [`Link`], run by a sink worker.
//!
//! The worker thread owns a current-thread tokio runtime and the link. A small bridge
//! thread blocks on the pipeline's crossbeam channel (and the handle's control channel,
//! control first) and hands each item to the runtime through a 2-slot tokio channel, so the
//! frame-drop policy stays where the pipeline put it (its bounded channel) and nothing waits
//! on the link except this worker.

use std::future::Future;
use std::thread;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, select_biased};
use tokio::sync::mpsc;
use tokio::time::sleep_until;

use super::address::SessionParams;
use super::backoff::Backoff;
use super::evidence;
use super::session::{COMMAND_ATTEMPTS, DeviceEvent, ReplyRejected, Session};
use super::wire::{AuthError, Body, Incoming, Message, OutMessage};
use super::{Link, LinkError, Sent};
use crate::sink::{OutFrame, Sink, SinkContext, SinkControl, SinkError, StatsRecorder, StreamInfo};

/// First and longest delay between attempts to reopen a lost link.
const RECONNECT_FIRST: Duration = Duration::from_millis(50);
const RECONNECT_MAX: Duration = Duration::from_secs(2);
/// Neutral key frames sent at shutdown (two, in case one is lost).
const NEUTRAL_FRAMES: usize = 2;
/// How long an emergency stop without a verified answer keeps being repeated after the
/// stream ends (it is repeated without a limit while the stream runs).
const STOP_DRAIN: Duration = Duration::from_secs(1);

/// A protocol link as a [`Sink`]: opens `L` on the worker thread, runs the [`Session`],
/// reopens the link with backoff when it is lost, records device replies, executes device
/// commands, and at shutdown sends neutral key frames, a last idle heartbeat and flushes.
pub struct ProtocolSink<L: Link> {
    address: String,
    config: L::Config,
    params: SessionParams,
    runtime: Option<tokio::runtime::Runtime>,
    link: Option<L>,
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
            runtime: None,
            link: None,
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

impl<L: Link + Send + 'static> Sink for ProtocolSink<L> {
    fn address(&self) -> &str {
        &self.address
    }

    fn supports_commands(&self) -> bool {
        true
    }

    fn open(&mut self, _stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(|e| SinkError::Io {
                context: format!("{}: starting the I/O runtime", self.address),
                source: e,
            })?;
        let link = runtime
            .block_on(L::open(&self.config))
            .map_err(link_to_sink_error)?;
        stats.set_connected(true);
        // A protocol link: its device's verdict is judged from here on (silent until it
        // answers).
        stats.update_device(|d| {
            d.link.get_or_insert_with(Default::default);
        });
        self.link = Some(link);
        self.runtime = Some(runtime);
        Ok(())
    }

    fn run(mut self: Box<Self>, ctx: SinkContext) {
        let Some(runtime) = self.runtime.take() else {
            ctx.stats.error("run without open");
            return;
        };
        let (tx, rx) = mpsc::channel::<Input>(2);
        let (stop_tx, stop_rx) = crossbeam_channel::bounded::<()>(0);
        let frames = ctx.frames.clone();
        let control = ctx.control.clone();
        let bridge = thread::Builder::new()
            .name("sink bridge".to_string())
            .spawn(move || bridge(frames, control, stop_rx, tx));
        let Ok(bridge) = bridge else {
            ctx.stats.error("could not start the bridge thread");
            return;
        };
        let mut worker = Worker::<L> {
            config: self.config.clone(),
            session: Session::new(self.params, &ctx.stream, L::LINKS),
            stats: ctx.stats.clone(),
            origin: ctx.stream.origin,
            link: self.link.take(),
            backoff: Backoff::new(RECONNECT_FIRST, RECONNECT_MAX),
            reconnect_at: None,
        };
        runtime.block_on(worker.drive(rx));
        drop(stop_tx);
        let _ = bridge.join();
    }
}

/// What the bridge hands the runtime.
#[allow(clippy::large_enum_variant)] // frames are the common case: no allocation per frame
enum Input {
    Frame(OutFrame),
    Control(SinkControl),
    /// The pipeline dropped its sender: the stream is over.
    End,
}

/// Forwards crossbeam input into the runtime; control before frames, except that frames
/// already queued when shutdown is requested are forwarded before it.
fn bridge(
    frames: Receiver<OutFrame>,
    control: Receiver<SinkControl>,
    stop: Receiver<()>,
    tx: mpsc::Sender<Input>,
) {
    loop {
        let input = select_biased! {
            recv(stop) -> _ => return,
            recv(control) -> c => match c {
                Ok(c) => Input::Control(c),
                Err(_) => Input::Control(SinkControl::Shutdown),
            },
            recv(frames) -> f => match f {
                Ok(f) => Input::Frame(f),
                Err(_) => Input::End,
            },
        };
        let last = matches!(input, Input::End | Input::Control(SinkControl::Shutdown));
        if last {
            while let Ok(f) = frames.try_recv() {
                if tx.blocking_send(Input::Frame(f)).is_err() {
                    return;
                }
            }
        }
        if tx.blocking_send(input).is_err() || last {
            return;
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
}

async fn recv_opt<L: Link>(link: &mut Option<L>) -> Result<Incoming, LinkError> {
    match link {
        Some(l) => l.recv().await,
        None => std::future::pending().await,
    }
}

async fn at(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => sleep_until(d).await,
        None => std::future::pending().await,
    }
}

impl<L: Link> Worker<L> {
    async fn drive(&mut self, mut rx: mpsc::Receiver<Input>) {
        let now = Instant::now();
        let hello = self.session.connected(now);
        self.transmit_result(hello).await;
        let hb = self.session.params().heartbeat_ms;
        let hb_period = Duration::from_millis(u64::from(hb));
        let mut heartbeat_at = (hb > 0).then(|| tokio::time::Instant::now() + hb_period);
        loop {
            let hello_at = self
                .session
                .hello_due()
                .filter(|_| self.link.is_some())
                .map(tokio::time::Instant::from_std);
            let hb_at = heartbeat_at.filter(|_| self.link.is_some());
            let reconnect_at = self.reconnect_at.filter(|_| self.link.is_none());
            let command_at = self
                .session
                .command_due()
                .filter(|_| self.link.is_some())
                .map(tokio::time::Instant::from_std);
            tokio::select! {
                biased;
                input = rx.recv() => match input {
                    None | Some(Input::End) | Some(Input::Control(SinkControl::Shutdown)) => break,
                    Some(Input::Control(SinkControl::Command(c))) => {
                        match self.session.command(c, Instant::now()) {
                            Ok(Some(m)) => self.transmit(&m).await,
                            Ok(None) => {}
                            Err(e) => self.stats.error(format!("command not encodable: {e}")),
                        }
                    }
                    Some(Input::Frame(f)) => self.frame(&f).await,
                },
                r = recv_opt(&mut self.link) => self.incoming(r).await,
                _ = at(hb_at) => {
                    let m = self.session.heartbeat(Instant::now(), false);
                    self.transmit_result(m).await;
                    let next = heartbeat_at.unwrap_or_else(tokio::time::Instant::now) + hb_period;
                    // After a stall, re-anchor instead of sending a burst of heartbeats.
                    heartbeat_at = Some(next.max(tokio::time::Instant::now()));
                }
                _ = at(hello_at) => {
                    let m = self.session.hello(Instant::now());
                    self.transmit_result(m).await;
                }
                _ = at(command_at) => self.retry_command().await,
                _ = at(reconnect_at) => self.reconnect().await,
            }
        }
        self.finish(hb > 0).await;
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
        self.stats.frame_in();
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
                _ = sleep_until(until) => break,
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

/// Flushing at shutdown waits at most a second.
async fn bounded(f: impl Future<Output = Result<(), LinkError>>) -> Result<(), LinkError> {
    match tokio::time::timeout(Duration::from_secs(1), f).await {
        Ok(r) => r,
        Err(_) => Ok(()),
    }
}
