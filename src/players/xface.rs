//! `xface://HOST:50011`: near-live playback on the Xface player over its TCP task protocol
//! ([`super::xface_task`]).
//!
//! Xface has no per-frame message: `UPLOAD_FAP` replaces the whole animation with the
//! `.fap` text it carries and `RESUME_PLAYBACK` plays it from the start. So the sink batches
//! frames into short **windows**: when a window is full it uploads it (a `.fap` written by
//! [`crate::fap::text::write_fap`] with the `xface` profile), waits for the player's
//! `queued` (or later) notification, sends `RESUME_PLAYBACK`, waits for that one too, and
//! only then uploads the next window (the player may reorder queued tasks, so a client
//! waits for "queued" before the next task and never depends on "finished").
//!
//! **Window length.** The upload-plus-resume round trip `rtt` (from writing the upload to
//! the resume's acknowledgement, a moving average of what the player answered) sets it:
//! `window = clamp(2 × rtt, min_window_ms, max_window_ms)`, in whole frames. Twice the round
//! trip keeps uploads from queueing up in the player. **Latency cost**: a frame waits up to
//! one window to be batched, then one round trip, and every frame of a window is shown that
//! long after it was made: about `window + rtt`, so at least 3 × rtt, and at least
//! `min_window_ms` (200 ms by default) plus the round trip. The figures (`xface`) show the
//! window, the round trip and that latency as measured.
//!
//! **Faults.** A notification with status 7 (error) or 4 (discarded) is counted as a
//! player error (the window is lost); no answer within `timeout_ms` counts as unanswered and
//! the next window goes; a closed connection is reconnected with exponential back-off
//! (200 ms doubling to 5 s), the frames meanwhile kept to the newest window (older ones
//! counted as dropped at the sender). The first connection is made at open: a player that is
//! not there is the sink's error.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `min_window_ms` | shortest window (10..=10000) | 200 |
//! | `max_window_ms` | longest window (≥ min) | 2000 |
//! | `timeout_ms` | an unanswered task is given up after (100..=60000) | 2000 |

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use fapstream_protocol::FapValues;
use serde::Serialize;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use super::xface_task::{Notify, Task, split_messages};
use super::{resolve, tcp_connect};
use crate::fap::text::{FapFile, Profile, WriteOptions, write_fap};
use crate::link::Backoff;
use crate::sink::{
    Address, OutFrame, Sink, SinkBase, SinkError, SinkFactory, SinkFigures, SinkIo, StatsRecorder,
    StreamInfo,
};

/// Xface's default server port (`xfaceplayer.ini`).
pub const XFACE_PORT: u16 = 50011;

/// The `xface` scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct XfaceFactory;

impl SinkFactory for XfaceFactory {
    fn scheme(&self) -> &'static str {
        "xface"
    }

    fn usage(&self) -> &'static str {
        "xface://HOST[:50011][?min_window_ms=200&max_window_ms=2000&timeout_ms=2000]: the Xface player, windows uploaded with UPLOAD_FAP"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_no_credentials()?;
        address.expect_keys(&["min_window_ms", "max_window_ms", "timeout_ms"])?;
        let target = resolve(address, XFACE_PORT)?;
        let ms = |key: &str, default: u64, lo: u64, hi: u64| -> Result<u64, SinkError> {
            let v = address.param::<u64>(key)?.unwrap_or(default);
            if !(lo..=hi).contains(&v) {
                return Err(address
                    .bad_value(key, &v.to_string(), &format!("expected {lo}..={hi} ms"))
                    .into());
            }
            Ok(v)
        };
        let min = ms("min_window_ms", 200, 10, 10_000)?;
        let max = ms("max_window_ms", 2000.max(min), min, 60_000)?;
        let config = XfaceConfig {
            min_window: Duration::from_millis(min),
            max_window: Duration::from_millis(max),
            timeout: Duration::from_millis(ms("timeout_ms", 2000, 100, 60_000)?),
        };
        Ok(SinkBase::boxed(XfaceSink::new(
            address.as_str(),
            target,
            config,
        )))
    }
}

/// The sink's settings (see the module table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct XfaceConfig {
    /// Shortest window.
    pub min_window: Duration,
    /// Longest window.
    pub max_window: Duration,
    /// An unanswered task is given up after this.
    pub timeout: Duration,
}

