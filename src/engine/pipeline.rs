//! [`Pipeline`]: the clock thread, one bounded channel per sink, and the sinks' workers.
//!
//! ```text
//!                 +-> bounded channel -> sink worker (udp://...)
//! clock thread ---+-> bounded channel -> sink worker (file://x.fap)
//!  (FrameSource)  +-> bounded channel -> sink worker (loopback)
//! ```
//!
//! Sinks are opened by address through a [`SinkRegistry`] (the engine never names a
//! concrete link). Every tick the clock thread reads the operator's lane (an emergency stop,
//! a neutral stop or a resume: applied before anything queued), polls its command channel
//! and then each client's queue (one command per client, `lanes.rs`) without blocking,
//! asks its [`FrameSource`] for the frame due at the tick's deadline, and pushes a copy into
//! every sink's channel with `try_send`. When a channel is full (its worker is slow, blocked
//! or dead) the clock pops the oldest queued frame through its own clone of the receiver and
//! queues the new one, counting the replacement: the newest frame wins and the clock never
//! waits on a sink. The clock thread does no I/O and, after its first tick, no allocation.
//!
//! A stop request (a [`StopHandle`], `Ctrl-C` in the binary, the control port's `stop`, or the
//! end of `duration`) fades a performing face to neutral over
//! [`EngineConfig::stop_fade`], sends that last neutral frame, ends the clock thread, and then
//! shuts every sink down ([`crate::sink::SinkHandle::shutdown`]: queued frames sent, heads
//! sent to neutral, files closed complete).

use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError};
use fapstream_protocol::{FapMask, FapValues};

use super::clock::{ClockConfig, ThreadSetup, Ticker, now_ns, prepare_clock_thread};
use super::lanes::{ClientQueues, EngineCommand, OperatorLane, OperatorSeen};
use super::performer::PerformerCommand;
use super::source::FrameSource;
use super::stats::{ClockCounters, ClockStatus, EngineStatus, LaneCounters};
use crate::sink::{
    HeadCommand, OutFrame, SinkError, SinkHandle, SinkRegistry, SinkStatus, StreamInfo,
};

/// How the pipeline runs.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineConfig {
    /// The clock.
    pub clock: ClockConfig,
    /// Frames each sink's channel holds (>= 1) before the oldest is replaced.
    pub queue_depth: usize,
    /// A key frame at least this often (PROTOCOL.md §5.3: at least once per second); every
    /// mask change is a key frame as well. Sinks add their own after a reconnect.
    pub key_interval: Duration,
    /// Stop after this much stream time (None: until stopped or the source ends).
    pub duration: Option<Duration>,
    /// On a stop, a performing face fades to neutral over this long before the last frame.
    pub stop_fade: Duration,
    /// The stream's name (the `.fap` header's name field).
    pub name: String,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            clock: ClockConfig::default(),
            queue_depth: 4,
            key_interval: Duration::from_secs(1),
            duration: None,
            stop_fade: Duration::from_millis(300),
            name: "fapstream".to_string(),
        }
    }
}

