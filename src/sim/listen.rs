//! [`Listener`]: a simulated head on a real link, for a real host (another fapstream
//! process, or firmware test tools) to talk to; the library behind `fapstream sim --listen`.
//!
//! The bridge reads the device end of a real link ([`crate::link::listen::DeviceEnd`]: the
//! host's UDP, serial and CAN implementations turned round), whose receivers check the
//! framing, and hands the bytes of every whole message, exactly as the host sent them (a
//! signature covers the bytes, `PROTOCOL.md` §10), with its sender, to a [`RealTimeSim`]: a
//! simulated link (perfect by default) in front of a simulated head running the firmware's
//! device core. A UDP datagram the real receiver rejects is handed on too, so the head's
//! receiver counts it (`crc_errors`). What the head sends back (its Hello in answer to the
//! host's, Telemetry at the profile's rate; signed when it holds a key) crosses the simulated
//! return link and is written to the real link as sent: an answer to the sender of the
//! message it answers, the rest to the head's reply address, which only the device core's
//! sender binding moves (`PROTOCOL.md` §13.4; a datagram from anyone else moves nothing).
//! The bridge runs on the caller's thread, in a current-thread tokio runtime of its own,
//! until a stop flag or a duration. A message bus (`zenoh://`) is a [`BusEnd`] instead
//! ([`Listener::on_bus`]): it says who sent each message, and everything the head sends
//! is published for its hosts.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use fapstream_protocol::device::Source;

use super::link::LinkSpec;
use super::realtime::{Outgoing, RealTimeSim, RealTimeSummary};
use crate::head::{HeadOptions, Profile, ProfileError};
use crate::link::listen::{Arrival, DeviceEnd, ListenAddress, Peer};
use crate::link::{DropReason, Incoming, LinkError, Sent};

/// After a stop, how long the link must be quiet before the summary is read, in steps of
/// [`DRAIN_STEP`], and the bound on that drain.
const DRAIN_QUIET: Duration = Duration::from_millis(20);
const DRAIN_STEP: Duration = Duration::from_millis(2);
const DRAIN_LIMIT: Duration = Duration::from_millis(500);
/// Most messages taken in one step, so the head's replies go out under a flood.
const MAX_MESSAGES_PER_STEP: usize = 64;
/// How often the status callback runs.
const STATUS_EVERY: Duration = Duration::from_millis(250);

/// Counters of the real link.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RealLinkStats {
    /// The address listened on.
    pub listen: String,
    /// Messages received whole from the real link (their bytes handed to the head, whose
    /// receiver and signature check judge them).
    pub messages_received: u64,
    /// Frames, datagrams or transfers the real link's receiver rejected (rejected UDP
    /// datagrams are handed to the head all the same, whose receiver counts them again).
    pub rejected: u64,
    /// Things the link noticed that are not messages (CAN error frames, bus-off).
    pub notices: u64,
    /// Messages written back to the real link.
    pub messages_sent: u64,
    /// Write errors on the real link (and messages it dropped).
    pub write_errors: u64,
    /// The UDP address the head last wrote to.
    pub peer: Option<String>,
}

/// The bridge's figures: the real link's and the simulated link and head's.
#[derive(Clone, Debug, Serialize)]
pub struct ListenSummary {
    /// The real link.
    pub real_link: RealLinkStats,
    /// The simulated link and head.
    #[serde(flatten)]
    pub sim: RealTimeSummary,
}

/// The live status line of a listening head (what `sim --listen` redraws on a terminal).
pub fn status_line(link: &RealLinkStats, sim: &RealTimeSim) -> String {
    let s = sim.summary();
    format!(
        "{:7.1} s  in {}  applied {}  rejected {}  auth rejected {}  watchdog {}  mode {}  telemetry {}",
        s.elapsed_ms / 1e3,
        link.messages_received,
        s.frames_applied,
        s.frames_corrupted_detected + link.rejected,
        s.auth_rejected,
        s.watchdog_trips,
        s.mode,
        s.telemetry_sent
    )
}

impl ListenSummary {
    /// The summary as one line of text (what `sim --listen` prints without `--json`).
    pub fn text_line(&self) -> String {
        let s = &self.sim;
        format!(
            "sim: {:.1} s, {} messages in ({} frames), {} applied, {} rejected by the head ({} by signature), {} corrupted and {} stale applied, {} watchdog trips, {} Hellos answered, {} telemetry sent, clock {}",
            s.elapsed_ms / 1e3,
            self.real_link.messages_received,
            s.frames_in,
            s.frames_applied,
            s.frames_corrupted_detected,
            s.auth_rejected,
            s.frames_corrupted_applied,
            s.frames_stale_applied,
            s.watchdog_trips,
            s.hellos_answered,
            s.telemetry_sent,
            match (s.clock_offset_us, s.clock_rtt_us) {
                (Some(o), Some(r)) => format!("offset {o} us (rtt {r} us)"),
                _ => "not synchronised".to_string(),
            }
        )
    }
}

