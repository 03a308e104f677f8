//! A simulated head on a `loopback` link endpoint: the link layer's in-process link with a
//! [`RealTimeSim`] (simulated faulty link + simulated head) on its far side.
//!
//! [`attach`] takes the device side ([`LoopbackPeer`]) of an endpoint of a [`LoopbackHub`] and
//! serves it from a worker thread owned by the returned [`LoopbackSim`]: messages the host
//! link sends cross the simulated link to the head; the head's Hello, Heartbeats and Telemetry
//! cross the simulated return link back to the host. Dropping the handle (or
//! [`LoopbackSim::stop`]) stops and joins the thread and detaches the peer. This is the link
//! adapter of the sim layer: the only place it touches `crate::link`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::Serialize;

mod address;

pub use address::{SimHeadAddress, SimHeadAddressError};

use crate::link::loopback::{LoopbackError, LoopbackHub, LoopbackPeer};
use crate::sink::SinkFigures;

use super::link::LinkSpec;
use super::realtime::{RealTimeSim, RealTimeSummary};
use super::trial::Trace;
use crate::head::{HeadOptions, Profile};

/// A simulated head's figures as its sink reports them (`stream`'s summary shows them under
/// the loopback sink, in the JSON as its `sim_head`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopbackHeadReport {
    /// The profile file.
    pub profile_path: String,
    /// Each channel's commanded position at the end (device units).
    pub positions: Vec<ChannelPosition>,
    /// The head and its simulated link.
    #[serde(flatten)]
    pub summary: RealTimeSummary,
}

/// One channel's position at the end.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelPosition {
    /// Channel name from the profile.
    pub name: String,
    /// Commanded position, device units.
    pub commanded: f32,
}

impl LoopbackHeadReport {
    /// The report of a head with channels `names` (profile order) loaded from
    /// `profile_path`, from its final `summary`.
    pub fn new(profile_path: String, names: &[String], summary: RealTimeSummary) -> Self {
        let positions = names
            .iter()
            .zip(summary.commanded.iter().copied())
            .map(|(name, commanded)| ChannelPosition {
                name: name.clone(),
                commanded,
            })
            .collect();
        LoopbackHeadReport {
            profile_path,
            positions,
            summary,
        }
    }
}

impl SinkFigures for LoopbackHeadReport {
    const KEY: &'static str = "sim_head";

    fn summary(&self) -> String {
        let s = &self.summary;
        let positions: Vec<String> = self
            .positions
            .iter()
            .map(|p| format!("{} {:.0}", p.name, p.commanded))
            .collect();
        format!(
            "simulated head {} ({}): {} frames in, {} applied, {} rejected, {} corrupted and {} stale applied, {} watchdog trips, {} Hellos answered, {} telemetry sent, latency p50 {:.2} ms; positions at the end: {}",
            s.profile,
            self.profile_path,
            s.frames_in,
            s.frames_applied,
            s.frames_corrupted_detected,
            s.frames_corrupted_applied,
            s.frames_stale_applied,
            s.watchdog_trips,
            s.hellos_answered,
            s.telemetry_sent,
            s.latency_ms.p50,
            positions.join(", ")
        )
    }
}

/// Time the head keeps serving after the host link's last message before its final report,
/// so the last frames (the neutral ones) cross the simulated link.
pub const SETTLE: Duration = Duration::from_millis(200);

/// How often a reporting head publishes its figures to the host link while it runs.
const REPORT_EVERY_US: u64 = 500_000;

