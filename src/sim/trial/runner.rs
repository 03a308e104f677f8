//! The state of one running trial and its steps: the host's sends, the way down to the head,
//! the way back up, the measurements at each step and the summary at the end.
//! [`super::run_trial`] calls them in that order once per [`STEP_US`] of virtual time.

use fapstream_protocol::device::{ApplyOutcome, Handled, Mode};
use fapstream_protocol::message::{
    Body, FapFrame, Header, Hello, Identity, Message, PROTOCOL_VERSION, capabilities,
};
use fapstream_protocol::{FapMask, FapValues};

use super::ledger::{Ledger, Verdict};
use super::summary::{ChannelSummary, LatencyMs, OutageSummary, Trace, TrialSummary};
use super::{
    HELLO_RETRY_US, STEP_US, STREAM_TO_HEAD, STREAM_TO_HOST, TrialConfig, TrialError, TrialReport,
    host_session, link_bits, slew_bound_s,
};
use crate::head::Profile;
use crate::sim::head::{HeadEvent, SimHead};
use crate::sim::link::{Decoder, Delivery, Outage, SimLink};

/// What one disconnect of the link did to the head, each time µs after it began (or, for
/// `resumed`, after the link came back).
#[derive(Clone, Debug, Default)]
struct OutageWatch {
    tripped: Option<u64>,
    neutral: Option<u64>,
    actual_neutral: Option<u64>,
    resumed: Option<u64>,
    channel_neutral: Vec<Option<u64>>,
}

/// The host: its Hello, one sequence space per message type (`PROTOCOL.md` §2) and the
/// frame schedule.
struct Host {
    head_id: u8,
    fps: u64,
    hello: Hello,
    session: u32,
    hello_seq: u16,
    frame_seq: u16,
    frame_index: u64,
    next_hello_us: Option<u64>,
    device_hello_at: Option<u64>,
    rx: Decoder,
}

impl Host {
    fn new(profile: &Profile, config: &TrialConfig) -> Host {
        let session = host_session(config.seed);
        Host {
            head_id: profile.head_id,
            fps: u64::from(config.fps),
            hello: Hello {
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
            },
            session,
            hello_seq: 0,
            frame_seq: 0,
            frame_index: 0,
            next_hello_us: Some(0),
            device_hello_at: None,
            rx: Decoder::new(config.link.transport),
        }
    }

    fn header(head_id: u8, seq: &mut u16, t_us: u64) -> Header {
        let h = Header {
            head_id,
            seq: *seq,
            timestamp_us: t_us as u32,
            from_device: false,
        };
        *seq = seq.wrapping_add(1);
        h
    }

    /// The time of the next message the host sends and whether it is a Hello (a Hello is
    /// repeated until the head answers; frames follow at `fps`).
    fn next_due(&self) -> (u64, bool) {
        let frame_t = self.frame_index * 1_000_000 / self.fps;
        match self
            .next_hello_us
            .filter(|_| self.device_hello_at.is_none())
        {
            Some(h) if h <= frame_t => (h, true),
            _ => (frame_t, false),
        }
    }
}

/// What the host counted of the frames it sent and what the head applied.
#[derive(Default)]
struct Tally {
    frames_sent: u64,
    frames_decoded: u64,
    corrupted_decoded: u64,
    corrupted_applied: u64,
    stale_applied: u64,
    last_applied_index: Option<u64>,
    latencies: Vec<u64>,
    telemetry_received: u64,
}

/// Each channel's tracking error, commanded against actual, over every step.
struct Tracking {
    sq_err: Vec<f64>,
    max_err: Vec<f64>,
    samples: u64,
    commanded: Vec<f32>,
    /// Lowest and highest actual position of each channel.
    lowest: Vec<f32>,
    highest: Vec<f32>,
}

/// One running trial.
pub(super) struct Trial<'a> {
    profile: &'a Profile,
    config: &'a TrialConfig,
    head: SimHead,
    down: SimLink,
    up: SimLink,
    ledger: Ledger,
    host: Host,
    tally: Tally,
    tracking: Tracking,
    watches: Vec<OutageWatch>,
    last_trips: u32,
    trace: Trace,
    next_trace_us: u64,
    deliveries: Vec<Delivery>,
    events: Vec<HeadEvent>,
    replies: Vec<Message>,
    host_decoded: Vec<Result<Message, fapstream_protocol::Error>>,
}

