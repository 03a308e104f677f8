//! [`RealTimeSim`]: a simulated link pair and a [`SimHead`] driven by a monotonic clock, for
//! hosts that run in real time (the `loopback` link, the `sim --listen` bridge).
//!
//! The host side hands it the bytes of its messages exactly as it sent them, signature
//! included ([`RealTimeSim::send_bytes_to_head`]); they cross the simulated link to the head,
//! whose replies (its Hello, Telemetry; signed when it holds a key, [`HeadOptions::key`])
//! cross the simulated return link and come out of [`RealTimeSim::poll_bytes`] as the head
//! sent them. Each host message may name its link-level sender
//! ([`RealTimeSim::send_bytes_to_head_from`]; [`Source::PointToPoint`] otherwise), which the
//! head's sender binding takes; [`RealTimeSim::poll_addressed`] then says where each reply
//! goes (`PROTOCOL.md` §13.4). The caller owns the thread: it calls `poll_bytes` at least as often as
//! [`RealTimeSim::next_wakeup_us`] says. The `_at` variants take the time explicitly, so the
//! same code runs in virtual time in tests.

use std::time::Instant;

use fapstream_protocol::Error;
use fapstream_protocol::can::default_priority;
use fapstream_protocol::device::{ApplyOutcome, Handled, Source};
use fapstream_protocol::message::{Body, Message};
use serde::Serialize;

use super::head::{Addressed, HeadEvent, Rejections, SERVO_STEP_US, SimHead};
use super::link::{Decoder, Delivery, LinkSpec, LinkStats, SendOutcome, SimLink};
use super::trial::LatencyMs;
use super::trial::ledger::{Ledger, Verdict};
use crate::head::{HeadOptions, Profile, ProfileError};

/// What a real-time session did so far (the `sim --listen` JSON summary).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RealTimeSummary {
    /// Profile name.
    pub profile: String,
    /// The simulated link.
    pub link: String,
    /// Time since the start, ms.
    pub elapsed_ms: f64,
    /// Messages the host handed in.
    pub messages_in: u64,
    /// Of them, FapFrames (offered to the simulated link, whatever the head then made of
    /// them).
    pub frames_offered: u64,
    /// Stream messages for this head that passed the device core's checks (its Telemetry
    /// `frames_received`: not frames for another head, not ones failing authentication).
    pub frames_in: u64,
    /// FapFrames the device core applied.
    pub frames_applied: u64,
    /// Frames the head's receiver rejected.
    pub frames_corrupted_detected: u64,
    /// The rejections by cause.
    pub rejections: Rejections,
    /// Applied frames that differ from what the host handed in under their number. Measured.
    pub frames_corrupted_applied: u64,
    /// Applied frames not newer than the previously applied one in hand-in order. Measured.
    pub frames_stale_applied: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Host Hellos the head answered.
    pub hellos_answered: u64,
    /// Telemetry messages the head sent.
    pub telemetry_sent: u64,
    /// Messages that reached the host intact.
    pub messages_out: u64,
    /// Head mode now (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency stop).
    pub mode: u8,
    /// Commanded positions now.
    pub commanded: Vec<f32>,
    /// Actual positions now (the simulated servos'), channel order.
    pub actual: Vec<f32>,
    /// Messages the head rejected by signature checking (its `auth_rejected`, `PROTOCOL.md`
    /// §10.3).
    pub auth_rejected: u64,
    /// The head's clock mapping from time sync (`PROTOCOL.md` §11.1), if it holds one:
    /// device clock minus host clock, µs mod 2^32.
    pub clock_offset_us: Option<u32>,
    /// The round trip of that mapping's reference sample, µs (its offset is good to half).
    pub clock_rtt_us: Option<u32>,
    /// Latency from hand-in to application.
    pub latency_ms: LatencyMs,
    /// Host to head counters.
    pub link_to_head: LinkStats,
    /// Head to host counters.
    pub link_to_host: LinkStats,
}

/// The bytes of a message the head sent that reached the host's end of the simulated link,
/// and the host end it is for (`None`: the head has bound no host yet).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Outgoing {
    /// The message as the head sent it (signed when it holds a key).
    pub bytes: Vec<u8>,
    /// Where it goes: the sender of the message it answers, or the head's reply address.
    pub to: Option<Source>,
}