/// The Xface sink's own figures (key `xface`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct XfaceFigures {
    /// The client id the player gave (CONNECTION_OK).
    pub owner_id: u64,
    /// Windows uploaded.
    pub uploads: u64,
    /// Windows whose upload and resume were both acknowledged.
    pub played: u64,
    /// Notifications with status error (7) or discarded (4).
    pub player_errors: u64,
    /// Tasks given up after `timeout_ms` without an answer.
    pub unanswered: u64,
    /// Connections lost.
    pub disconnects: u64,
    /// Frames per window now.
    pub window_frames: usize,
    /// The window now, ms.
    pub window_ms: f64,
    /// The last upload-plus-resume round trip, ms.
    pub rtt_ms_last: f64,
    /// Its moving average (what sets the window), ms.
    pub rtt_ms_mean: f64,
    /// The longest round trip seen, ms.
    pub rtt_ms_max: f64,
    /// The latency this costs a frame: window plus mean round trip, ms.
    pub latency_ms: f64,
}

impl SinkFigures for XfaceFigures {
    const KEY: &'static str = "xface";

    fn summary(&self) -> String {
        format!(
            "{} windows of {} frames ({:.0} ms), rtt {:.1} ms, latency ~{:.0} ms, {} player errors, {} unanswered",
            self.played,
            self.window_frames,
            self.window_ms,
            self.rtt_ms_mean,
            self.latency_ms,
            self.player_errors,
            self.unanswered
        )
    }

    /// A run in which the player refused a window, left a task unanswered or dropped the
    /// connection fails (the windows meanwhile were lost).
    fn failure(&self) -> Option<String> {
        (self.player_errors + self.unanswered + self.disconnects > 0).then(|| {
            format!(
                "the Xface player answered {} task(s) with an error, left {} unanswered and dropped the connection {} time(s)",
                self.player_errors, self.unanswered, self.disconnects
            )
        })
    }
}

/// An open connection to the player.
struct Conn {
    stream: TcpStream,
    owner_id: u64,
    rbuf: Vec<u8>,
}

/// The window being uploaded: its tasks and when the upload was written.
#[derive(Clone, Copy, Debug)]
struct InFlight {
    upload: u64,
    resume: Option<u64>,
    since: Instant,
    sent_at: Instant,
}

/// What [`SinkIo::wait`] saw.
#[derive(Debug)]
pub enum XfaceEvent {
    /// Bytes from the player (into the sink's buffer).
    Data(usize),
    /// The connection closed or failed.
    Closed(Option<std::io::Error>),
}

/// The Xface sink (see the module documentation).
pub struct XfaceSink {
    address: String,
    target: SocketAddr,
    config: XfaceConfig,
    name: String,
    fps: f64,
    stats: Option<StatsRecorder>,
    conn: Option<Conn>,
    tmp: Box<[u8; 4096]>,
    next_task: u64,
    window: Vec<FapValues>,
    in_flight: Option<InFlight>,
    rtt_mean: Option<f64>,
    reconnect_at: Option<Instant>,
    backoff: Backoff,
    figures: XfaceFigures,
}

impl std::fmt::Debug for XfaceSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("XfaceSink")
            .field("address", &self.address)
            .field("target", &self.target)
            .finish_non_exhaustive()
    }
}

impl XfaceSink {
    /// A sink for the player at `target`, not yet connected.
    pub fn new(address: &str, target: SocketAddr, config: XfaceConfig) -> Self {
        XfaceSink {
            address: address.to_string(),
            target,
            config,
            name: "fapstream".into(),
            fps: 25.0,
            stats: None,
            conn: None,
            tmp: Box::new([0; 4096]),
            next_task: 0,
            window: Vec::new(),
            in_flight: None,
            rtt_mean: None,
            reconnect_at: None,
            backoff: Backoff::new(Duration::from_millis(200), Duration::from_secs(5)),
            figures: XfaceFigures::default(),
        }
    }

    fn stats(&self) -> &StatsRecorder {
        self.stats.as_ref().expect("opened")
    }

    /// Frames per window for the current round-trip estimate.
    fn window_frames(&self) -> usize {
        let rtt = self.rtt_mean.unwrap_or(0.0);
        let ms = (2.0 * rtt).clamp(
            self.config.min_window.as_secs_f64() * 1e3,
            self.config.max_window.as_secs_f64() * 1e3,
        );
        ((ms * self.fps / 1e3).ceil() as usize).max(1)
    }