/// The trace's fixed parts: channel names, ranges and the disconnects (ms).
fn empty_trace(profile: &Profile, config: &TrialConfig) -> Trace {
    let n = profile.channels.len();
    let range = |c: &crate::head::ChannelProfile| {
        let r = c.config.range;
        (r.min, r.neutral, r.max)
    };
    let outage = |o: &Outage| {
        let to = o
            .restore_at_us
            .unwrap_or(config.duration_us)
            .min(config.duration_us);
        (o.drop_at_us as f64 / 1e3, to as f64 / 1e3)
    };
    Trace {
        names: profile.channels.iter().map(|c| c.name.clone()).collect(),
        ranges: profile.channels.iter().map(range).collect(),
        commanded: vec![Vec::new(); n],
        actual: vec![Vec::new(); n],
        outages: config.link.outages.iter().map(outage).collect(),
        units: profile.units.clone(),
        ..Trace::default()
    }
}

impl<'a> Trial<'a> {
    /// A trial of `profile` at virtual time 0.
    pub(super) fn new(profile: &'a Profile, config: &'a TrialConfig) -> Result<Self, TrialError> {
        let n = profile.channels.len();
        let watch = OutageWatch {
            channel_neutral: vec![None; n],
            ..OutageWatch::default()
        };
        Ok(Trial {
            profile,
            config,
            head: SimHead::new(profile.clone(), config.link.transport)?,
            down: SimLink::new(config.link.clone(), config.seed, STREAM_TO_HEAD),
            up: SimLink::new(config.link.clone(), config.seed, STREAM_TO_HOST),
            ledger: Ledger::default(),
            host: Host::new(profile, config),
            tally: Tally::default(),
            tracking: Tracking {
                sq_err: vec![0.0; n],
                max_err: vec![0.0; n],
                samples: 0,
                commanded: vec![0.0; n],
                lowest: vec![f32::INFINITY; n],
                highest: vec![f32::NEG_INFINITY; n],
            },
            watches: vec![watch; config.link.outages.len()],
            last_trips: 0,
            trace: empty_trace(profile, config),
            next_trace_us: 0,
            deliveries: Vec::new(),
            events: Vec::new(),
            replies: Vec::new(),
            host_decoded: Vec::new(),
        })
    }

    /// Runs every step from 0 to the trial's duration.
    pub(super) fn run(
        mut self,
        frames: &mut dyn FnMut(u64) -> Result<FapValues, String>,
    ) -> Result<TrialReport, TrialError> {
        let mut now = 0u64;
        loop {
            self.send_due(now, frames)?;
            self.deliver_down(now);
            self.deliver_up(now)?;
            self.measure(now);
            if now >= self.config.duration_us {
                break;
            }
            now = (now + STEP_US).min(self.config.duration_us);
        }
        Ok(self.finish())
    }

    /// Host: Hello (until answered) and the frames due by `now`, in time order, each
    /// recorded in the ledger and offered to the link down.
    fn send_due(
        &mut self,
        now: u64,
        frames: &mut dyn FnMut(u64) -> Result<FapValues, String>,
    ) -> Result<(), TrialError> {
        loop {
            let (t, is_hello) = self.host.next_due();
            if t > now || t >= self.config.duration_us {
                return Ok(());
            }
            let host = &mut self.host;
            let message = if is_hello {
                host.next_hello_us = Some(t + HELLO_RETRY_US);
                let header = Host::header(host.head_id, &mut host.hello_seq, t);
                Message::new(header, Body::Hello(host.hello))
            } else {
                let values = frames(t).map_err(|message| TrialError::Frames {
                    t_ms: t as f64 / 1e3,
                    message,
                })?;
                let key_frame = host.frame_index.is_multiple_of(host.fps);
                host.frame_index += 1;
                self.tally.frames_sent += 1;
                let header = Host::header(host.head_id, &mut host.frame_seq, t);
                Message::new(header, Body::FapFrame(FapFrame { key_frame, values }))
            };
            self.ledger.record(&message, t);
            self.down.send(&message, t).map_err(TrialError::Encode)?;
        }
    }

    /// Host -> head: what the link delivers by `now`, handled by the head, then the head
    /// advanced to `now`; each message the head decoded is checked against the ledger.
    fn deliver_down(&mut self, now: u64) {
        self.deliveries.clear();
        self.down.poll(now, &mut self.deliveries);
        self.events.clear();
        self.replies.clear();
        for d in &self.deliveries {
            self.head.receive(d, &mut self.events, &mut self.replies);
        }
        self.head.advance(now, &mut self.replies);
        for ev in &self.events {
            if let HeadEvent::Decoded {
                message,
                handled,
                at_us,
            } = ev
            {
                let applied = matches!(**handled, Handled::Frame(ApplyOutcome::Applied));
                count_decoded(
                    &mut self.tally,
                    self.ledger.check(message),
                    message,
                    applied,
                    *at_us,
                );
                if applied {
                    note_resumed(&self.config.link.outages, &mut self.watches, *at_us);
                }
            }
        }
    }

