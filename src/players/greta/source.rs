//! The `greta+stomp` source: Greta's frames taken from its topic and played out at the time
//! their frame numbers say, so `fapstream relay --from greta+stomp://...` moves them to any
//! link.
//!
//! Greta publishes a whole utterance's frames in one message, ahead of time, or frame by
//! frame; each frame's number is its time on Greta's clock (40 ms a frame). The source maps
//! that clock to its own from the arrivals (the smallest `arrival - number × 40 ms` seen:
//! the fastest transit, as the jitter buffer does), measures the messages' inter-arrival
//! jitter ([`JitterEstimate`]) and releases each frame at its time plus a delay of
//! [`crate::source::JITTER_MULTIPLE`] times that jitter (plus `delay_ms=`), folding
//! masked-off FAPs into the held state as Greta's own player does. A frame behind the last
//! one released is dropped and counted (`stale`); a frame number seen twice is blended, as
//! Greta's frame list does. A lost broker (closed connection, three missed heart-beats) is
//! reconnected with a back-off, counted in `io_errors`; the face holds meanwhile.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::Duration;

use fapstream_protocol::FapValues;
use fapstream_protocol::playout::PlayoutCounters;

use super::{CONNECT_TIMEOUT, GRETA_FPS, GretaAddress, SCHEME, decode_message};
use crate::engine::now_ns;
use crate::link::Backoff;
use crate::players::stomp::{StompConnection, StompError};
use crate::sink::Address;
use crate::source::SourceCounters;
use crate::source::{HandoverWriter, JitterEstimate, handover};
use crate::source::{Opened, Source, SourceError, SourceFactory, SourceHandle};

/// The source's parameters.
const KEYS: &[&str] = &["topic", "delay_ms", "heartbeat_ms"];
/// Frames held at most (ten minutes of Greta frames); beyond it the latest are dropped.
const MAX_HELD: usize = 25 * 600;
/// The longest the I/O loop waits before looking at its timers.
const POLL: Duration = Duration::from_millis(5);
/// Most delay sized from the jitter, µs.
const MAX_SIZED_DELAY_US: u32 = 1_000_000;
/// Greta's frame period, µs.
const FRAME_US: i64 = (1e6 / GRETA_FPS) as i64;

/// Adds one to `counter`.
fn bump(counter: &std::sync::atomic::AtomicU64) {
    counter.fetch_add(1, Relaxed);
}

/// The `greta+stomp` source scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct GretaSourceFactory;

impl SourceFactory for GretaSourceFactory {
    fn scheme(&self) -> &'static str {
        SCHEME
    }

    fn usage(&self) -> &'static str {
        "greta+stomp://[USER:PASS@]HOST:61613[?topic=greta.FAP&delay_ms=0&heartbeat_ms=5000]: Greta's frames from its ActiveMQ topic"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        Ok(Box::new(GretaSource {
            address: GretaAddress::parse(address, KEYS)?,
        }))
    }
}

/// Greta's topic as a source, not yet subscribed.
#[derive(Debug)]
pub struct GretaSource {
    address: GretaAddress,
}

