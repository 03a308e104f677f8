//! What a trial reports: [`TrialSummary`] (serialised as the `--json` summary) and the
//! [`Trace`] the plot is drawn from.

use serde::Serialize;

use crate::sim::head::Rejections;
use crate::sim::link::LinkStats;

/// Percentiles of the frame latency (host offers the frame -> the device core applies it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LatencyMs {
    /// Median, ms.
    pub p50: f64,
    /// 99th percentile, ms.
    pub p99: f64,
    /// Largest, ms.
    pub max: f64,
}

impl LatencyMs {
    /// Percentiles (nearest rank) of `samples_us`; all 0 when empty.
    pub fn from_samples(samples_us: &mut [u64]) -> LatencyMs {
        if samples_us.is_empty() {
            return LatencyMs::default();
        }
        samples_us.sort_unstable();
        let rank = |q: f64| {
            let i = ((q * samples_us.len() as f64).ceil() as usize).clamp(1, samples_us.len());
            samples_us[i - 1] as f64 / 1000.0
        };
        LatencyMs {
            p50: rank(0.50),
            p99: rank(0.99),
            max: rank(1.0),
        }
    }
}

/// Per channel: how well the actuator followed its command.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelSummary {
    /// Channel name.
    pub name: String,
    /// Highest minus lowest actual position over the trial, device units.
    pub travel: f64,
    /// Whether the actuator moved: its travel exceeds its dead band (at least 1 unit).
    pub moved: bool,
    /// RMS of commanded minus actual position over the trial, device units.
    pub rms_error: f64,
    /// Largest |commanded - actual|, device units.
    pub max_error: f64,
    /// After the first disconnect: ms until this channel's commanded position was at
    /// neutral (null if it never got there before the link returned).
    pub neutral_after_ms: Option<f64>,
    /// Worst-case time this channel needs to reach neutral from anywhere in its travel at
    /// its slew limits, ms (the bound the trial is judged by).
    pub slew_bound_ms: f64,
}

/// One scheduled disconnect and what the head did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OutageSummary {
    /// When the link went down, ms.
    pub drop_at_ms: f64,
    /// When it came back, ms (null: never).
    pub restore_at_ms: Option<f64>,
    /// ms after the drop until the watchdog tripped (null: it did not).
    pub watchdog_tripped_after_ms: Option<f64>,
    /// ms after the drop until every channel's commanded position was at neutral.
    pub time_to_neutral_ms: Option<f64>,
    /// ms after the drop until every servo was at neutral (within its dead band).
    pub actual_time_to_neutral_ms: Option<f64>,
    /// ms after the link returned until the first frame was applied.
    pub resumed_after_ms: Option<f64>,
}

/// The result of a trial (the `--json` output).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialSummary {
    /// Profile name.
    pub profile: String,
    /// The link, as a canonical spec string.
    pub link: String,
    /// Seed of the link's random streams.
    pub seed: u64,
    /// Simulated duration, ms.
    pub duration_ms: f64,
    /// Frame rate of the host, Hz.
    pub fps: u32,
    /// FapFrames the host produced and offered to the link.
    pub frames_sent: u64,
    /// Of them, dropped at the sender because they did not fit the link (queue full).
    pub frames_dropped_at_sender: u64,
    /// Of them, lost on the link (loss or destroyed CAN frames).
    pub frames_lost: u64,
    /// Of them, lost to a disconnect.
    pub frames_lost_disconnected: u64,
    /// Of them, delivered with flipped bits.
    pub frames_damaged: u64,
    /// FapFrames decoded by the head (duplicates included).
    pub frames_decoded: u64,
    /// FapFrames the device core applied.
    pub frames_applied: u64,
    /// Applied FapFrames per second of simulated time.
    pub applied_rate_hz: f64,
    /// Frames the head's receiver rejected (CRC, COBS, CAN and §4 checks; any message type).
    pub frames_corrupted_detected: u64,
    /// The rejections by cause.
    pub rejections: Rejections,
    /// Decoded messages that differ from what was sent under their sequence number
    /// (damage the checks missed), applied or not. Measured against the sender's ledger.
    pub frames_corrupted_decoded: u64,
    /// Of them, applied by the device core. Measured.
    pub frames_corrupted_applied: u64,
    /// Applied FapFrames that were not newer (in send order) than the previously applied
    /// frame. Measured against the sender's ledger.
    pub frames_stale_applied: u64,
    /// Dropped by the device core as older than the last applied.
    pub frames_stale_dropped: u64,
    /// Dropped by the device core as duplicates.
    pub frames_duplicate_dropped: u64,
    /// Watchdog trips of the device core.
    pub watchdog_trips: u64,
    /// The watchdog timeout in force at the end, ms.
    pub watchdog_timeout_ms: f64,
    /// For the first disconnect: ms until every channel was at neutral (commanded).
    pub time_to_neutral_ms: Option<f64>,
    /// For the first disconnect: ms after the link returned until a frame was applied.
    pub resumed_after_ms: Option<f64>,
    /// Latency of applied frames.
    pub latency_ms: LatencyMs,
    /// Telemetry messages the head sent.
    pub telemetry_sent: u64,
    /// Of them, received intact by the host.
    pub telemetry_received: u64,
    /// ms until the host received the head's Hello (null: never).
    pub device_hello_after_ms: Option<f64>,
    /// Channels whose actuator never moved (see [`ChannelSummary::moved`]), in profile order.
    pub channels_never_moved: Vec<String>,
    /// Per channel.
    pub channels: Vec<ChannelSummary>,
    /// Every scheduled disconnect.
    pub outages: Vec<OutageSummary>,
    /// Host to head link counters.
    pub link_to_head: LinkStats,
    /// Head to host link counters.
    pub link_to_host: LinkStats,
}