/// Why a simulated head could not be attached.
#[derive(Debug, thiserror::Error)]
pub enum AttachError {
    /// The endpoint already has a peer.
    #[error(transparent)]
    Loopback(#[from] LoopbackError),
    /// The profile does not make a head.
    #[error(transparent)]
    Profile(#[from] crate::head::ProfileError),
    /// The worker thread could not start.
    #[error("starting the simulated head's thread: {0}")]
    Thread(std::io::Error),
}

/// A simulated head serving a loopback endpoint (see the module docs).
#[derive(Debug)]
pub struct LoopbackSim {
    started_at: Instant,
    stop: Arc<AtomicBool>,
    summary: Arc<Mutex<RealTimeSummary>>,
    trace: Option<Arc<Mutex<Trace>>>,
    thread: Option<JoinHandle<()>>,
}

impl LoopbackSim {
    /// The positions sampled so far by a head attached with [`attach_traced`] (`None` for
    /// the others); times are ms of the head's clock ([`LoopbackSim::started_at`]).
    pub fn trace(&self) -> Option<Trace> {
        let t = self.trace.as_ref()?;
        t.lock().ok().map(|t| t.clone())
    }

    /// The instant the head's clock reads 0 (to compare its clock mapping with the host's
    /// clock).
    pub fn started_at(&self) -> Instant {
        self.started_at
    }

    /// The figures so far (refreshed by the worker every 50 ms and at the end).
    pub fn summary(&self) -> RealTimeSummary {
        self.summary.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Stops the worker, detaches the peer and returns the final figures.
    pub fn stop(mut self) -> RealTimeSummary {
        self.shutdown();
        self.summary()
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            // A worker that panicked has nothing more to report; the last summary stands.
            let _ = t.join();
        }
    }
}

impl Drop for LoopbackSim {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Attaches a simulated head for `profile`, behind a simulated link behaving as `spec`
/// (seeded with `seed`), to endpoint `name` of `hub` (`default` for a bare `loopback`
/// address).
pub fn attach(
    hub: &LoopbackHub,
    name: &str,
    profile: Profile,
    spec: LinkSpec,
    seed: u64,
) -> Result<LoopbackSim, AttachError> {
    attach_with(hub, name, profile, spec, seed, HeadOptions::default())
}

/// [`attach`] with a head holding a signing key and / or running time sync
/// ([`HeadOptions`]). Messages cross as bytes both ways, so signatures reach the head's
/// verifier and the host's.
pub fn attach_with(
    hub: &LoopbackHub,
    name: &str,
    profile: Profile,
    spec: LinkSpec,
    seed: u64,
    options: HeadOptions,
) -> Result<LoopbackSim, AttachError> {
    let sim = RealTimeSim::with_options(profile, spec, seed, options)?;
    start(hub, name, sim, None, None)
}

/// [`attach`] for a head that reports to the host link's sink: its
/// [`LoopbackHeadReport`] (loaded from `profile_path`) is published through the endpoint
/// while it runs, and its final one [`SETTLE`] after the host link's last message, so the
/// sink's status (and `stream --json`'s `sinks[i].sim_head`) carries it.
pub fn attach_reporting(
    hub: &LoopbackHub,
    name: &str,
    profile: Profile,
    profile_path: String,
    spec: LinkSpec,
    seed: u64,
) -> Result<LoopbackSim, AttachError> {
    attach_reporting_with(hub, name, profile, profile_path, spec, seed, None)
}

/// [`attach_reporting`] that also samples every channel's commanded and actual position
/// every `every_us` µs of the head's clock, for [`LoopbackSim::trace`] (the trial plot's
/// [`Trace`], so [`crate::sim::plot`] draws it).
pub fn attach_traced(
    hub: &LoopbackHub,
    name: &str,
    profile: Profile,
    profile_path: String,
    spec: LinkSpec,
    seed: u64,
    every_us: u64,
) -> Result<LoopbackSim, AttachError> {
    attach_reporting_with(hub, name, profile, profile_path, spec, seed, Some(every_us))
}

/// [`attach_reporting`], tracing every `trace_every_us` µs when given.
fn attach_reporting_with(
    hub: &LoopbackHub,
    name: &str,
    profile: Profile,
    profile_path: String,
    spec: LinkSpec,
    seed: u64,
    trace_every_us: Option<u64>,
) -> Result<LoopbackSim, AttachError> {
    let reporter = Reporter::new(profile_path, &profile);
    let tracer = trace_every_us.map(|every_us| Tracer {
        every_us: every_us.max(1),
        next_us: 0,
        trace: Arc::new(Mutex::new(empty_trace(&profile))),
    });
    let sim = RealTimeSim::with_options(profile, spec, seed, HeadOptions::default())?;
    start(hub, name, sim, Some(reporter), tracer)
}

/// A trace of `profile`'s channels with no samples yet.
fn empty_trace(profile: &Profile) -> Trace {
    let n = profile.channels.len();
    Trace {
        names: profile.channels.iter().map(|c| c.name.clone()).collect(),
        ranges: (profile.channels.iter())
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
        units: profile.units.clone(),
        ..Trace::default()
    }
}

/// Samples a head's positions into a shared [`Trace`].
struct Tracer {
    every_us: u64,
    next_us: u64,
    trace: Arc<Mutex<Trace>>,
}

impl Tracer {
    /// Takes a sample when one is due at `now_us`.
    fn poll(&mut self, sim: &RealTimeSim, now_us: u64) {
        if now_us < self.next_us {
            return;
        }
        self.next_us = now_us + self.every_us;
        let Ok(mut t) = self.trace.lock() else { return };
        t.t_ms.push(now_us as f64 / 1e3);
        let head = sim.head();
        for (c, p) in t.commanded.iter_mut().zip(head.commanded()) {
            c.push(p);
        }
        for (a, p) in t.actual.iter_mut().zip(head.actual()) {
            a.push(p);
        }
    }
}

/// A head's report to the host link: the profile file and the channel names.
struct Reporter {
    profile_path: String,
    channels: Vec<String>,
    last_us: u64,
    /// When the host link was first seen finished.
    host_done_at: Option<Instant>,
    sent_final: bool,
}

impl Reporter {
    fn new(profile_path: String, profile: &Profile) -> Self {
        Reporter {
            profile_path,
            channels: profile.channels.iter().map(|c| c.name.clone()).collect(),
            last_us: 0,
            host_done_at: None,
            sent_final: false,
        }
    }

    fn report(&self, summary: RealTimeSummary) -> LoopbackHeadReport {
        LoopbackHeadReport::new(self.profile_path.clone(), &self.channels, summary)
    }

    /// Publishes every [`REPORT_EVERY_US`], and the final report once the host link has
    /// been finished for [`SETTLE`].
    fn poll(&mut self, peer: &LoopbackPeer, sim: &RealTimeSim, now_us: u64) {
        if self.sent_final {
            return;
        }
        if peer.host_finished() {
            let at = *self.host_done_at.get_or_insert_with(Instant::now);
            if at.elapsed() >= SETTLE {
                peer.publish_final(&self.report(sim.summary()));
                self.sent_final = true;
            }
        } else if now_us >= self.last_us + REPORT_EVERY_US {
            self.last_us = now_us;
            peer.publish(&self.report(sim.summary()));
        }
    }
}

/// Serves endpoint `name` of `hub` with `sim` from a worker thread (and reports through it
/// when `reporter` is given, samples positions when `tracer` is).
fn start(
    hub: &LoopbackHub,
    name: &str,
    mut sim: RealTimeSim,
    mut reporter: Option<Reporter>,
    mut tracer: Option<Tracer>,
) -> Result<LoopbackSim, AttachError> {
    let started_at = sim.started_at();
    let peer = hub.attach(name)?;
    if reporter.is_some() {
        peer.will_report();
    }
    let stop = Arc::new(AtomicBool::new(false));
    let summary = Arc::new(Mutex::new(sim.summary()));
    let trace = tracer.as_ref().map(|t| t.trace.clone());
    let thread = {
        let stop = stop.clone();
        let summary = summary.clone();
        std::thread::Builder::new()
            .name(format!("sim-loopback-{name}"))
            .spawn(move || {
                let mut out = Vec::new();
                let mut last_report = 0u64;
                while !stop.load(Ordering::Acquire) {
                    let now = sim.now_us();
                    let wait = sim.next_wakeup_us().saturating_sub(now).clamp(100, 10_000);
                    if let Some(bytes) = peer.recv_timeout(Duration::from_micros(wait)) {
                        // The bytes as the host link sent them (signature included) cross
                        // the simulated link; the head's receiver judges them.
                        let _ = sim.send_bytes_to_head(&bytes);
                    }
                    out.clear();
                    sim.poll_bytes(&mut out);
                    for m in &out {
                        // A full host queue loses the message, as a real link would.
                        let _ = peer.send(m);
                    }
                    let t = sim.now_us();
                    if t >= last_report + 50_000 {
                        last_report = t;
                        if let Ok(mut s) = summary.lock() {
                            *s = sim.summary();
                        }
                    }
                    if let Some(r) = reporter.as_mut() {
                        r.poll(&peer, &sim, t);
                    }
                    if let Some(tr) = tracer.as_mut() {
                        tr.poll(&sim, t);
                    }
                }
                if let Ok(mut s) = summary.lock() {
                    *s = sim.summary();
                }
            })
            .map_err(AttachError::Thread)?
    };
    Ok(LoopbackSim {
        started_at,
        stop,
        summary,
        trace,
        thread: Some(thread),
    })
}