/// Why the pipeline could not start.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The configuration is invalid.
    #[error("{0}")]
    Config(String),
    /// A sink could not be created or opened (the ones already opened were shut down).
    #[error(transparent)]
    Sink(#[from] SinkError),
    /// The clock thread could not be started.
    #[error("starting the clock thread")]
    Thread(#[from] std::io::Error),
}

/// Commands the clock thread takes per tick at most (the rest wait for the next tick).
const COMMANDS_PER_TICK: usize = 8;
/// Capacity of the clock's command channel.
pub(crate) const COMMAND_QUEUE: usize = 64;

struct Lane {
    tx: Sender<OutFrame>,
    rx: Receiver<OutFrame>,
    counters: Arc<LaneCounters>,
}

impl Lane {
    /// Queues `frame`; when full, replaces the oldest queued frame. Never blocks.
    #[inline]
    fn push(&self, frame: OutFrame) {
        self.counters.offered.fetch_add(1, Relaxed);
        match self.tx.try_send(frame) {
            Ok(()) => {}
            Err(TrySendError::Full(frame)) => {
                if self.rx.try_recv().is_ok() {
                    self.counters.replaced.fetch_add(1, Relaxed);
                }
                if self.tx.try_send(frame).is_err() {
                    self.counters.rejected.fetch_add(1, Relaxed);
                }
            }
            Err(TrySendError::Disconnected(_)) => {
                self.counters.rejected.fetch_add(1, Relaxed);
            }
        }
    }
}

/// State shared by the pipeline, its controller and status readers.
pub(crate) struct Shared {
    pub(crate) clock: ClockCounters,
    pub(crate) stop: AtomicBool,
    pub(crate) rate_hz: f64,
    pub(crate) thread: Mutex<ThreadSetup>,
    /// One bounded command queue per client (the control port's), besides `commands`.
    pub(crate) clients: ClientQueues,
    /// The operator's stop and resume, read first every tick.
    pub(crate) operator: OperatorLane,
    sinks: Mutex<Vec<(Arc<LaneCounters>, SinkSlot)>>,
}

enum SinkSlot {
    Running(SinkHandle),
    Finished(Box<SinkStatus>),
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Shared {
    pub(crate) fn status(&self) -> EngineStatus {
        let clock = ClockStatus::of(&self.clock, self.rate_hz, &lock(&self.thread));
        let sinks = lock(&self.sinks)
            .iter()
            .map(|(lane, slot)| {
                let mut status = match slot {
                    SinkSlot::Running(h) => h.stats(),
                    SinkSlot::Finished(s) => (**s).clone(),
                };
                status.channel = lane.status();
                status
            })
            .collect();
        EngineStatus {
            clock,
            sinks,
            performer: None,
        }
    }

    /// Sends `command` to every running sink with a device; one result per such sink.
    pub(crate) fn device_command(
        &self,
        command: HeadCommand,
    ) -> Vec<(String, Result<(), SinkError>)> {
        self.sink_handles(|handles| {
            handles
                .iter()
                .filter(|h| h.supports_commands())
                .map(|h| (h.address().to_string(), h.command(command)))
                .collect()
        })
    }

    pub(crate) fn sink_handles<R>(&self, f: impl FnOnce(&[&SinkHandle]) -> R) -> R {
        let sinks = lock(&self.sinks);
        let handles: Vec<&SinkHandle> = sinks
            .iter()
            .filter_map(|(_, s)| match s {
                SinkSlot::Running(h) => Some(h),
                SinkSlot::Finished(_) => None,
            })
            .collect();
        f(&handles)
    }
}

/// Asks a running pipeline to stop (cloneable, usable from a signal-watching thread).
#[derive(Clone)]
pub struct StopHandle(Arc<Shared>);

impl std::fmt::Debug for StopHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StopHandle")
    }
}

impl StopHandle {
    /// Requests the stop: the face fades to neutral, the clock ends, sinks shut down.
    pub fn stop(&self) {
        self.0.stop.store(true, Relaxed);
    }

    /// Whether a stop was requested.
    pub fn is_stopping(&self) -> bool {
        self.0.stop.load(Relaxed)
    }
}

/// Reads a running pipeline's figures from anywhere (cloneable; a status page, a monitor),
/// as [`Pipeline::status`] does.
#[derive(Clone)]
pub struct StatusHandle(Arc<Shared>);

impl std::fmt::Debug for StatusHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StatusHandle")
    }
}

impl StatusHandle {
    /// A snapshot of every figure.
    pub fn status(&self) -> EngineStatus {
        self.0.status()
    }
}

/// A running stream: a clock thread feeding sinks.
pub struct Pipeline {
    shared: Arc<Shared>,
    commands: Sender<EngineCommand>,
    clock: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline")
            .field("running", &self.is_running())
            .finish()
    }
}