/// Positions over time, sampled at a fixed interval, for plots.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Channel names.
    pub names: Vec<String>,
    /// Each channel's (min, neutral, max).
    pub ranges: Vec<(f32, f32, f32)>,
    /// Sample times, ms.
    pub t_ms: Vec<f64>,
    /// `commanded[channel][sample]`.
    pub commanded: Vec<Vec<f32>>,
    /// `actual[channel][sample]`.
    pub actual: Vec<Vec<f32>>,
    /// Disconnects as (from, to) ms.
    pub outages: Vec<(f64, f64)>,
    /// What positions are measured in (the profile's `units`), for the plot's y axis.
    pub units: String,
}

impl TrialSummary {
    /// The heading `fapstream trial` prints above [`TrialSummary::text_lines`]: profile,
    /// channels, link, duration, rate and seed.
    pub fn heading(&self) -> String {
        format!(
            "trial: {} ({} channels) over {:?}, {} s at {} frames/s, seed {}",
            self.profile,
            self.channels.len(),
            self.link,
            self.duration_ms / 1e3,
            self.fps,
            self.seed
        )
    }

    /// The summary as text, one line each: frames, corruption, latency and watchdog, each
    /// disconnect, each channel's tracking error (what `fapstream trial` prints without
    /// `--json`, after its own heading).
    pub fn text_lines(&self) -> Vec<String> {
        let s = self;
        let mut lines = vec![
            format!(
                "  frames: {} sent, {} dropped at the sender, {} lost, {} lost to disconnects, {} damaged, {} applied ({:.1}/s)",
                s.frames_sent,
                s.frames_dropped_at_sender,
                s.frames_lost,
                s.frames_lost_disconnected,
                s.frames_damaged,
                s.frames_applied,
                s.applied_rate_hz
            ),
            format!(
                "  corrupted: {} detected, {} decoded undetected, {} applied; stale applied: {}",
                s.frames_corrupted_detected,
                s.frames_corrupted_decoded,
                s.frames_corrupted_applied,
                s.frames_stale_applied
            ),
            format!(
                "  latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; watchdog {} trips ({} ms)",
                s.latency_ms.p50,
                s.latency_ms.p99,
                s.latency_ms.max,
                s.watchdog_trips,
                s.watchdog_timeout_ms
            ),
        ];
        let f = |x: Option<f64>| x.map_or("never".to_string(), |v| format!("{v:.0} ms"));
        for o in &s.outages {
            lines.push(format!(
                "  disconnect at {} ms: watchdog after {}, neutral after {} (servos {}), resumed {} after the link returned",
                o.drop_at_ms,
                f(o.watchdog_tripped_after_ms),
                f(o.time_to_neutral_ms),
                f(o.actual_time_to_neutral_ms),
                f(o.resumed_after_ms)
            ));
        }
        for c in &s.channels {
            lines.push(format!(
                "  {:<18} rms error {:6.1}, max {:6.1}, travel {:6.1}{}",
                c.name,
                c.rms_error,
                c.max_error,
                c.travel,
                if c.moved { "" } else { "  (never moved)" }
            ));
        }
        lines.push(if s.channels_never_moved.is_empty() {
            format!("  every channel moved ({})", s.channels.len())
        } else {
            format!(
                "  never moved: {} of {} channels: {}",
                s.channels_never_moved.len(),
                s.channels.len(),
                s.channels_never_moved.join(", ")
            )
        });
        lines
    }
}
