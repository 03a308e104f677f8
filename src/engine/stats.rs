//! The engine's figures: what the clock thread counts (lock-free, no allocation) and the
//! snapshots any thread takes of them ([`EngineStatus`], serialisable for `status` replies
//! and `--json` summaries).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};

use serde::Serialize;

use super::clock::ThreadSetup;
use super::histogram::LatencyHistogram;
use crate::sink::{AuthRejections, DeviceReport, SinkStats};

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

/// What a device reported, in plain fields.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct DeviceStatus {
    /// From its Hello: protocol versions, channels, highest rate, capability bits.
    pub hello: Option<serde_json::Value>,
    /// Its latest Telemetry: mode and counters.
    pub telemetry: Option<serde_json::Value>,
    /// Its latest Heartbeat: mode code and uptime in ms.
    pub heartbeat: Option<(u8, u32)>,
    /// Messages accepted from it.
    pub messages: u64,
    /// Messages from it rejected by the link layer (signature rejections included).
    pub rejected: u64,
    /// Of them, those rejected by signature checking, by reason (`PROTOCOL.md` §10.2).
    pub auth: AuthRejections,
    /// CommandAcks with result Unauthenticated: the device refused a command as not (or not
    /// correctly) signed.
    pub unauthenticated_acks: u64,
}

impl DeviceStatus {
    fn of(d: &DeviceReport) -> Self {
        use serde_json::json;
        DeviceStatus {
            hello: d.hello.as_ref().map(|h| {
                json!({
                    "min_version": h.min_version,
                    "max_version": h.max_version,
                    "channels": h.channel_count,
                    "max_rate_hz": h.max_rate_hz,
                    "capabilities": h.capabilities,
                    "faps_supported": h.faps_supported.count(),
                })
            }),
            telemetry: d.telemetry.as_ref().map(|t| {
                let c = &t.counters;
                json!({
                    "mode": t.mode,
                    "last_applied_seq": t.last_applied_seq,
                    "frames_received": c.frames_received,
                    "frames_applied": c.frames_applied,
                    "stale_dropped": c.stale_dropped,
                    "duplicates_dropped": c.duplicates_dropped,
                    "frames_missed": c.frames_missed,
                    "crc_errors": c.crc_errors,
                    "watchdog_trips": c.watchdog_trips,
                    "positions": t.positions.iter().copied().collect::<Vec<f32>>(),
                })
            }),
            heartbeat: d.heartbeat,
            messages: d.messages,
            rejected: d.rejected,
            auth: d.auth,
            unauthenticated_acks: d.unauthenticated_acks,
        }
    }
}

/// One sink's figures: the clock's side of its channel and the worker's counters.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SinkStatus {
    /// The sink's address.
    pub address: String,
    /// Frames the clock offered to its channel.
    pub offered: u64,
    /// Queued frames replaced by newer ones because the worker fell behind.
    pub replaced_oldest: u64,
    /// Frames the clock could not queue at all.
    pub rejected: u64,
    /// Frames the worker took from the channel.
    pub frames_in: u64,
    /// Frames handed to the device, socket or file.
    pub sent: u64,
    /// Of them, key frames.
    pub key_frames: u64,
    /// Frames the worker dropped (link down, no room).
    pub dropped_at_sender: u64,
    /// I/O errors, retried ones included.
    pub errors: u64,
    /// Times the link was reopened.
    pub reconnects: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Whether the destination is open.
    pub connected: bool,
    /// Whether the worker runs.
    pub running: bool,
    /// The latest error.
    pub last_error: Option<String>,
    /// What the device reported.
    pub device: Option<DeviceStatus>,
}

impl SinkStatus {
    pub(crate) fn of(lane: &LaneCounters, s: &SinkStats) -> Self {
        SinkStatus {
            address: s.address.clone(),
            offered: lane.offered.load(Relaxed),
            replaced_oldest: lane.replaced.load(Relaxed),
            rejected: lane.rejected.load(Relaxed),
            frames_in: s.frames_in,
            sent: s.sent,
            key_frames: s.key_frames,
            dropped_at_sender: s.dropped_at_sender,
            errors: s.errors,
            reconnects: s.reconnects,
            bytes: s.bytes,
            connected: s.connected,
            running: s.running,
            last_error: s.last_error.clone(),
            device: s.device.as_ref().map(DeviceStatus::of),
        }
    }

    /// Frames lost between the clock and the destination: replaced, rejected and dropped at
    /// the sender.
    pub fn drops(&self) -> u64 {
        self.replaced_oldest + self.rejected + self.dropped_at_sender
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
    /// The style: geometry and motion weights per person, gamma, tau.
    pub style: serde_json::Value,
}

/// Everything the engine reports: the `status` reply and the end-of-run summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EngineStatus {
    /// The clock's figures.
    pub clock: ClockStatus,
    /// Per sink.
    pub sinks: Vec<SinkStatus>,
    /// The performer (absent when a recording is relayed).
    pub performer: Option<PerformerStatus>,
}
