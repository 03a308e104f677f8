//! Hardware-in-the-loop trials in virtual time: a host streams real FapFrames (encoded by the
//! protocol crate) through a [`SimLink`] to a [`SimHead`], Telemetry comes back through a
//! second [`SimLink`], and the trial measures what the head did.
//!
//! The host sends Hello at the start (repeated every 500 ms until the head's Hello comes
//! back), then one FapFrame per period of `fps`, a key frame once a second, numbered with
//! one sequence counter for every message. Every message sent is recorded in a
//! [`Ledger`]; every frame the device core applies is compared with it: a frame that differs
//! from what was sent under its number counts as corrupted, one that is not newer in send
//! order than the previously applied frame as stale. Both are measured, never assumed.
//!
//! Everything runs in 1 ms steps of virtual time (arrivals are handled at their exact µs),
//! so a 10 s trial takes a fraction of a second and the same seed gives the same summary.

pub mod ledger;
pub mod summary;

use fapstream_protocol::device::{ApplyOutcome, Handled, Mode};
use fapstream_protocol::message::{
    Body, FapFrame, Header, Hello, Identity, Message, PROTOCOL_VERSION, capabilities, links,
};
use fapstream_protocol::{FapMask, FapValues};

use super::head::{HeadEvent, SimHead};
use super::link::{Decoder, Delivery, LinkSpec, SimLink};
use crate::head::{Profile, ProfileError};
use ledger::{Ledger, Verdict};
pub use summary::{ChannelSummary, LatencyMs, OutageSummary, Trace, TrialSummary};

/// Trial step, µs.
pub const STEP_US: u64 = 1000;
/// The host repeats its Hello this often until the head answers, µs.
pub const HELLO_RETRY_US: u64 = 500_000;
/// Link stream numbers: host to head and head to host.
const STREAM_TO_HEAD: u64 = 1;
const STREAM_TO_HOST: u64 = 2;

/// How to run a trial.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialConfig {
    /// The link (both directions behave alike, with independent random streams).
    pub link: LinkSpec,
    /// Simulated time, µs.
    pub duration_us: u64,
    /// Host frame rate, Hz (> 0).
    pub fps: u32,
    /// Seed of the link's random streams.
    pub seed: u64,
    /// Interval of the recorded [`Trace`], µs (0: no trace).
    pub trace_interval_us: u64,
}

impl Default for TrialConfig {
    fn default() -> Self {
        TrialConfig {
            link: LinkSpec::default(),
            duration_us: 10_000_000,
            fps: 100,
            seed: 1,
            trace_interval_us: 0,
        }
    }
}

/// Why a trial could not run.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The profile does not make a head.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The frame source failed.
    #[error("frame source at {t_ms} ms: {message}")]
    Frames {
        /// Simulated time, ms.
        t_ms: f64,
        /// Its message.
        message: String,
    },
    /// A message could not be encoded.
    #[error("encoding a message: {0}")]
    Encode(fapstream_protocol::Error),
    /// A bad configuration value.
    #[error("trial: {0}")]
    Config(String),
}

/// A trial's summary and, when asked for, its trace.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialReport {
    /// The figures.
    pub summary: TrialSummary,
    /// Positions over time (empty unless `trace_interval_us > 0`).
    pub trace: Trace,
}

/// The host's session id for a trial seeded with `seed` (never 0, as `PROTOCOL.md` §5.1
/// requires).
pub fn host_session(seed: u64) -> u32 {
    let folded = (seed ^ (seed >> 32)) as u32;
    (folded ^ 0x5EED_F00D).max(1)
}

/// The [`links`] bit of a transport.
pub fn link_bits(transport: super::link::Transport) -> u8 {
    match transport {
        super::link::Transport::Serial { .. } => links::SERIAL,
        super::link::Transport::Datagram { .. } => links::UDP,
        super::link::Transport::Can { .. } => links::CAN,
    }
}

/// Worst-case time to reach `neutral` at the slew limits from anywhere in the travel,
/// moving away from it at full speed at the start, seconds.
pub fn slew_bound_s(min: f32, neutral: f32, max: f32, v: f32, a: f32) -> f64 {
    let (v, a) = (f64::from(v), f64::from(a));
    let d = f64::from((max - neutral).max(neutral - min));
    let stop = v / a;
    let travel = if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    };
    stop + travel
}