    /// Head -> host: the head's replies sent up, and what arrives by `now` decoded by the
    /// host (Telemetry counted, the head's answer to this host's Hello noted).
    fn deliver_up(&mut self, now: u64) -> Result<(), TrialError> {
        for r in &self.replies {
            self.up.send(r, now).map_err(TrialError::Encode)?;
        }
        self.deliveries.clear();
        self.up.poll(now, &mut self.deliveries);
        for d in &self.deliveries {
            self.host_decoded.clear();
            self.host
                .rx
                .push(&d.payload, d.arrival_us, &mut self.host_decoded);
            for m in self.host_decoded.drain(..).flatten() {
                match m.body {
                    Body::Telemetry(_) => self.tally.telemetry_received += 1,
                    // The head's answer to this host's Hello (it also announces itself
                    // once at start-up, before it knows any session).
                    Body::Hello(h) if m.header.from_device && h.session == self.host.session => {
                        self.host.device_hello_at.get_or_insert(d.arrival_us);
                    }
                    _ => {}
                }
            }
        }
        Ok(())
    }

    /// Measurements at `now`: tracking error, what each disconnect did, the trace.
    fn measure(&mut self, now: u64) {
        let t = &mut self.tracking;
        for (c, p) in t.commanded.iter_mut().zip(self.head.commanded()) {
            *c = p;
        }
        for (i, a) in self.head.actual().enumerate() {
            let e = f64::from(t.commanded[i] - a);
            t.sq_err[i] += e * e;
            t.max_err[i] = t.max_err[i].max(e.abs());
            t.lowest[i] = t.lowest[i].min(a);
            t.highest[i] = t.highest[i].max(a);
        }
        t.samples += 1;
        self.watch_outages(now);
        if self.config.trace_interval_us > 0 && now >= self.next_trace_us {
            self.trace.t_ms.push(now as f64 / 1e3);
            for (i, a) in self.head.actual().enumerate() {
                self.trace.commanded[i].push(self.tracking.commanded[i]);
                self.trace.actual[i].push(a);
            }
            self.next_trace_us += self.config.trace_interval_us;
        }
    }