/// Why the bridge could not start or stopped early.
#[derive(Debug, thiserror::Error)]
pub enum ListenError {
    /// The profile does not make a head.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The real link failed (could not be opened, or was lost).
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The bridge's runtime could not start.
    #[error("starting the listener's I/O runtime: {0}")]
    Runtime(std::io::Error),
}

/// What a [`Listener`] is made of.
#[derive(Clone, Debug)]
pub struct ListenConfig {
    /// Where to listen.
    pub address: ListenAddress,
    /// The address as given (shown in the summary).
    pub shown: String,
    /// The head's calibration.
    pub profile: Profile,
    /// Faults between the real link and the head.
    pub spec: LinkSpec,
    /// Seed of the simulated link.
    pub seed: u64,
    /// Signing key and time sync.
    pub options: HeadOptions,
}

/// The device end of a message bus (`zenoh://`), for [`Listener::on_bus`]: synchronous (a
/// bus has threads of its own); replies are published, not addressed.
pub trait BusEnd: Send + std::fmt::Debug {
    /// Waits up to `wait` for the next message: its bytes, as sent, and its sender.
    fn recv(&mut self, wait: Duration) -> Option<(Vec<u8>, Source)>;
    /// Publishes the bytes of one message the head sent; `false` if it could not.
    fn send(&mut self, bytes: &[u8]) -> bool;
}

/// Where the listener's messages come from.
#[derive(Debug)]
enum End {
    Link(DeviceEnd),
    Bus(Box<dyn BusEnd>),
}

/// A simulated head listening on a real link (see the module docs).
pub struct Listener {
    runtime: tokio::runtime::Runtime,
    end: End,
    sim: RealTimeSim,
    stats: RealLinkStats,
    incoming: Vec<(Vec<u8>, Source)>,
    outgoing: Vec<Outgoing>,
}

impl std::fmt::Debug for Listener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Listener")
            .field("end", &self.end)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Listener {
    /// Builds the head and opens the real link (the head's clock starts now).
    pub fn open(config: ListenConfig) -> Result<Listener, ListenError> {
        let c = config;
        let sim = RealTimeSim::with_options(c.profile, c.spec, c.seed, c.options)?;
        let runtime = runtime()?;
        let end = End::Link(runtime.block_on(DeviceEnd::open(&c.address))?);
        Ok(Listener::with(runtime, end, sim, c.shown))
    }

    /// Builds the head (as [`Listener::open`] does, from the same parts of a [`ListenConfig`])
    /// on a message bus's device end, shown as `shown`.
    pub fn on_bus(
        end: Box<dyn BusEnd>,
        shown: String,
        profile: Profile,
        spec: LinkSpec,
        seed: u64,
        options: HeadOptions,
    ) -> Result<Listener, ListenError> {
        let sim = RealTimeSim::with_options(profile, spec, seed, options)?;
        Ok(Listener::with(runtime()?, End::Bus(end), sim, shown))
    }

    fn with(runtime: tokio::runtime::Runtime, end: End, sim: RealTimeSim, shown: String) -> Self {
        Listener {
            runtime,
            end,
            sim,
            stats: RealLinkStats {
                listen: shown,
                ..RealLinkStats::default()
            },
            incoming: Vec::new(),
            outgoing: Vec::new(),
        }
    }

    /// The simulated link and head.
    pub fn sim(&self) -> &RealTimeSim {
        &self.sim
    }

    /// The real link's counters so far.
    pub fn link_stats(&self) -> &RealLinkStats {
        &self.stats
    }

    /// Runs until `stop` is set or `duration` has passed, calling `status` about every
    /// 250 ms; then takes in what the host sent just before (its neutral frames at
    /// shutdown) until the link has been quiet for a few ms (bounded), so the summary
    /// counts it.
    pub fn run(
        &mut self,
        stop: &AtomicBool,
        duration: Option<Duration>,
        mut status: impl FnMut(&RealLinkStats, &RealTimeSummary),
    ) -> Result<ListenSummary, ListenError> {
        self.run_watched(stop, duration, STATUS_EVERY, |stats, sim| {
            status(stats, &sim.summary());
        })
    }

    /// As [`Listener::run`], calling `watch` with the real link's counters and the head
    /// about every `every` (at least every 200 µs of waiting; `sim --view` reads the
    /// head's held FAPs this way).
    pub fn run_watched(
        &mut self,
        stop: &AtomicBool,
        duration: Option<Duration>,
        every: Duration,
        mut watch: impl FnMut(&RealLinkStats, &RealTimeSim),
    ) -> Result<ListenSummary, ListenError> {
        let start = Instant::now();
        let mut last_status = Instant::now();
        while !stop.load(Ordering::Relaxed) && duration.is_none_or(|d| start.elapsed() < d) {
            let now = self.sim.now_us();
            let wait = self
                .sim
                .next_wakeup_us()
                .saturating_sub(now)
                .clamp(200, 20_000);
            self.step(Duration::from_micros(wait))?;
            if last_status.elapsed() >= every {
                last_status = Instant::now();
                watch(&self.stats, &self.sim);
            }
        }
        let settle_until = Instant::now() + DRAIN_LIMIT;
        let mut quiet = Duration::ZERO;
        while quiet < DRAIN_QUIET && Instant::now() < settle_until {
            if self.step(DRAIN_STEP)? == 0 {
                quiet += DRAIN_STEP;
            } else {
                quiet = Duration::ZERO;
            }
        }
        Ok(self.summary())
    }

    /// The figures so far.
    pub fn summary(&self) -> ListenSummary {
        ListenSummary {
            real_link: self.stats.clone(),
            sim: self.sim.summary(),
        }
    }

    /// Waits up to `wait` for messages from the host and hands them to the simulated link,
    /// then writes what reached the host's end of it; returns how many messages came in.
    fn step(&mut self, wait: Duration) -> Result<usize, ListenError> {
        self.incoming.clear();
        let Listener {
            runtime,
            end,
            stats,
            incoming,
            ..
        } = self;
        match end {
            End::Link(end) => runtime.block_on(receive(end, wait, incoming, stats))?,
            End::Bus(bus) => receive_bus(bus.as_mut(), wait, incoming, stats),
        }
        for (bytes, source) in &self.incoming {
            // The simulated link carries any bytes the real one delivered; should it refuse
            // some, they are lost as on a real link.
            let _ = self.sim.send_bytes_to_head_from(bytes, *source);
        }
        self.outgoing.clear();
        self.sim.poll_addressed(&mut self.outgoing);
        let Listener {
            runtime,
            end,
            stats,
            outgoing,
            ..
        } = self;
        let end = match end {
            End::Link(end) => end,
            End::Bus(bus) => {
                // Published for the hosts; nothing goes out before a host has been heard.
                for m in outgoing.iter().filter(|m| m.to.is_some()) {
                    if bus.send(&m.bytes) {
                        stats.messages_sent += 1;
                    } else {
                        stats.write_errors += 1;
                    }
                }
                return Ok(self.incoming.len());
            }
        };
        runtime.block_on(async {
            for m in outgoing.iter() {
                let to = m.to.and_then(Peer::from_source);
                match end.send_to(&m.bytes, to).await {
                    Ok(Sent::Wire(_)) => {
                        stats.messages_sent += 1;
                        if let Some(Peer::Udp(to)) = to {
                            stats.peer = Some(to.to_string());
                        }
                    }
                    // Nobody to answer yet (UDP before the first message).
                    Ok(Sent::Dropped(DropReason::NoPeer)) => {}
                    Ok(Sent::Dropped(_)) | Err(_) => stats.write_errors += 1,
                }
            }
        });
        Ok(self.incoming.len())
    }
}