/// A simulated link pair and head on a clock (see the module docs).
#[derive(Debug)]
pub struct RealTimeSim {
    start: Instant,
    down: SimLink,
    up: SimLink,
    head: SimHead,
    host_rx: Decoder,
    ledger: Ledger,
    last_applied_index: Option<u64>,
    latencies: Vec<u64>,
    summary: RealTimeSummary,
    last_us: u64,
    deliveries: Vec<Delivery>,
    events: Vec<HeadEvent>,
    replies: Vec<Addressed>,
    decoded: Vec<Result<(Message, Vec<u8>), Error>>,
    outbox: Vec<Outgoing>,
}

impl RealTimeSim {
    /// A head for `profile` behind `spec` (both directions), seeded with `seed`; its clock
    /// starts now.
    pub fn new(profile: Profile, spec: LinkSpec, seed: u64) -> Result<RealTimeSim, ProfileError> {
        RealTimeSim::with_options(profile, spec, seed, HeadOptions::default())
    }

    /// [`RealTimeSim::new`] with a head holding a signing key and / or running time sync.
    pub fn with_options(
        profile: Profile,
        spec: LinkSpec,
        seed: u64,
        options: HeadOptions,
    ) -> Result<RealTimeSim, ProfileError> {
        let transport = spec.transport;
        let summary = RealTimeSummary {
            profile: profile.name.clone(),
            link: spec.to_string(),
            ..RealTimeSummary::default()
        };
        Ok(RealTimeSim {
            start: Instant::now(),
            down: SimLink::new(spec.clone(), seed, 1),
            up: SimLink::new(spec, seed, 2),
            head: SimHead::with_options(profile, transport, options)?,
            host_rx: Decoder::new(transport),
            ledger: Ledger::default(),
            last_applied_index: None,
            latencies: Vec::new(),
            summary,
            last_us: 0,
            deliveries: Vec::new(),
            events: Vec::new(),
            replies: Vec::new(),
            decoded: Vec::new(),
            outbox: Vec::new(),
        })
    }

    /// µs since the start on the monotonic clock (never less than the last time used).
    pub fn now_us(&self) -> u64 {
        (self.start.elapsed().as_micros() as u64).max(self.last_us)
    }

    /// The head.
    pub fn head(&self) -> &SimHead {
        &self.head
    }

    /// The instant this simulator's clock (and so the head's) reads 0.
    pub fn started_at(&self) -> Instant {
        self.start
    }

    /// Hands the bytes of a host message (as the host sent them, signature included) to the
    /// link now.
    pub fn send_bytes_to_head(&mut self, bytes: &[u8]) -> Result<SendOutcome, Error> {
        let now = self.now_us();
        self.send_bytes_to_head_at(bytes, now)
    }

    /// [`RealTimeSim::send_bytes_to_head`] for a message from `source` (the real link's
    /// sender, for the head's sender binding).
    pub fn send_bytes_to_head_from(
        &mut self,
        bytes: &[u8],
        source: Source,
    ) -> Result<SendOutcome, Error> {
        let now = self.now_us();
        self.send_bytes_to_head_from_at(bytes, source, now)
    }

    /// [`RealTimeSim::send_bytes_to_head`] at `t_us` (not before the last call's time). Bytes
    /// that do not decode still cross the link (the head's receiver counts them).
    pub fn send_bytes_to_head_at(&mut self, bytes: &[u8], t_us: u64) -> Result<SendOutcome, Error> {
        self.send_bytes_to_head_from_at(bytes, Source::PointToPoint, t_us)
    }

    /// [`RealTimeSim::send_bytes_to_head_from`] at `t_us` (not before the last call's time).
    pub fn send_bytes_to_head_from_at(
        &mut self,
        bytes: &[u8],
        source: Source,
        t_us: u64,
    ) -> Result<SendOutcome, Error> {
        let t = t_us.max(self.last_us);
        self.advance_to(t);
        self.summary.messages_in += 1;
        let (is_frame, priority) = match Message::decode(bytes) {
            Ok(msg) => {
                self.ledger.record(&msg, t);
                let is_frame = matches!(msg.body, Body::FapFrame(_));
                (is_frame, default_priority(&msg.body))
            }
            Err(_) => (false, 7),
        };
        if is_frame {
            self.summary.frames_offered += 1;
        }
        self.down
            .send_bytes_for(bytes, is_frame, priority, Some(source), t)
    }

    /// Advances everything to now; the bytes of the messages that reached the host, as the
    /// head sent them (signed when it holds a key), are pushed to `out`.
    pub fn poll_bytes(&mut self, out: &mut Vec<Vec<u8>>) {
        let now = self.now_us();
        self.poll_bytes_at(now, out);
    }

    /// [`RealTimeSim::poll_bytes`] at `t_us`.
    pub fn poll_bytes_at(&mut self, t_us: u64, out: &mut Vec<Vec<u8>>) {
        self.advance_to(t_us);
        out.extend(self.outbox.drain(..).map(|o| o.bytes));
    }