impl Pipeline {
    /// Opens a sink per address through `registry`, then starts the clock thread driving
    /// `source`. On any error nothing is left running.
    pub fn start(
        source: Box<dyn FrameSource>,
        registry: &SinkRegistry,
        addresses: &[String],
        cfg: &EngineConfig,
    ) -> Result<Pipeline, EngineError> {
        cfg.clock
            .validate()
            .map_err(|e| EngineError::Config(e.to_string()))?;
        if cfg.queue_depth == 0 {
            return Err(EngineError::Config("queue depth must be at least 1".into()));
        }
        // Frame timestamps count from `origin`, which is `t0` on the clock's own time base.
        let origin = Instant::now();
        let t0 = now_ns();
        let stream = StreamInfo {
            rate_hz: cfg.clock.rate_hz,
            name: cfg.name.clone(),
            origin,
        };
        let mut lanes = Vec::with_capacity(addresses.len());
        let mut sinks = Vec::with_capacity(addresses.len());
        for address in addresses {
            let (tx, rx) = crossbeam_channel::bounded(cfg.queue_depth);
            let handle = match registry.spawn(address, rx.clone(), stream.clone()) {
                Ok(h) => h,
                Err(e) => {
                    for (_, slot) in sinks {
                        if let SinkSlot::Running(h) = slot {
                            h.shutdown();
                        }
                    }
                    return Err(e.into());
                }
            };
            let counters = Arc::new(LaneCounters::default());
            lanes.push(Lane {
                tx,
                rx,
                counters: counters.clone(),
            });
            sinks.push((counters, SinkSlot::Running(handle)));
        }
        let shared = Arc::new(Shared {
            clock: ClockCounters::default(),
            stop: AtomicBool::new(false),
            rate_hz: cfg.clock.rate_hz,
            thread: Mutex::new(ThreadSetup::default()),
            clients: ClientQueues::new(),
            operator: OperatorLane::new(),
            sinks: Mutex::new(sinks),
        });
        shared.clock.running.store(true, Relaxed);
        let (cmd_tx, cmd_rx) = crossbeam_channel::bounded(COMMAND_QUEUE);
        let (ready_tx, ready_rx) = crossbeam_channel::bounded(1);
        let thread_shared = shared.clone();
        let thread_cfg = cfg.clone();
        let spawned = std::thread::Builder::new()
            .name("fapstream-clock".into())
            .spawn(move || {
                let setup =
                    prepare_clock_thread(thread_cfg.clock.realtime, thread_cfg.clock.fifo_priority);
                *lock(&thread_shared.thread) = setup;
                let _ = ready_tx.send(());
                run_clock(source, lanes, cmd_rx, &thread_shared, &thread_cfg, t0);
                thread_shared.clock.running.store(false, Relaxed);
            });
        let clock = match spawned {
            Ok(t) => t,
            Err(e) => {
                let p = Pipeline {
                    shared,
                    commands: cmd_tx,
                    clock: None,
                };
                p.shutdown_sinks();
                return Err(e.into());
            }
        };
        let _ = ready_rx.recv();
        Ok(Pipeline {
            shared,
            commands: cmd_tx,
            clock: Some(clock),
        })
    }

    /// A handle that requests the stop from anywhere.
    pub fn stop_handle(&self) -> StopHandle {
        StopHandle(self.shared.clone())
    }

    /// A handle that reads the figures from anywhere.
    pub fn status_handle(&self) -> StatusHandle {
        StatusHandle(self.shared.clone())
    }

    /// Whether the clock still runs.
    pub fn is_running(&self) -> bool {
        self.shared.clock.running.load(Relaxed)
    }

    /// The clock thread's timer slack and scheduling policy.
    pub fn thread_setup(&self) -> ThreadSetup {
        lock(&self.shared.thread).clone()
    }

    /// A snapshot of every figure.
    pub fn status(&self) -> EngineStatus {
        self.shared.status()
    }

    /// Sends `command` to every sink with a device (a relay forwarding an upstream stop);
    /// returns one result per such sink.
    pub fn device_command(&self, command: HeadCommand) -> Vec<(String, Result<(), SinkError>)> {
        self.shared.device_command(command)
    }

    pub(crate) fn shared(&self) -> Arc<Shared> {
        self.shared.clone()
    }

    pub(crate) fn command_sender(&self) -> Sender<EngineCommand> {
        self.commands.clone()
    }

    /// Waits for the clock to end (duration reached, source ended or stop requested), shuts
    /// the sinks down and returns the final figures.
    pub fn wait(mut self) -> EngineStatus {
        if let Some(t) = self.clock.take() {
            let _ = t.join();
        }
        self.shutdown_sinks();
        self.shared.status()
    }