#[derive(Clone, Debug, Default)]
struct OutageWatch {
    tripped: Option<u64>,
    neutral: Option<u64>,
    actual_neutral: Option<u64>,
    resumed: Option<u64>,
    channel_neutral: Vec<Option<u64>>,
}

/// Runs one trial of `profile` over `config.link`, with FapFrames from `frames` (called with
/// each frame's time in µs).
/// Long (about 350 lines, issue #18): one virtual-time loop over some 30 pieces of shared state
/// (both links, the head, the ledger, counters, outage watches); splitting it needs that state
/// in a struct first, which is left for a change of its own.
pub fn run_trial(
    profile: &Profile,
    config: &TrialConfig,
    frames: &mut dyn FnMut(u64) -> Result<FapValues, String>,
) -> Result<TrialReport, TrialError> {
    if config.fps == 0 || config.fps > 10_000 {
        return Err(TrialError::Config(format!(
            "fps = {} must be 1..=10000",
            config.fps
        )));
    }
    let transport = config.link.transport;
    let mut head = SimHead::new(profile.clone(), transport)?;
    let mut down = SimLink::new(config.link.clone(), config.seed, STREAM_TO_HEAD);
    let mut up = SimLink::new(config.link.clone(), config.seed, STREAM_TO_HOST);
    let mut host_rx = Decoder::new(transport);
    let mut ledger = Ledger::default();
    let n = profile.channels.len();
    let fps = u64::from(config.fps);

    let mut trace = Trace {
        names: profile.channels.iter().map(|c| c.name.clone()).collect(),
        ranges: profile
            .channels
            .iter()
            .map(|c| {
                (
                    c.config.range.min,
                    c.config.range.neutral,
                    c.config.range.max,
                )
            })
            .collect(),
        commanded: vec![Vec::new(); n],
        actual: vec![Vec::new(); n],
        outages: config
            .link
            .outages
            .iter()
            .map(|o| {
                let to = o
                    .restore_at_us
                    .unwrap_or(config.duration_us)
                    .min(config.duration_us);
                (o.drop_at_us as f64 / 1e3, to as f64 / 1e3)
            })
            .collect(),
        ..Trace::default()
    };

    // One sequence space per message type (PROTOCOL.md §2).
    let mut hello_seq: u16 = 0;
    let mut frame_seq: u16 = 0;
    let header = |seq: &mut u16, t_us: u64| {
        let h = Header {
            head_id: profile.head_id,
            seq: *seq,
            timestamp_us: t_us as u32,
            from_device: false,
        };
        *seq = seq.wrapping_add(1);
        h
    };
    let session = host_session(config.seed);
    let host_hello = Hello {
        min_version: PROTOCOL_VERSION,
        max_version: PROTOCOL_VERSION,
        channel_count: 0,
        max_rate_hz: u16::try_from(config.fps).unwrap_or(u16::MAX),
        capabilities: capabilities::FAP_FRAMES | capabilities::TELEMETRY,
        faps_supported: FapMask::low_level(),
        session,
        identity: Identity::default(),
        links: link_bits(config.link.transport),
        heartbeat_interval_ms: 0,
        telemetry_interval_ms: 0,
        playout_delay_ms: 0,
        stop_id: 0,
        replay_floor: 0,
    };

    let mut frame_index: u64 = 0;
    let mut next_hello_us: Option<u64> = Some(0);
    let mut device_hello_at: Option<u64> = None;
    let mut frames_sent = 0u64;
    let mut frames_decoded = 0u64;
    let mut corrupted_decoded = 0u64;
    let mut corrupted_applied = 0u64;
    let mut stale_applied = 0u64;
    let mut last_applied_index: Option<u64> = None;
    let mut latencies: Vec<u64> = Vec::new();
    let mut telemetry_received = 0u64;
    let mut sq_err = vec![0.0f64; n];
    let mut max_err = vec![0.0f64; n];
    let mut samples = 0u64;
    let mut watches: Vec<OutageWatch> = config
        .link
        .outages
        .iter()
        .map(|_| OutageWatch {
            channel_neutral: vec![None; n],
            ..OutageWatch::default()
        })
        .collect();
    let mut last_trips = 0u32;

    let mut deliveries: Vec<Delivery> = Vec::new();
    let mut events: Vec<HeadEvent> = Vec::new();
    let mut replies: Vec<Message> = Vec::new();
    let mut host_decoded = Vec::new();
    let mut commanded = vec![0.0f32; n];
    let mut next_trace_us = 0u64;

    let mut now = 0u64;
    loop {
        // Host: Hello (until answered) and the frames due by now, in time order.
        loop {
            let frame_t = frame_index * 1_000_000 / fps;
            let hello_t = next_hello_us.filter(|_| device_hello_at.is_none());
            let (t, is_hello) = match hello_t {
                Some(h) if h <= frame_t => (h, true),
                _ => (frame_t, false),
            };
            if t > now || t >= config.duration_us {
                break;
            }
            let message = if is_hello {
                next_hello_us = Some(t + HELLO_RETRY_US);
                Message::new(header(&mut hello_seq, t), Body::Hello(host_hello))
            } else {
                let values = frames(t).map_err(|message| TrialError::Frames {
                    t_ms: t as f64 / 1e3,
                    message,
                })?;
                let key_frame = frame_index.is_multiple_of(fps);
                frame_index += 1;
                frames_sent += 1;
                Message::new(
                    header(&mut frame_seq, t),
                    Body::FapFrame(FapFrame { key_frame, values }),
                )
            };
            ledger.record(&message, t);
            down.send(&message, t).map_err(TrialError::Encode)?;
        }

        // Host -> head.
        deliveries.clear();
        down.poll(now, &mut deliveries);
        events.clear();
        replies.clear();
        for d in &deliveries {
            head.receive(d, &mut events, &mut replies);
        }
        head.advance(now, &mut replies);
        for ev in &events {
            let HeadEvent::Decoded {
                message,
                handled,
                at_us,
            } = ev
            else {
                continue;
            };
            let verdict = ledger.check(message);
            if verdict == Verdict::Corrupted {
                corrupted_decoded += 1;
            }
            if !matches!(message.body, Body::FapFrame(_)) {
                continue;
            }
            frames_decoded += 1;
            if !matches!(**handled, Handled::Frame(ApplyOutcome::Applied)) {
                continue;
            }
            match verdict {
                Verdict::Corrupted => corrupted_applied += 1,
                Verdict::Genuine { index, sent_us } => {
                    if last_applied_index.is_some_and(|last| index <= last) {
                        stale_applied += 1;
                    }
                    last_applied_index = Some(index);
                    latencies.push(at_us.saturating_sub(sent_us));
                }
            }
            for (o, w) in config.link.outages.iter().zip(watches.iter_mut()) {
                if let Some(r) = o.restore_at_us
                    && *at_us >= r
                    && w.resumed.is_none()
                {
                    w.resumed = Some(*at_us - r);
                }
            }
        }

        // Head -> host.
        for r in &replies {
            up.send(r, now).map_err(TrialError::Encode)?;
        }
        deliveries.clear();
        up.poll(now, &mut deliveries);
        for d in &deliveries {
            host_decoded.clear();
            host_rx.push(&d.payload, d.arrival_us, &mut host_decoded);
            for m in host_decoded.drain(..).flatten() {
                match m.body {
                    Body::Telemetry(_) => telemetry_received += 1,
                    // The head's answer to this host's Hello (it also announces itself
                    // once at start-up, before it knows any session).
                    Body::Hello(h) if m.header.from_device && h.session == session => {
                        device_hello_at.get_or_insert(d.arrival_us);
                    }
                    _ => {}
                }
            }
        }

        // Measurements at this step.
        for (c, p) in commanded.iter_mut().zip(head.commanded()) {
            *c = p;
        }
        for (i, a) in head.actual().enumerate() {
            let e = f64::from(commanded[i] - a);
            sq_err[i] += e * e;
            max_err[i] = max_err[i].max(e.abs());
        }
        samples += 1;
        let trips = head.core().counters().watchdog_trips;
        for (o, w) in config.link.outages.iter().zip(watches.iter_mut()) {
            if !o.covers(now) {
                continue;
            }
            let since = now - o.drop_at_us;
            if trips != last_trips && w.tripped.is_none() {
                w.tripped = Some(since);
            }
            if head.mode() == Mode::Following {
                continue;
            }
            let mut all = true;
            let mut all_actual = true;
            for (i, ch) in profile.channels.iter().enumerate() {
                let neutral = ch.config.range.neutral;
                let at = (commanded[i] - neutral).abs() <= 1e-3 * neutral.abs().max(1.0);
                if at {
                    w.channel_neutral[i].get_or_insert(since);
                } else {
                    all = false;
                }
                let actual = head.servos()[i].position();
                if (actual - neutral).abs() > ch.servo.dead_band + 0.5 {
                    all_actual = false;
                }
            }
            if all {
                w.neutral.get_or_insert(since);
            }
            if all && all_actual {
                w.actual_neutral.get_or_insert(since);
            }
        }
        last_trips = trips;
        if config.trace_interval_us > 0 && now >= next_trace_us {
            trace.t_ms.push(now as f64 / 1e3);
            for (i, a) in head.actual().enumerate() {
                trace.commanded[i].push(commanded[i]);
                trace.actual[i].push(a);
            }
            next_trace_us += config.trace_interval_us;
        }

        if now >= config.duration_us {
            break;
        }
        now = (now + STEP_US).min(config.duration_us);
    }

    let counters = head.core().counters();
    let ms = |us: u64| us as f64 / 1e3;
    let outages: Vec<OutageSummary> = config
        .link
        .outages
        .iter()
        .zip(&watches)
        .map(|(o, w)| OutageSummary {
            drop_at_ms: ms(o.drop_at_us),
            restore_at_ms: o.restore_at_us.map(ms),
            watchdog_tripped_after_ms: w.tripped.map(ms),
            time_to_neutral_ms: w.neutral.map(ms),
            actual_time_to_neutral_ms: w.actual_neutral.map(ms),
            resumed_after_ms: w.resumed.map(ms),
        })
        .collect();
    let channels = profile
        .channels
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let r = c.config.range;
            let l = c.config.limits;
            ChannelSummary {
                name: c.name.clone(),
                rms_error: (sq_err[i] / samples.max(1) as f64).sqrt(),
                max_error: max_err[i],
                neutral_after_ms: watches.first().and_then(|w| w.channel_neutral[i]).map(ms),
                slew_bound_ms: 1e3
                    * slew_bound_s(r.min, r.neutral, r.max, l.max_velocity, l.max_acceleration),
            }
        })
        .collect();
    let down_stats = down.stats();
    let summary = TrialSummary {
        profile: profile.name.clone(),
        link: config.link.to_string(),
        seed: config.seed,
        duration_ms: ms(config.duration_us),
        fps: config.fps,
        frames_sent,
        frames_dropped_at_sender: down_stats.fap_frames.dropped_at_sender,
        frames_lost: down_stats.fap_frames.lost,
        frames_lost_disconnected: down_stats.fap_frames.lost_disconnected,
        frames_damaged: down_stats.fap_frames.damaged,
        frames_decoded,
        frames_applied: u64::from(counters.frames_applied),
        applied_rate_hz: f64::from(counters.frames_applied) * 1e6
            / config.duration_us.max(1) as f64,
        frames_corrupted_detected: head.rejections().total(),
        rejections: head.rejections(),
        frames_corrupted_decoded: corrupted_decoded,
        frames_corrupted_applied: corrupted_applied,
        frames_stale_applied: stale_applied,
        frames_stale_dropped: u64::from(counters.stale_dropped),
        frames_duplicate_dropped: u64::from(counters.duplicates_dropped),
        watchdog_trips: u64::from(counters.watchdog_trips),
        watchdog_timeout_ms: head.core().watchdog_timeout_us() as f64 / 1e3,
        time_to_neutral_ms: outages.first().and_then(|o| o.time_to_neutral_ms),
        resumed_after_ms: outages.first().and_then(|o| o.resumed_after_ms),
        latency_ms: LatencyMs::from_samples(&mut latencies),
        telemetry_sent: head.telemetry_sent(),
        telemetry_received,
        device_hello_after_ms: device_hello_at.map(ms),
        channels,
        outages,
        link_to_head: down_stats,
        link_to_host: up.stats(),
    };
    Ok(TrialReport { summary, trace })
}