/// The bridge's current-thread runtime.
fn runtime() -> Result<tokio::runtime::Runtime, ListenError> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(ListenError::Runtime)
}

/// [`receive`] on a bus: whole messages only (the bus carries them as published).
fn receive_bus(
    bus: &mut dyn BusEnd,
    wait: Duration,
    out: &mut Vec<(Vec<u8>, Source)>,
    stats: &mut RealLinkStats,
) {
    let mut budget = wait.max(Duration::from_micros(200));
    for _ in 0..MAX_MESSAGES_PER_STEP {
        let Some(message) = bus.recv(budget) else {
            return;
        };
        stats.messages_received += 1;
        out.push(message);
        budget = Duration::ZERO;
    }
}

/// Takes the messages that arrive within `wait` (after the first, whatever is waiting
/// already; at most [`MAX_MESSAGES_PER_STEP`]): whole ones' bytes and senders to `out`, and
/// rejected UDP datagrams' too, for the head's receiver to count; the rest counted.
async fn receive(
    end: &mut DeviceEnd,
    wait: Duration,
    out: &mut Vec<(Vec<u8>, Source)>,
    stats: &mut RealLinkStats,
) -> Result<(), LinkError> {
    let wait = wait.max(Duration::from_micros(200));
    let mut budget = wait;
    for _ in 0..MAX_MESSAGES_PER_STEP {
        let Arrival {
            incoming,
            peer,
            rejected_bytes,
        } = match tokio::time::timeout(budget, end.recv()).await {
            Ok(r) => r?,
            Err(_) => return Ok(()),
        };
        let source = peer.map_or(Source::PointToPoint, |p| p.source());
        match incoming {
            Incoming::Received(_, raw) => {
                stats.messages_received += 1;
                out.push((raw.as_bytes().to_vec(), source));
            }
            // Links at the device end always keep the bytes; a message without them
            // cannot be checked as the device checks, so it is refused.
            Incoming::Message(_) => stats.rejected += 1,
            Incoming::Rejected(_) => {
                stats.rejected += 1;
                if let Some(bytes) = rejected_bytes {
                    out.push((bytes, source));
                }
            }
            Incoming::Notice(_) => stats.notices += 1,
        }
        // Then only what is already waiting.
        budget = Duration::from_micros(50);
    }
    Ok(())
}
