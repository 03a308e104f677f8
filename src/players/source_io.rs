//! The start-up and I/O-thread side every player source shares (`vaps://`, `fba+tcp://`,
//! `fba+udp://` as sources): the hand-over to the engine's clock, the counters, the stop
//! flag, and the jitter buffer ([`crate::source::JitterBuffer`], as the UDP source uses it).
//!
//! **The jitter buffer.** A player stream carries no sender timestamps, but its timing is
//! in the stream: a VAPS header's rate and each datagram's frame number, an FBA stream's
//! frame rate and frame count. The source turns them into the sender's clock (µs) and the
//! buffer holds each frame until that time plus the delay, sized from the inter-arrival
//! jitter it measures (`delay_ms=auto`, the default) or fixed (`delay_ms=MS`; `0`: no
//! buffer, frames go to the clock as they come). A frame later than `late_ms` beyond its
//! time is dropped and counted. What the buffer held back, released late or dropped is in
//! the relay's status line and JSON summary (`source.jitter`, `source.held`). At the end of
//! the stream the frames still held are released at their times; on stop they are dropped.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `delay_ms` | `auto` (sized from the measured jitter, 5..=200 ms) or a fixed delay, 0..=2000 ms (0: none) | `auto` |
//! | `late_ms` | how late beyond its time a frame is still released, 0..=2000 ms | 40 |

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::Duration;

use fapstream_protocol::FapValues;
use fapstream_protocol::playout::Pushed;

use super::ranged;
use crate::engine::now_ns;
use crate::sink::{Address, AddressError};
use crate::source::JitterBuffer;
use crate::source::{HandoverWriter, Opened, SourceCounters, SourceError, SourceHandle};

/// How long a read waits at most before the thread looks at its stop flag and timers.
const POLL: Duration = Duration::from_millis(20);
/// The shortest wait for input when a held frame is due (it is released within this).
const MIN_WAIT: Duration = Duration::from_micros(200);
/// The address keys of the jitter buffer.
pub(crate) const JITTER_KEYS: [&str; 2] = ["delay_ms", "late_ms"];

/// The jitter buffer an address asks for (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct JitterParams {
    /// `None`: sized from the measured jitter; `Some(0)`: no buffer.
    delay_us: Option<u32>,
    late_us: u32,
}

impl JitterParams {
    /// `delay_ms=` and `late_ms=` of `address`, each refused outside its range.
    pub(crate) fn parse(address: &Address) -> Result<Self, AddressError> {
        let delay_us = match address.raw_param("delay_ms") {
            None | Some("auto") => None,
            Some(_) => Some(ranged(address, "delay_ms", 0u32, 0..=2000, "ms (or auto)")? * 1000),
        };
        Ok(JitterParams {
            delay_us,
            late_us: ranged(address, "late_ms", 40u32, 0..=2000, "ms")? * 1000,
        })
    }

    fn buffer(self) -> Option<Box<JitterBuffer>> {
        JitterBuffer::for_delay(self.delay_us, self.late_us)
    }
}

/// What a player source's I/O thread works with: the hand-over to the clock, its counters,
/// its stop flag and its jitter buffer.
pub(crate) struct SourceIo {
    writer: HandoverWriter,
    /// The source's counters.
    pub(crate) counters: Arc<SourceCounters>,
    stop: Arc<AtomicBool>,
    jitter: Option<Box<JitterBuffer>>,
}

/// The engine's clock, µs (the jitter buffer's arrival times).
fn now_us() -> u64 {
    now_ns() / 1000
}

impl SourceIo {
    /// Whether the source was asked to stop.
    pub(crate) fn stopped(&self) -> bool {
        self.stop.load(Relaxed)
    }

    /// Takes `values` as an accepted frame, number `seq` (mod 2^16: the buffer restores
    /// the order by it), sent at `sent_us` on the sender's clock (from the stream's
    /// timing): held by the jitter buffer until due, or handed over at once without one.
    pub(crate) fn frame(&mut self, values: &FapValues, seq: u16, sent_us: u64) {
        self.counters.frames.fetch_add(1, Relaxed);
        self.counters.last_frame_ns.store(now_ns(), Relaxed);
        match self.jitter.as_mut() {
            None => self.writer.publish(values),
            Some(j) => {
                if let Pushed::Overflow { forced, .. } =
                    j.push(seq, sent_us as u32, *values, now_us())
                {
                    self.writer.publish(&forced.payload);
                }
            }
        }
        self.release();
    }

    /// Hands over the held frames now due and records what the buffer did.
    pub(crate) fn release(&mut self) {
        let Some(j) = self.jitter.as_mut() else {
            return;
        };
        let now = now_us();
        while let Some(r) = j.pop_due(now) {
            self.writer.publish(&r.payload);
        }
        let delay_ms = u64::from(j.config().delay_us / 1000);
        self.counters.store_jitter(delay_ms, &j.counters(), j.len());
    }

    /// A new stream from the sender (its clock starts again): the held frames are handed
    /// over now and the buffer's estimates restart.
    pub(crate) fn restart(&mut self) {
        if let Some(j) = self.jitter.as_mut() {
            while let Some(r) = j.pop_due(u64::MAX) {
                self.writer.publish(&r.payload);
            }
            j.clear();
        }
    }

