//! The `greta+stomp` sink: the stream's frames published to Greta's topic, one message per
//! Greta frame (25 fps), reconnecting to a lost broker.

use std::time::{Duration, Instant};

use super::{
    CONNECT_TIMEOUT, GRETA_FPS, GretaAddress, GretaFrame, SCHEME, encode_message, send_frame,
    unix_ms,
};
use crate::fap::masked::MaskedFill;
use crate::link::Backoff;
use crate::players::stomp::StompConnection;
use crate::sink::{
    Address, OutFrame, Sink, SinkBase, SinkError, SinkFactory, SinkFigures, SinkIo, StatsRecorder,
    StreamInfo,
};

/// The sink's parameters.
const KEYS: &[&str] = &["topic", "frame0", "masked"];
/// How often the figures are published.
const FIGURES_PERIOD: Duration = Duration::from_secs(1);

/// The sink's own figures (under `greta` in the JSON).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct GretaFigures {
    /// The broker (`HOST:PORT`) and its `server` header once connected.
    pub broker: String,
    /// The topic.
    pub topic: String,
    /// Whether the sink is connected now.
    pub connected: bool,
    /// Messages published (one Greta frame each).
    pub messages: u64,
    /// Stream frames folded into the next Greta frame (more than one within 40 ms).
    pub merged: u64,
    /// Frames dropped while the broker was unreachable.
    pub dropped_disconnected: u64,
    /// Connections re-established after a loss.
    pub reconnects: u64,
    /// Frames whose FAP 1/2 were left out (Greta reads them as one token each).
    pub high_level_dropped: u64,
    /// FAP values filled by the masked-FAP policy.
    pub masked_filled: u64,
    /// The last Greta frame number sent.
    pub last_frame_number: Option<i64>,
}

impl SinkFigures for GretaFigures {
    const KEY: &'static str = "greta";

    fn summary(&self) -> String {
        format!(
            "{} /topic/{}: {} messages{}, {} reconnects, {} dropped while away",
            self.broker,
            self.topic,
            self.messages,
            if self.connected {
                ""
            } else {
                " (disconnected)"
            },
            self.reconnects,
            self.dropped_disconnected
        )
    }
}

/// Publishes frames to Greta's topic.
pub struct GretaSink {
    address: GretaAddress,
    conn: Option<StompConnection>,
    stats: Option<StatsRecorder>,
    figures: GretaFigures,
    fill: MaskedFill,
    /// The Greta frame number last sent or dropped.
    last_tried: Option<i64>,
    backoff: Backoff,
    reconnect_at: Option<Instant>,
    publish_at: Instant,
    content_id: String,
    text: String,
}

impl std::fmt::Debug for GretaSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GretaSink")
            .field("address", &self.address.shown())
            .finish_non_exhaustive()
    }
}

impl GretaSink {
    /// A sink for `address` (not yet connected).
    pub fn new(address: GretaAddress) -> Self {
        GretaSink {
            figures: GretaFigures {
                broker: address.broker.clone(),
                topic: address.topic.clone(),
                ..GretaFigures::default()
            },
            fill: MaskedFill::new(address.masked),
            address,
            conn: None,
            stats: None,
            last_tried: None,
            backoff: Backoff::new(Duration::from_millis(200), Duration::from_secs(5)),
            reconnect_at: None,
            publish_at: Instant::now(),
            content_id: String::new(),
            text: String::with_capacity(512),
        }
    }

    async fn connect(&self) -> Result<StompConnection, crate::players::stomp::StompError> {
        StompConnection::connect(
            &self.address.broker,
            &self.address.host,
            &self.address.credentials,
            Duration::ZERO,
            CONNECT_TIMEOUT,
        )
        .await
    }

    fn lost(&mut self, stats: &StatsRecorder, error: String) {
        self.conn = None;
        self.figures.connected = false;
        stats.set_connected(false);
        stats.error(format!("{}: {error}", self.address.broker));
        self.reconnect_at = Some(Instant::now() + self.backoff.next_delay());
    }