    fn refresh_figures(&mut self) {
        let n = self.window_frames();
        self.figures.window_frames = n;
        self.figures.window_ms = n as f64 * 1e3 / self.fps;
        self.figures.rtt_ms_mean = self.rtt_mean.unwrap_or(0.0);
        self.figures.latency_ms = self.figures.window_ms + self.figures.rtt_ms_mean;
        if let Some(s) = &self.stats {
            s.publish(&self.figures);
        }
    }

    /// Connects and reads CONNECTION_OK (its ownerId is the client id).
    async fn connect(&mut self) -> Result<(), String> {
        let timeout = self.config.timeout;
        let mut stream = tcp_connect(self.target, timeout).await?;
        let mut rbuf = Vec::new();
        let greeting = tokio::time::timeout(timeout, async {
            loop {
                if let Some(m) = split_messages(&mut rbuf).into_iter().next() {
                    return Ok(m);
                }
                let n = stream
                    .read(&mut self.tmp[..])
                    .await
                    .map_err(|e| e.to_string())?;
                if n == 0 {
                    return Err("closed before CONNECTION_OK".to_string());
                }
                rbuf.extend_from_slice(&self.tmp[..n]);
            }
        })
        .await
        .map_err(|_| format!("no CONNECTION_OK within {timeout:?}"))??;
        let note = Notify::parse(&greeting).map_err(|e| format!("greeting: {e}"))?;
        if note.name != "CONNECTION_OK" {
            return Err(format!("greeting is {:?}, not CONNECTION_OK", note.name));
        }
        self.figures.owner_id = note.owner_id;
        self.conn = Some(Conn {
            stream,
            owner_id: note.owner_id,
            rbuf,
        });
        self.stats().set_connected(true);
        Ok(())
    }

    fn lost(&mut self, why: String) {
        if self.conn.take().is_some() {
            self.figures.disconnects += 1;
        }
        self.in_flight = None;
        let stats = self.stats().clone();
        stats.set_connected(false);
        stats.error(format!("{}: {why}", self.address));
        self.reconnect_at = Some(Instant::now() + self.backoff.next_delay());
        self.refresh_figures();
    }

    async fn send(&mut self, name: &'static str, params: Vec<String>) -> Option<u64> {
        let conn = self.conn.as_mut()?;
        self.next_task += 1;
        let task = Task {
            name,
            owner_id: conn.owner_id,
            task_id: self.next_task,
            params,
        };
        let bytes = task.to_wire();
        match conn.stream.write_all(&bytes).await {
            Ok(()) => {
                self.stats().wrote(bytes.len());
                Some(task.task_id)
            }
            Err(e) => {
                self.lost(format!("writing {task}: {e}"));
                None
            }
        }
    }

    /// Uploads the window if it is full and nothing is in flight.
    async fn maybe_upload(&mut self, force: bool) {
        let due = self.window.len() >= self.window_frames() || (force && !self.window.is_empty());
        if !due || self.in_flight.is_some() || self.conn.is_none() {
            return;
        }
        let frames = std::mem::take(&mut self.window);
        let file = FapFile::from_values(&self.name, self.fps, frames.iter().copied());
        let opts = WriteOptions {
            profile: Profile::Xface,
            ..WriteOptions::default()
        };
        let (text, _) = write_fap(&file, &opts);
        let text = String::from_utf8_lossy(&text).into_owned();
        let since = Instant::now();
        if let Some(id) = self.send("UPLOAD_FAP", vec![text]).await {
            for _ in &frames {
                self.stats().frame_sent(false);
            }
            self.figures.uploads += 1;
            self.in_flight = Some(InFlight {
                upload: id,
                resume: None,
                since,
                sent_at: Instant::now(),
            });
        } else {
            for _ in &frames {
                self.stats().frame_dropped();
            }
        }
    }

    async fn on_notify(&mut self, note: Notify) {
        let Some(f) = self.in_flight else {
            return;
        };
        let ours = note.task_id == f.upload || Some(note.task_id) == f.resume;
        if !ours {
            return;
        }
        if !note.status.accepted() {
            self.figures.player_errors += 1;
            self.stats().error(format!(
                "{}: the player answered {} #{} with status {} ({:?})",
                self.address,
                note.name,
                note.task_id,
                note.status.code(),
                note.status
            ));
            self.in_flight = None;
            return;
        }
        if note.task_id == f.upload && f.resume.is_none() {
            let resume = self.send("RESUME_PLAYBACK", Vec::new()).await;
            if let Some(inf) = self.in_flight.as_mut() {
                inf.resume = resume;
                inf.sent_at = Instant::now();
            }
        } else if Some(note.task_id) == f.resume {
            let rtt = f.since.elapsed().as_secs_f64() * 1e3;
            self.rtt_mean = Some(match self.rtt_mean {
                None => rtt,
                Some(m) => 0.75 * m + 0.25 * rtt,
            });
            self.figures.rtt_ms_last = rtt;
            self.figures.rtt_ms_max = self.figures.rtt_ms_max.max(rtt);
            self.figures.played += 1;
            self.in_flight = None;
            self.backoff.reset();
            self.refresh_figures();
            self.maybe_upload(false).await;
        }
    }