fn io_error(address: &str, e: impl std::fmt::Display) -> SourceError {
    SourceError::Io {
        address: address.to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

impl Source for GretaSource {
    fn address(&self) -> &str {
        &self.address.text
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let shown = self.address.shown();
        let counters = Arc::new(SourceCounters::default());
        counters.running.store(true, Relaxed);
        let (writer, feed) = handover(counters.clone());
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let worker = Worker {
            address: self.address,
            counters: counters.clone(),
            stop: stop.clone(),
            writer,
            schedule: Schedule::default(),
            state: FapValues::default(),
        };
        let thread = std::thread::Builder::new()
            .name("greta-source".to_string())
            .spawn(move || worker.run(ready_tx))
            .map_err(|source| SourceError::Thread {
                address: shown.clone(),
                source,
            })?;
        let first = ready_rx
            .recv_timeout(CONNECT_TIMEOUT * 3)
            .unwrap_or_else(|_| Err("no answer from the source's thread".to_string()));
        let handle = SourceHandle::new(&shown, counters, stop, Some(thread));
        if let Err(e) = first {
            drop(handle.stop());
            return Err(io_error(&shown, e));
        }
        Ok(Opened {
            feed: Box::new(feed),
            handle,
            rate_hz: Some(GRETA_FPS),
        })
    }
}

/// Frames waiting for their time.
#[derive(Debug, Default)]
struct Schedule {
    held: BTreeMap<i64, FapValues>,
    /// The smallest `arrival - number × 40 ms` seen, µs.
    offset_us: Option<i64>,
    jitter: JitterEstimate,
    last_released: Option<i64>,
    counts: PlayoutCounters,
}

impl Schedule {
    fn delay_us(&self, extra_us: u64) -> i64 {
        i64::from(self.jitter.delay_us(0, MAX_SIZED_DELAY_US)) + extra_us as i64
    }

    /// Takes a message's frames arriving at `now_us`; returns how many were stale.
    fn take(&mut self, frames: &[super::GretaFrame], now_us: u64) -> u64 {
        let Some(first) = frames.first() else {
            return 0;
        };
        let sample = now_us as i64 - first.number * FRAME_US;
        self.jitter.sample((first.number * FRAME_US) as u32, now_us);
        self.offset_us = Some(match self.offset_us {
            // Greta's clock jumped back (it restarted): start over.
            Some(o) if sample > o + 1_000_000 => {
                self.last_released = None;
                self.counts.cleared += self.held.len() as u32;
                self.held.clear();
                sample
            }
            Some(o) => o.min(sample),
            None => sample,
        });
        let mut stale = 0;
        for f in frames {
            if self.last_released.is_some_and(|l| f.number <= l) {
                stale += 1;
                self.counts.stale_dropped += 1;
                continue;
            }
            if let Some(held) = self.held.get_mut(&f.number) {
                held.hold(&f.values);
                self.counts.duplicates_dropped += 1;
            } else if self.held.len() < MAX_HELD {
                self.held.insert(f.number, f.values);
                self.counts.queued += 1;
            } else {
                self.counts.overflow_forced += 1;
            }
        }
        stale
    }

    /// The next frame due by `now_us`.
    fn pop_due(&mut self, now_us: u64, extra_us: u64) -> Option<FapValues> {
        let offset = self.offset_us?;
        let (&number, _) = self.held.first_key_value()?;
        if number * FRAME_US + offset + self.delay_us(extra_us) > now_us as i64 {
            return None;
        }
        self.last_released = Some(number);
        self.counts.released += 1;
        self.held.remove(&number)
    }
}

/// The source's I/O thread.
struct Worker {
    address: GretaAddress,
    counters: Arc<SourceCounters>,
    stop: Arc<AtomicBool>,
    writer: HandoverWriter,
    schedule: Schedule,
    state: FapValues,
}

enum Ended {
    Stopped,
    Lost(StompError),
}

impl Worker {
    fn run(mut self, ready: std::sync::mpsc::SyncSender<Result<(), String>>) {
        let runtime = match tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
        {
            Ok(r) => r,
            Err(e) => {
                let _ = ready.send(Err(format!("starting the I/O runtime: {e}")));
                return;
            }
        };
        runtime.block_on(async {
            let mut ready = Some(ready);
            let mut backoff = Backoff::new(Duration::from_millis(200), Duration::from_secs(5));
            while !self.stop.load(Relaxed) {
                match self.subscribe().await {
                    Ok(conn) => {
                        if let Some(r) = ready.take() {
                            let _ = r.send(Ok(()));
                        }
                        backoff.reset();
                        match self.receive(conn).await {
                            Ended::Stopped => break,
                            Ended::Lost(e) => self.counters.io_error(format!(
                                "{}: connection lost: {e}; reconnecting",
                                self.address.broker
                            )),
                        }
                    }
                    Err(e) => {
                        let text = format!(
                            "{}: {e} (ActiveMQ serves STOMP only with a stomp:// transport connector)",
                            self.address.broker
                        );
                        if let Some(r) = ready.take() {
                            let _ = r.send(Err(text));
                            return;
                        }
                        self.counters.io_error(text);
                        let wait = backoff.next_delay();
                        self.idle(wait).await;
                    }
                }
            }
        });
        self.counters.running.store(false, Relaxed);
    }

    async fn subscribe(&self) -> Result<StompConnection, StompError> {
        let a = &self.address;
        let mut c = StompConnection::connect(
            &a.broker,
            &a.host,
            &a.credentials,
            a.heartbeat,
            CONNECT_TIMEOUT,
        )
        .await?;
        c.subscribe("0", &a.destination(), CONNECT_TIMEOUT).await?;
        self.counters.set_sender(format!(
            "{} {} at {}",
            a.destination(),
            c.server().unwrap_or("STOMP broker"),
            a.broker
        ));
        Ok(c)
    }

    /// Releases due frames while waiting `wait` (the face holds while the broker is away).
    async fn idle(&mut self, wait: Duration) {
        let end = tokio::time::Instant::now() + wait;
        while tokio::time::Instant::now() < end && !self.stop.load(Relaxed) {
            self.release();
            tokio::time::sleep(POLL).await;
        }
    }

    fn now_us() -> u64 {
        now_ns() / 1000
    }

    fn release(&mut self) {
        let now = Self::now_us();
        while let Some(v) = self.schedule.pop_due(now, self.address.delay_us) {
            self.state.hold(&v);
            self.writer.publish(&self.state);
        }
        let delay_ms = self.schedule.delay_us(self.address.delay_us) as u64 / 1000;
        self.counters
            .store_jitter(delay_ms, &self.schedule.counts, self.schedule.held.len());
    }

    async fn receive(&mut self, mut conn: StompConnection) -> Ended {
        let silence = (!self.address.heartbeat.is_zero()).then(|| self.address.heartbeat * 3);
        let mut last_heard = tokio::time::Instant::now();
        loop {
            if self.stop.load(Relaxed) {
                let _ = conn.disconnect(Duration::from_millis(500)).await;
                return Ended::Stopped;
            }
            self.release();
            match tokio::time::timeout(POLL, conn.recv()).await {
                Err(_) => {
                    if silence.is_some_and(|s| last_heard.elapsed() > s) {
                        return Ended::Lost(StompError::Timeout("heart-beat"));
                    }
                }
                Ok(Err(e)) => return Ended::Lost(e),
                Ok(Ok(frame)) => {
                    last_heard = tokio::time::Instant::now();
                    match frame.command.as_str() {
                        "MESSAGE" => self.message(&frame.body),
                        "ERROR" => {
                            return Ended::Lost(StompError::Refused {
                                message: frame.get("message").unwrap_or("").to_string(),
                                detail: String::from_utf8_lossy(&frame.body).trim().to_string(),
                            });
                        }
                        _ => bump(&self.counters.ignored),
                    }
                }
            }
        }
    }

    fn message(&mut self, body: &[u8]) {
        bump(&self.counters.received);
        let decoded = std::str::from_utf8(body)
            .map_err(|_| "the message is not UTF-8 text".to_string())
            .and_then(|t| decode_message(t).map_err(|e| e.to_string()));
        match decoded {
            Ok(frames) => {
                bump(&self.counters.decoded);
                let now = Self::now_us();
                let stale = self.schedule.take(&frames, now);
                let n = frames.len() as u64;
                self.counters.frames.fetch_add(n - stale, Relaxed);
                self.counters.stale.fetch_add(stale, Relaxed);
                self.counters.last_frame_ns.store(now_ns().max(1), Relaxed);
            }
            Err(e) => {
                bump(&self.counters.malformed);
                self.counters.note(e);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::GretaFrame;
    use super::*;

    fn f(number: i64, v19: i32) -> GretaFrame {
        let mut values = FapValues::default();
        values.set(19, v19);
        GretaFrame { number, values }
    }

    /// A burst of frames ahead of time leaves 40 ms apart from the first arrival on; a frame
    /// behind the last released is stale.
    #[test]
    fn a_burst_plays_out_at_greta_s_frame_times() {
        let mut s = Schedule::default();
        assert_eq!(s.take(&[f(100, 1), f(101, 2), f(102, 3)], 1_000_000), 0);
        let mut out = Vec::new();
        for now in (1_000_000..1_200_000).step_by(1_000) {
            while let Some(v) = s.pop_due(now, 0) {
                out.push((now, v.get(19)));
            }
        }
        assert_eq!(
            out,
            [
                (1_000_000, Some(1)),
                (1_040_000, Some(2)),
                (1_080_000, Some(3))
            ]
        );
        assert_eq!(s.take(&[f(101, 9), f(103, 4)], 1_100_000), 1);
        assert_eq!((s.counts.stale_dropped, s.counts.queued), (1, 4));
    }

    /// Messages arriving on time get no delay; ones arriving up to 60 ms late get about
    /// four times their measured jitter (uniform over 60 ms: a mean change of 20 ms), and
    /// no frame is then released out of its order or dropped.
    #[test]
    fn the_delay_follows_the_messages_measured_jitter() {
        let run = |spread: u64| {
            let mut s = Schedule::default();
            let mut seed = 7u64;
            let mut out = Vec::new();
            for i in 0..300i64 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let late = if spread == 0 {
                    0
                } else {
                    (seed >> 33) % spread
                };
                let now = 1_000_000 + i as u64 * 40_000 + late;
                assert_eq!(s.take(&[f(i, i as i32)], now), 0);
                while let Some(v) = s.pop_due(now, 0) {
                    out.push(v.get(19).unwrap());
                }
            }
            assert!(out.windows(2).all(|w| w[0] < w[1]));
            (s.delay_us(0), s.counts.stale_dropped)
        };
        assert_eq!(run(0), (0, 0));
        let (delay, stale) = run(60_000);
        assert!((40_000..=130_000).contains(&delay), "{delay}");
        assert_eq!(stale, 0);
    }
}
