//! A simulated head on a `loopback` link endpoint: the link layer's in-process link with a
//! [`RealTimeSim`] (simulated faulty link + simulated head) on its far side.
//!
//! [`attach`] takes the device side ([`LoopbackPeer`](crate::link::loopback::LoopbackPeer)) of an endpoint of a [`LoopbackHub`] and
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

use crate::link::loopback::{LoopbackError, LoopbackHub};

use super::link::LinkSpec;
use super::realtime::{RealTimeSim, RealTimeSummary};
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
    thread: Option<JoinHandle<()>>,
}

impl LoopbackSim {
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
    let mut sim = RealTimeSim::with_options(profile, spec, seed, options)?;
    let started_at = sim.started_at();
    let peer = hub.attach(name)?;
    let stop = Arc::new(AtomicBool::new(false));
    let summary = Arc::new(Mutex::new(sim.summary()));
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
        thread: Some(thread),
    })
}