    /// Keeps at most one window of frames while they cannot go (newest kept).
    fn trim_backlog(&mut self) {
        let keep = self.window_frames();
        let excess = self.window.len().saturating_sub(2 * keep);
        if excess > 0 {
            self.window.drain(..excess);
            for _ in 0..excess {
                self.stats().frame_dropped();
            }
        }
    }
}

impl SinkIo for XfaceSink {
    type Event = XfaceEvent;

    fn address(&self) -> &str {
        &self.address
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        self.stats = Some(stats.clone());
        self.name = stream.name.clone();
        self.fps = if stream.rate_hz > 0.0 {
            stream.rate_hz
        } else {
            25.0
        };
        self.connect().await.map_err(|e| SinkError::Io {
            context: format!("{}: connecting to the Xface player: {e}", self.address),
            source: std::io::Error::other(e),
        })?;
        self.refresh_figures();
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        self.window.push(frame.values);
        self.trim_backlog();
        self.maybe_upload(false).await;
    }

    fn next_tick(&self) -> Option<Instant> {
        let give_up = self.in_flight.map(|f| f.sent_at + self.config.timeout);
        match (self.reconnect_at, give_up) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    async fn tick(&mut self, now: Instant) {
        if let Some(f) = self.in_flight
            && now >= f.sent_at + self.config.timeout
        {
            self.figures.unanswered += 1;
            self.stats().error(format!(
                "{}: no answer to task #{} within {:?}",
                self.address,
                f.resume.unwrap_or(f.upload),
                self.config.timeout
            ));
            self.in_flight = None;
            self.refresh_figures();
            self.maybe_upload(false).await;
        }
        if let Some(at) = self.reconnect_at
            && now >= at
        {
            self.reconnect_at = None;
            match self.connect().await {
                Ok(()) => {
                    self.stats().reconnected();
                    self.maybe_upload(false).await;
                }
                Err(e) => self.lost(format!("reconnecting: {e}")),
            }
        }
    }

    async fn wait(&mut self) -> XfaceEvent {
        let XfaceSink { conn, tmp, .. } = self;
        match conn {
            Some(c) => match c.stream.read(&mut tmp[..]).await {
                Ok(0) => XfaceEvent::Closed(None),
                Ok(n) => XfaceEvent::Data(n),
                Err(e) => XfaceEvent::Closed(Some(e)),
            },
            None => std::future::pending().await,
        }
    }

    async fn event(&mut self, event: XfaceEvent) {
        match event {
            XfaceEvent::Closed(e) => {
                let why = e.map_or("the player closed the connection".to_string(), |e| {
                    e.to_string()
                });
                self.lost(why);
            }
            XfaceEvent::Data(n) => {
                let Some(conn) = self.conn.as_mut() else {
                    return;
                };
                conn.rbuf.extend_from_slice(&self.tmp[..n]);
                let messages = split_messages(&mut conn.rbuf);
                for m in messages {
                    match Notify::parse(&m) {
                        Ok(note) => self.on_notify(note).await,
                        Err(e) => self.stats().error(format!("{}: {e}", self.address)),
                    }
                }
            }
        }
    }

    async fn finish(&mut self) {
        // The last partial window goes too, and its answers are awaited (bounded).
        let deadline = Instant::now() + self.config.timeout;
        while (!self.window.is_empty() || self.in_flight.is_some())
            && self.conn.is_some()
            && Instant::now() < deadline
        {
            self.maybe_upload(true).await;
            let left = deadline.saturating_duration_since(Instant::now());
            match tokio::time::timeout(left, self.wait()).await {
                Ok(ev) => self.event(ev).await,
                Err(_) => break,
            }
        }
        for _ in 0..self.window.len() {
            self.stats().frame_dropped();
        }
        self.window.clear();
        if let Some(mut c) = self.conn.take() {
            let _ = c.stream.shutdown().await;
        }
        self.stats().set_connected(false);
        self.refresh_figures();
    }
}