    /// Publishes one Greta frame.
    async fn send(&mut self, frame: GretaFrame, stats: &StatsRecorder) {
        let Some(conn) = self.conn.as_mut() else {
            self.figures.dropped_disconnected += 1;
            stats.frame_dropped();
            return;
        };
        self.text.clear();
        self.figures.high_level_dropped +=
            encode_message(std::slice::from_ref(&frame), &mut self.text) as u64;
        let bytes = self.text.len();
        let now = unix_ms();
        let message = send_frame(
            &self.address.topic,
            std::mem::take(&mut self.text),
            &format!("{}{now}", self.content_id),
            now,
        );
        match conn.write(&message).await {
            Ok(()) => {
                self.figures.messages += 1;
                self.figures.last_frame_number = Some(frame.number);
                stats.frame_sent(true);
                stats.wrote(bytes);
            }
            Err(e) => {
                self.figures.dropped_disconnected += 1;
                stats.frame_dropped();
                self.lost(stats, e.to_string());
            }
        }
        self.text = String::from_utf8(message.body).unwrap_or_default();
    }
}

impl SinkIo for GretaSink {
    type Event = ();

    fn address(&self) -> &str {
        &self.address.text
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let conn = self.connect().await.map_err(|e| {
            SinkError::NotFound(format!(
                "{}: the broker's STOMP connector at {}: {e} (ActiveMQ serves STOMP only with a stomp:// transport connector)",
                self.address.shown(),
                self.address.broker
            ))
        })?;
        if let Some(s) = conn.server() {
            self.figures.broker = format!("{} ({s})", self.address.broker);
        }
        self.conn = Some(conn);
        self.figures.connected = true;
        self.content_id = format!(
            "{}-",
            if stream.name.is_empty() {
                "fapstream"
            } else {
                &stream.name
            }
        );
        stats.set_connected(true);
        stats.publish(&self.figures);
        self.stats = Some(stats.clone());
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        let Some(stats) = self.stats.clone() else {
            return;
        };
        let number =
            self.address.frame0 + (frame.timestamp_us as f64 * GRETA_FPS / 1e6).round() as i64;
        // The hold state of the policy follows every stream frame, merged or not.
        let values = self.fill.apply(&frame.values);
        self.figures.masked_filled = self.fill.filled();
        if self.figures.last_frame_number == Some(number) || self.last_tried == Some(number) {
            // Greta plays 25 frames a second: the first stream frame of each 40 ms goes at
            // once (no added latency), the later ones within it are folded away.
            self.figures.merged += 1;
            return;
        }
        self.last_tried = Some(number);
        self.send(GretaFrame { number, values }, &stats).await;
    }

    fn next_tick(&self) -> Option<Instant> {
        Some(match self.reconnect_at {
            Some(at) => at.min(self.publish_at),
            None => self.publish_at,
        })
    }

    async fn tick(&mut self, now: Instant) {
        let Some(stats) = self.stats.clone() else {
            return;
        };
        if self.reconnect_at.is_some_and(|at| now >= at) {
            self.reconnect_at = None;
            match self.connect().await {
                Ok(c) => {
                    self.conn = Some(c);
                    self.figures.connected = true;
                    self.figures.reconnects += 1;
                    self.backoff.reset();
                    stats.reconnected();
                    stats.set_connected(true);
                }
                Err(e) => self.lost(&stats, e.to_string()),
            }
        }
        if now >= self.publish_at {
            stats.publish(&self.figures);
            self.publish_at = now + FIGURES_PERIOD;
        }
    }

    async fn finish(&mut self) {
        let Some(stats) = self.stats.clone() else {
            return;
        };
        if let Some(conn) = self.conn.take() {
            // The receipt says the broker has every message sent before.
            if let Err(e) = conn.disconnect(CONNECT_TIMEOUT).await {
                stats.error(format!("{}: disconnecting: {e}", self.address.broker));
            }
        }
        self.figures.connected = false;
        stats.publish(&self.figures);
    }
}

/// The `greta+stomp` sink scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct GretaSinkFactory;

impl SinkFactory for GretaSinkFactory {
    fn scheme(&self) -> &'static str {
        SCHEME
    }

    fn usage(&self) -> &'static str {
        "greta+stomp://[USER:PASS@]HOST:61613[?topic=greta.FAP&frame0=N&masked=none|hold|zero|mirror|lip]: Greta's ActiveMQ topic over STOMP"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        let a = GretaAddress::parse(address, KEYS)?;
        Ok(SinkBase::boxed(GretaSink::new(a)))
    }
}
