//! The engine's figures: what the clock thread counts (lock-free, no allocation) and the
//! snapshots any thread takes of them ([`EngineStatus`], serialisable for `status` replies
//! and `--json` summaries).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};

use serde::Serialize;

use super::clock::ThreadSetup;
use super::histogram::LatencyHistogram;
use crate::sink::{ChannelStatus, SinkStatus};

/// What the clock thread counts.
#[derive(Debug, Default)]
pub(crate) struct ClockCounters {
    pub(crate) lateness: LatencyHistogram,
    pub(crate) work: LatencyHistogram,
    pub(crate) ticks: AtomicU64,
    pub(crate) skipped: AtomicU64,
    pub(crate) last_offset_ns: AtomicU64,
    pub(crate) running: AtomicBool,
}

/// What the clock thread counts for one sink's channel.
#[derive(Debug, Default)]
pub(crate) struct LaneCounters {
    /// Frames offered to the channel.
    pub(crate) offered: AtomicU64,
    /// Queued frames replaced by a newer one because the channel was full.
    pub(crate) replaced: AtomicU64,
    /// Frames not queued at all (the channel refilled between pop and push).
    pub(crate) rejected: AtomicU64,
}

/// Percentiles of a duration histogram, µs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
}

impl Percentiles {
    pub(crate) fn of(h: &LatencyHistogram) -> Self {
        Percentiles {
            p50_us: h.percentile(0.5) as f64 / 1e3,
            p99_us: h.percentile(0.99) as f64 / 1e3,
            max_us: h.max() as f64 / 1e3,
            mean_us: h.mean() / 1e3,
        }
    }
}

/// The clock's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ClockStatus {
    /// The configured rate.
    pub rate_hz: f64,
    /// Ticks that produced a frame.
    pub ticks: u64,
    /// Ticks skipped because their deadline passed while the thread slept or worked.
    pub skipped: u64,
    /// Stream time of the latest tick, s.
    pub elapsed_s: f64,
    /// Ticks per second of stream time.
    pub measured_rate_hz: f64,
    /// Wake-up lateness after each deadline.
    pub lateness: Percentiles,
    /// Time from wake-up to the frame being in every sink's channel.
    pub work: Percentiles,
    /// Timer slack and scheduling policy of the clock thread.
    pub thread: ThreadSetup,
    /// Whether the clock still runs.
    pub running: bool,
}

impl ClockStatus {
    pub(crate) fn of(c: &ClockCounters, rate_hz: f64, thread: &ThreadSetup) -> Self {
        let ticks = c.ticks.load(Relaxed);
        let elapsed_s = c.last_offset_ns.load(Relaxed) as f64 / 1e9;
        ClockStatus {
            rate_hz,
            ticks,
            skipped: c.skipped.load(Relaxed),
            elapsed_s,
            measured_rate_hz: if elapsed_s > 0.0 {
                (ticks.saturating_sub(1)) as f64 / elapsed_s
            } else {
                0.0
            },
            lateness: Percentiles::of(&c.lateness),
            work: Percentiles::of(&c.work),
            thread: thread.clone(),
            running: c.running.load(Relaxed),
        }
    }
}

impl LaneCounters {
    /// The channel's figures as a [`SinkStatus`] carries them.
    pub(crate) fn status(&self) -> ChannelStatus {
        ChannelStatus {
            offered: self.offered.load(Relaxed),
            replaced_oldest: self.replaced.load(Relaxed),
            rejected: self.rejected.load(Relaxed),
        }
    }
}

/// What the performer plays.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PerformerStatus {
    /// The current clip's expression, if one plays.
    pub playing: Option<String>,
    /// Clips queued after it.
    pub queued: u64,
    /// Play commands applied.
    pub commands_applied: u64,
    /// The operator's stop in force: `running`, `emergency_stop` or `neutral` (plays are
    /// refused until a resume).
    pub operator: String,
    /// Whether the performer holds (frozen, or parked on the neutral face) under that stop.
    pub latched: bool,
    /// Commands that reached the performer while the operator's stop held it, dropped.
    pub dropped_while_stopped: u64,
    /// The style: geometry and motion weights per person, gamma, tau.
    pub style: serde_json::Value,
}

/// Everything the engine reports: the `status` reply and the end-of-run summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EngineStatus {
    /// The clock's figures.
    pub clock: ClockStatus,
    /// Per sink (the one [`SinkStatus`] type of the sink layer, its channel filled in).
    pub sinks: Vec<SinkStatus>,
    /// The performer (absent when a recording is relayed).
    pub performer: Option<PerformerStatus>,
}