    /// [`RealTimeSim::poll_bytes`], each message with the host end it goes to.
    pub fn poll_addressed(&mut self, out: &mut Vec<Outgoing>) {
        let now = self.now_us();
        self.poll_addressed_at(now, out);
    }

    /// [`RealTimeSim::poll_addressed`] at `t_us`.
    pub fn poll_addressed_at(&mut self, t_us: u64, out: &mut Vec<Outgoing>) {
        self.advance_to(t_us);
        out.append(&mut self.outbox);
    }

    /// Advances everything to `t_us`, keeping what reaches the host for the next poll.
    fn advance_to(&mut self, t_us: u64) {
        let t = t_us.max(self.last_us);
        self.last_us = t;
        self.deliveries.clear();
        self.down.poll(t, &mut self.deliveries);
        self.events.clear();
        for d in &self.deliveries {
            self.head
                .receive_addressed(d, &mut self.events, &mut self.replies);
        }
        self.head.advance_addressed(t, &mut self.replies);
        for ev in &self.events {
            let HeadEvent::Decoded {
                message,
                handled,
                at_us,
            } = ev
            else {
                continue;
            };
            if matches!(**handled, Handled::Hello { .. }) {
                self.summary.hellos_answered += 1;
            }
            if !matches!(**handled, Handled::Frame(ApplyOutcome::Applied)) {
                continue;
            }
            match self.ledger.check(message) {
                Verdict::Corrupted => self.summary.frames_corrupted_applied += 1,
                Verdict::Genuine { index, sent_us } => {
                    if self.last_applied_index.is_some_and(|last| index <= last) {
                        self.summary.frames_stale_applied += 1;
                    }
                    self.last_applied_index = Some(index);
                    if self.latencies.len() < 1_000_000 {
                        self.latencies.push(at_us.saturating_sub(sent_us));
                    }
                }
            }
        }
        let mut replies = std::mem::take(&mut self.replies);
        for r in replies.drain(..) {
            // Replies are built by the head from valid values; encoding (and signing, whose
            // timestamps last until 2104) cannot fail.
            if let Ok(bytes) = self.head.encode_reply(&r.message) {
                let body = &r.message.body;
                let is_frame = matches!(body, Body::FapFrame(_));
                let priority = default_priority(body);
                let _ = self.up.send_bytes_for(&bytes, is_frame, priority, r.to, t);
            }
        }
        self.replies = replies;
        self.deliveries.clear();
        self.up.poll(t, &mut self.deliveries);
        for d in &self.deliveries {
            self.decoded.clear();
            self.host_rx
                .push_with_bytes(&d.payload, d.arrival_us, &mut self.decoded);
            for (_, bytes) in self.decoded.drain(..).flatten() {
                self.summary.messages_out += 1;
                self.outbox.push(Outgoing { bytes, to: d.peer });
            }
        }
    }

    /// When `poll_bytes` should run next, µs on this clock: the next arrival or transmission on
    /// either link, and at least every servo step.
    pub fn next_wakeup_us(&self) -> u64 {
        let step = self.last_us + SERVO_STEP_US;
        [self.down.next_event_us(), self.up.next_event_us()]
            .into_iter()
            .flatten()
            .fold(step, u64::min)
    }

    /// The figures so far.
    pub fn summary(&self) -> RealTimeSummary {
        let mut s = self.summary.clone();
        // The device core's own counters (its Telemetry), not a second set: frames in are
        // the stream messages for this head that passed the core's checks.
        let counters = self.head.device().counters();
        s.frames_in = u64::from(counters.frames_received);
        s.elapsed_ms = self.last_us as f64 / 1e3;
        s.frames_applied = u64::from(counters.frames_applied);
        s.watchdog_trips = u64::from(counters.watchdog_trips);
        s.rejections = self.head.rejections();
        s.frames_corrupted_detected = s.rejections.total();
        s.telemetry_sent = self.head.telemetry_sent();
        s.mode = self.head.mode().as_u8();
        s.commanded = self.head.commanded().collect();
        s.actual = self.head.actual().collect();
        s.latency_ms = LatencyMs::from_samples(&mut self.latencies.clone());
        s.auth_rejected = u64::from(counters.auth_rejected);
        let map = self.head.device().clock_map(self.last_us);
        s.clock_offset_us = map.map(|m| m.offset_at(self.last_us));
        s.clock_rtt_us = map.map(|m| m.rtt_us);
        s.link_to_head = self.down.stats();
        s.link_to_host = self.up.stats();
        s
    }
}
