//! The [`Sink`] trait, the worker thread that runs a sink ([`spawn`]) and the
//! [`SinkHandle`] the pipeline keeps.

use std::thread::{self, JoinHandle};
use std::time::Duration;

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender};

use super::device::DeviceReport;
use super::error::SinkError;
use super::frame::{OutFrame, StreamInfo};
use super::stats::StatsRecorder;
use super::status::SinkStatus;

/// A command for the device behind a sink.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HeadCommand {
    /// Ramp every actuator to neutral and park there until [`HeadCommand::Resume`].
    Neutral,
    /// Freeze every actuator at once and hold until [`HeadCommand::Resume`].
    EmergencyStop,
    /// Leave the parked or emergency-stop state (nothing moves until the next frame).
    Resume,
}

/// What a [`SinkHandle`] tells its worker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SinkControl {
    /// Send this command to the device.
    Command(HeadCommand),
    /// Send what is queued, bring the head to neutral where possible, close, and return.
    Shutdown,
}

/// What a sink's worker is given when it runs.
#[derive(Debug)]
pub struct SinkContext {
    /// The frames the pipeline sends (bounded; when the worker falls behind, the pipeline
    /// replaces the oldest queued frame). Disconnected when the pipeline stops.
    pub frames: Receiver<OutFrame>,
    /// Commands and the shutdown request from the [`SinkHandle`].
    pub control: Receiver<SinkControl>,
    /// The counters the handle reads.
    pub stats: StatsRecorder,
    /// The stream's rate and name.
    pub stream: StreamInfo,
}

/// One destination of FAP frames: a protocol link, a file, a servo controller, a player,
/// as [`spawn`] runs it.
///
/// A new sink implements [`super::SinkIo`] (its own I/O only) and is run by
/// [`super::SinkBase`], which implements this trait with the shared worker loop. Implement
/// `Sink` directly only for a worker that must not be a loop over frames (a test's stalled
/// worker).
///
/// [`spawn`] calls [`Sink::open`] on a new worker thread and then [`Sink::run`] on the same
/// thread; `run` returns when the frames channel is disconnected or [`SinkControl::Shutdown`]
/// arrives, after it has finished cleanly (head to neutral where it can, files closed
/// complete). A sink must never block the pipeline: it only ever receives from its channel.
pub trait Sink: Send + 'static {
    /// The sink's address (for statistics and errors).
    fn address(&self) -> &str;

    /// Whether [`SinkHandle::command`] is supported (the sink has a device to command).
    fn supports_commands(&self) -> bool {
        false
    }

    /// Opens the destination. Runs on the worker thread before [`spawn`] returns, so an error
    /// here (a port that does not exist, a missing CAN interface, an unwritable file) is
    /// [`spawn`]'s error.
    fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError>;

    /// Delivers frames until the channel is disconnected or shutdown is requested, then
    /// finishes cleanly. Errors are recorded in `ctx.stats`, never panicked on.
    fn run(self: Box<Self>, ctx: SinkContext);
}

/// How long [`SinkHandle::shutdown`] waits for a worker to finish.
pub const DEFAULT_SHUTDOWN_TIMEOUT: Duration = Duration::from_secs(5);

/// The pipeline's handle on a running sink.
///
/// Dropping it requests shutdown without waiting; [`SinkHandle::shutdown`] waits and returns
/// the final statistics.
#[derive(Debug)]
pub struct SinkHandle {
    stats: StatsRecorder,
    control: Sender<SinkControl>,
    done: Receiver<()>,
    thread: Option<JoinHandle<()>>,
    commands: bool,
}