    /// How long the thread may wait for input: [`POLL`], or less when a held frame falls
    /// due sooner.
    pub(crate) fn wait(&self) -> Duration {
        match self.jitter.as_ref().and_then(|j| j.next_due()) {
            Some(due) => Duration::from_micros(due.saturating_sub(now_us())).clamp(MIN_WAIT, POLL),
            None => POLL,
        }
    }

    /// The end of the stream: the frames still held are released at their times (unless
    /// the source is stopped meanwhile).
    fn drain(&mut self) {
        while !self.stopped() && self.jitter.as_ref().is_some_and(|j| !j.is_empty()) {
            std::thread::sleep(self.wait());
            self.release();
        }
    }
}

/// Starts a player source's I/O thread running `run` with the jitter buffer `jitter` asks
/// for; when `run` returns, the held frames are released at their times and the stream ends
/// (the clock's feed says so).
pub(crate) fn start_source(
    address: &str,
    thread_name: &str,
    jitter: JitterParams,
    run: impl FnOnce(&mut SourceIo) + Send + 'static,
) -> Result<Opened, SourceError> {
    let counters = Arc::new(SourceCounters::default());
    counters.running.store(true, Relaxed);
    let (writer, feed) = crate::source::handover(counters.clone());
    let stop = Arc::new(AtomicBool::new(false));
    let mut io = SourceIo {
        writer,
        counters: counters.clone(),
        stop: stop.clone(),
        jitter: jitter.buffer(),
    };
    io.release();
    let done = counters.clone();
    let thread = std::thread::Builder::new()
        .name(thread_name.to_string())
        .spawn(move || {
            run(&mut io);
            io.drain();
            done.running.store(false, Relaxed);
        })
        .map_err(|source| SourceError::Thread {
            address: address.to_string(),
            source,
        })?;
    Ok(Opened {
        feed: Box::new(feed),
        handle: SourceHandle::new(address, counters, stop, Some(thread)),
        rate_hz: None,
    })
}

/// A read timeout (the thread's poll), not an error.
pub(crate) fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

/// The `SourceError::Io` of `address` for an I/O error.
pub(crate) fn io_error(address: &str) -> impl Fn(std::io::Error) -> SourceError + Copy + '_ {
    move |source| SourceError::Io {
        address: address.to_string(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(query: &str) -> Result<JitterParams, AddressError> {
        JitterParams::parse(&Address::parse(&format!("vaps://127.0.0.1{query}")).unwrap())
    }

    #[test]
    fn the_jitter_parameters_parse_and_are_refused_out_of_range() {
        let auto = params("").unwrap();
        assert_eq!((auto.delay_us, auto.late_us), (None, 40_000));
        assert_eq!(params("?delay_ms=auto").unwrap(), auto);
        let fixed = params("?delay_ms=60&late_ms=10").unwrap();
        assert_eq!((fixed.delay_us, fixed.late_us), (Some(60_000), 10_000));
        assert!(params("?delay_ms=0").unwrap().buffer().is_none());
        for bad in [
            "?delay_ms=2001",
            "?delay_ms=soon",
            "?late_ms=-1",
            "?late_ms=3000",
        ] {
            let e = params(bad).unwrap_err().to_string();
            assert!(
                e.contains("delay_ms") || e.contains("late_ms"),
                "{bad}: {e}"
            );
        }
    }

    /// Frames 50 ms apart on the sender's clock and sent at that pace, one overtaken by the
    /// next, leave in order after the 120 ms delay, spread over their 200 ms; at the end the
    /// held ones are still released. (The reader sees only the newest frame, so the frames
    /// are far enough apart that a reader held off a loaded CPU for tens of milliseconds
    /// still sees each one.)
    #[test]
    fn held_frames_leave_in_order_at_their_times() {
        let opened = start_source(
            "vaps://test",
            "fapstream-test-source",
            JitterParams {
                delay_us: Some(120_000),
                late_us: 40_000,
            },
            |s| {
                // Frame 1 overtaken by frame 2; the rest on time.
                for (k, pause_ms) in [(0u16, 100), (2, 0), (1, 50), (3, 50), (4, 0)] {
                    let mut v = FapValues::default();
                    v.set(3, i32::from(k));
                    s.frame(&v, k, u64::from(k) * 50_000);
                    std::thread::sleep(Duration::from_millis(pause_ms));
                }
            },
        )
        .unwrap();
        let mut feed = opened.feed;
        let mut got: Vec<(i32, std::time::Instant)> = Vec::new();
        let end = std::time::Instant::now() + Duration::from_secs(5);
        let mut out = FapValues::default();
        while got.len() < 5 && std::time::Instant::now() < end {
            // `frame` is true while the source runs; a new frame is a new value here.
            if feed.frame(0, &mut out)
                && let Some(v) = out.get(3)
                && got.last().is_none_or(|g| g.0 != v)
            {
                got.push((v, std::time::Instant::now()));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let order: Vec<i32> = got.iter().map(|g| g.0).collect();
        assert_eq!(order, [0, 1, 2, 3, 4]);
        let span = got[4].1 - got[0].1;
        assert!(span >= Duration::from_millis(150), "{span:?}");
        let status = opened.handle.status();
        let j = status.jitter.expect("the jitter buffer's counts");
        assert_eq!((j.queued, j.released, j.holding), (5, 5, 0), "{j:?}");
        assert_eq!(status.held, 5);
    }
}