    /// During each disconnect covering `now`: when the watchdog tripped, and when the
    /// commanded (then also the actual) positions reached neutral.
    fn watch_outages(&mut self, now: u64) {
        let trips = self.head.core().counters().watchdog_trips;
        for (o, w) in self.config.link.outages.iter().zip(self.watches.iter_mut()) {
            if !o.covers(now) {
                continue;
            }
            let since = now - o.drop_at_us;
            if trips != self.last_trips && w.tripped.is_none() {
                w.tripped = Some(since);
            }
            if self.head.mode() == Mode::Following {
                continue;
            }
            let mut all = true;
            let mut all_actual = true;
            for (i, ch) in self.profile.channels.iter().enumerate() {
                let neutral = ch.config.range.neutral;
                let commanded = self.tracking.commanded[i];
                if (commanded - neutral).abs() <= 1e-3 * neutral.abs().max(1.0) {
                    w.channel_neutral[i].get_or_insert(since);
                } else {
                    all = false;
                }
                let actual = self.head.servos()[i].position();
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
        self.last_trips = trips;
    }

    /// The trial's summary and trace.
    fn finish(mut self) -> TrialReport {
        let outages = self.outage_summaries();
        let channels = self.channel_summaries();
        let config = self.config;
        let head = &self.head;
        let counters = head.core().counters();
        let down_stats = self.down.stats();
        let tally = &mut self.tally;
        let summary = TrialSummary {
            profile: self.profile.name.clone(),
            link: config.link.to_string(),
            seed: config.seed,
            duration_ms: ms(config.duration_us),
            fps: config.fps,
            frames_sent: tally.frames_sent,
            frames_dropped_at_sender: down_stats.fap_frames.dropped_at_sender,
            frames_lost: down_stats.fap_frames.lost,
            frames_lost_disconnected: down_stats.fap_frames.lost_disconnected,
            frames_damaged: down_stats.fap_frames.damaged,
            frames_decoded: tally.frames_decoded,
            frames_applied: u64::from(counters.frames_applied),
            applied_rate_hz: f64::from(counters.frames_applied) * 1e6
                / config.duration_us.max(1) as f64,
            frames_corrupted_detected: head.rejections().total(),
            rejections: head.rejections(),
            frames_corrupted_decoded: tally.corrupted_decoded,
            frames_corrupted_applied: tally.corrupted_applied,
            frames_stale_applied: tally.stale_applied,
            frames_stale_dropped: u64::from(counters.stale_dropped),
            frames_duplicate_dropped: u64::from(counters.duplicates_dropped),
            watchdog_trips: u64::from(counters.watchdog_trips),
            watchdog_timeout_ms: head.core().watchdog_timeout_us() as f64 / 1e3,
            time_to_neutral_ms: outages.first().and_then(|o| o.time_to_neutral_ms),
            resumed_after_ms: outages.first().and_then(|o| o.resumed_after_ms),
            latency_ms: LatencyMs::from_samples(&mut tally.latencies),
            telemetry_sent: head.telemetry_sent(),
            telemetry_received: tally.telemetry_received,
            device_hello_after_ms: self.host.device_hello_at.map(ms),
            channels_never_moved: channels
                .iter()
                .filter(|c| !c.moved)
                .map(|c| c.name.clone())
                .collect(),
            channels,
            outages,
            link_to_head: down_stats,
            link_to_host: self.up.stats(),
        };
        TrialReport {
            summary,
            trace: self.trace,
        }
    }

    fn outage_summaries(&self) -> Vec<OutageSummary> {
        let summary = |(o, w): (&Outage, &OutageWatch)| OutageSummary {
            drop_at_ms: ms(o.drop_at_us),
            restore_at_ms: o.restore_at_us.map(ms),
            watchdog_tripped_after_ms: w.tripped.map(ms),
            time_to_neutral_ms: w.neutral.map(ms),
            actual_time_to_neutral_ms: w.actual_neutral.map(ms),
            resumed_after_ms: w.resumed.map(ms),
        };
        self.config
            .link
            .outages
            .iter()
            .zip(&self.watches)
            .map(summary)
            .collect()
    }

    fn channel_summaries(&self) -> Vec<ChannelSummary> {
        let t = &self.tracking;
        let first = self.watches.first();
        let summary = |(i, c): (usize, &crate::head::ChannelProfile)| {
            let r = c.config.range;
            let l = c.config.limits;
            let travel = f64::from(t.highest[i] - t.lowest[i]).max(0.0);
            ChannelSummary {
                name: c.name.clone(),
                travel,
                moved: travel > f64::from(c.servo.dead_band.max(1.0)),
                rms_error: (t.sq_err[i] / t.samples.max(1) as f64).sqrt(),
                max_error: t.max_err[i],
                neutral_after_ms: first.and_then(|w| w.channel_neutral[i]).map(ms),
                slew_bound_ms: 1e3
                    * slew_bound_s(r.min, r.neutral, r.max, l.max_velocity, l.max_acceleration),
            }
        };
        self.profile
            .channels
            .iter()
            .enumerate()
            .map(summary)
            .collect()
    }
}

/// Counts one message the head decoded: corrupted (unlike anything sent under its number)
/// or genuine, and for an applied frame whether it was stale and how long it took.
fn count_decoded(
    tally: &mut Tally,
    verdict: Verdict,
    message: &Message,
    applied: bool,
    at_us: u64,
) {
    if verdict == Verdict::Corrupted {
        tally.corrupted_decoded += 1;
    }
    if !matches!(message.body, Body::FapFrame(_)) {
        return;
    }
    tally.frames_decoded += 1;
    if !applied {
        return;
    }
    match verdict {
        Verdict::Corrupted => tally.corrupted_applied += 1,
        Verdict::Genuine { index, sent_us } => {
            if tally.last_applied_index.is_some_and(|last| index <= last) {
                tally.stale_applied += 1;
            }
            tally.last_applied_index = Some(index);
            tally.latencies.push(at_us.saturating_sub(sent_us));
        }
    }
}

/// A frame applied at `at_us`: the first after a disconnect's end says how long the head
/// took to follow again.
fn note_resumed(outages: &[Outage], watches: &mut [OutageWatch], at_us: u64) {
    for (o, w) in outages.iter().zip(watches.iter_mut()) {
        if let Some(r) = o.restore_at_us
            && at_us >= r
            && w.resumed.is_none()
        {
            w.resumed = Some(at_us - r);
        }
    }
}

fn ms(us: u64) -> f64 {
    us as f64 / 1e3
}