/// Runs `sink` on a new worker thread fed by `frames`: opens it (an open error is returned
/// here and no thread is left behind), then runs it until shutdown.
pub fn spawn(
    mut sink: Box<dyn Sink>,
    frames: Receiver<OutFrame>,
    stream: StreamInfo,
) -> Result<SinkHandle, SinkError> {
    let stats = StatsRecorder::new(sink.address());
    let commands = sink.supports_commands();
    let (control_tx, control_rx) = crossbeam_channel::unbounded();
    let (ready_tx, ready_rx) = crossbeam_channel::bounded::<Result<(), SinkError>>(1);
    let (done_tx, done_rx) = crossbeam_channel::bounded::<()>(1);
    let worker_stats = stats.clone();
    let address = sink.address().to_string();
    let thread = thread::Builder::new()
        .name(thread_name(&address))
        .spawn(move || {
            let _done = done_tx;
            let opened = sink.open(&stream, &worker_stats);
            let ok = opened.is_ok();
            let _ = ready_tx.send(opened);
            if ok {
                sink.run(SinkContext {
                    frames,
                    control: control_rx,
                    stats: worker_stats.clone(),
                    stream,
                });
            }
            worker_stats.set_connected(false);
            worker_stats.set_stopped();
        })
        .map_err(|e| SinkError::Io {
            context: format!("{address}: starting the worker thread"),
            source: e,
        })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(SinkHandle {
            stats,
            control: control_tx,
            done: done_rx,
            thread: Some(thread),
            commands,
        }),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(e)
        }
        Err(_) => {
            let _ = thread.join();
            Err(SinkError::Stopped(format!(
                "{address} (its worker panicked while opening)"
            )))
        }
    }
}

/// A thread name within Linux's 15 bytes: `sink ` and the address's tail.
fn thread_name(address: &str) -> String {
    let tail: String = address
        .chars()
        .rev()
        .take(10)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    format!("sink {tail}")
}

impl SinkHandle {
    /// The sink's address.
    pub fn address(&self) -> &str {
        self.stats.address()
    }

    /// A snapshot of the counters (cheap: atomic loads and two short locks).
    pub fn stats(&self) -> SinkStatus {
        self.stats.snapshot()
    }

    /// What the device reported, if it has said anything.
    pub fn device(&self) -> Option<DeviceReport> {
        self.stats.device()
    }

    /// Whether the worker is still running.
    pub fn is_running(&self) -> bool {
        self.stats.is_running()
    }

    /// Whether [`SinkHandle::command`] is supported.
    pub fn supports_commands(&self) -> bool {
        self.commands
    }

    /// Queues a command for the device (sent ahead of any queued frame). Errors if the sink
    /// has no device to command or its worker has stopped.
    pub fn command(&self, command: HeadCommand) -> Result<(), SinkError> {
        if !self.commands {
            return Err(SinkError::Unsupported(format!(
                "{} takes no device commands",
                self.address()
            )));
        }
        self.control
            .send(SinkControl::Command(command))
            .map_err(|_| SinkError::Stopped(self.address().to_string()))
    }

    /// Asks the worker to finish (without waiting), for shutting several sinks down at once
    /// before waiting on each with [`SinkHandle::shutdown`].
    pub fn request_shutdown(&self) {
        let _ = self.control.send(SinkControl::Shutdown);
    }

    /// Shuts the sink down and waits up to [`DEFAULT_SHUTDOWN_TIMEOUT`] for it: queued frames
    /// are sent, the head is sent to neutral where the sink can, files are closed complete.
    /// Returns the final statistics (with `running` still true if the worker did not finish
    /// in time; its thread is then left to end on its own).
    pub fn shutdown(self) -> SinkStatus {
        self.shutdown_within(DEFAULT_SHUTDOWN_TIMEOUT)
    }

    /// [`SinkHandle::shutdown`] with a chosen timeout.
    pub fn shutdown_within(mut self, timeout: Duration) -> SinkStatus {
        self.request_shutdown();
        match self.done.recv_timeout(timeout) {
            Err(RecvTimeoutError::Timeout) => {
                self.stats.error(format!(
                    "worker did not finish within {} ms of shutdown",
                    timeout.as_millis()
                ));
            }
            Ok(()) | Err(RecvTimeoutError::Disconnected) => {
                if let Some(t) = self.thread.take()
                    && t.join().is_err()
                {
                    self.stats.error("worker panicked");
                    self.stats.set_stopped();
                }
            }
        }
        self.stats.snapshot()
    }
}

impl Drop for SinkHandle {
    fn drop(&mut self) {
        self.request_shutdown();
    }
}