    /// Requests the stop and [`Pipeline::wait`]s.
    pub fn stop(self) -> EngineStatus {
        self.stop_handle().stop();
        self.wait()
    }

    fn shutdown_sinks(&self) {
        let running: Vec<(usize, SinkHandle)> = {
            let mut sinks = lock(&self.shared.sinks);
            let mut out = Vec::new();
            for (i, (_, slot)) in sinks.iter_mut().enumerate() {
                if let SinkSlot::Running(_) = slot {
                    let placeholder = SinkSlot::Finished(Box::default());
                    if let SinkSlot::Running(h) = std::mem::replace(slot, placeholder) {
                        h.request_shutdown();
                        out.push((i, h));
                    }
                }
            }
            out
        };
        for (i, h) in running {
            let stats = h.shutdown();
            lock(&self.shared.sinks)[i].1 = SinkSlot::Finished(Box::new(stats));
        }
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        if let Some(t) = self.clock.take() {
            self.shared.stop.store(true, Relaxed);
            let _ = t.join();
            self.shutdown_sinks();
        }
    }
}

/// The clock thread's loop. After the first tick: no allocation, no I/O, no blocking other
/// than the sleep to the next deadline.
fn run_clock(
    mut source: Box<dyn FrameSource>,
    lanes: Vec<Lane>,
    commands: Receiver<EngineCommand>,
    shared: &Shared,
    cfg: &EngineConfig,
    t0: u64,
) {
    let counters = &shared.clock;
    let rate = cfg.clock.rate_hz;
    let key_every = ((cfg.key_interval.as_secs_f64() * rate).floor() as u64).max(1);
    let end_at = cfg.duration.map(|d| d.as_nanos() as u64);
    let fade = cfg.stop_fade.as_nanos() as u64;
    // Deadlines count from `t0` (the sinks' origin); the stream's own time and tick numbers
    // start at the first deadline after the sinks opened.
    let mut ticker = Ticker::starting_at(&cfg.clock, t0);
    let first = ticker.resume();
    let base = ticker.offset_of(first);
    let mut next_key = 0u64;
    let mut last_mask = FapMask::empty();
    let mut values = FapValues::default();
    let mut stop_at: Option<u64> = None;
    let mut operator = OperatorSeen::default();
    loop {
        let tick = ticker.wait();
        let woke = now_ns();
        counters.lateness.record(tick.lateness_ns);
        counters.skipped.fetch_add(tick.skipped, Relaxed);
        let now = tick.offset_ns - base;
        let index = tick.index - first;
        // The operator's lane first: a stop applies before anything queued.
        shared
            .operator
            .take(&mut operator, |c| source.command(c, now));
        for _ in 0..COMMANDS_PER_TICK {
            match commands.try_recv() {
                Ok(EngineCommand::Source(c)) => source.command(c, now),
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => break,
            }
        }
        shared
            .clients
            .take_each(|EngineCommand::Source(c)| source.command(c, now));
        let stopping = shared.stop.load(Relaxed) || end_at.is_some_and(|e| now >= e);
        if stopping && stop_at.is_none() {
            if source.is_idle() || fade == 0 {
                break;
            }
            source.command(PerformerCommand::Neutral(fade), now);
            stop_at = Some(now + fade);
        }
        if !source.frame(now, &mut values) {
            break;
        }
        let key = index >= next_key || values.mask != last_mask;
        if key {
            next_key = index + key_every;
        }
        last_mask = values.mask;
        let frame = OutFrame {
            values,
            timestamp_us: tick.offset_ns / 1000,
            key_frame: key,
            tick: index,
        };
        for lane in &lanes {
            lane.push(frame);
        }
        counters.ticks.fetch_add(1, Relaxed);
        counters.last_offset_ns.store(now, Relaxed);
        counters.work.record(now_ns().saturating_sub(woke));
        if stop_at.is_some_and(|s| now >= s) {
            break;
        }
    }
    // Dropping the lanes' senders lets each worker drain its channel and see the end.
}
