//! The sink base: the worker loop every sink shares, so a sink writes only its own I/O.
//!
//! A destination implements [`SinkIo`] (open, deliver a frame, carry out a command, an
//! optional periodic tick, an optional input of its own such as a device's replies, and
//! finish) and is run by [`SinkBase`], which is a [`Sink`]. The base owns everything else:
//!
//! - a current-thread tokio runtime on the worker thread (so `SinkIo`'s futures need not be
//!   `Send`, and a sink may await sockets and timers);
//! - a small bridge thread that blocks on the pipeline's crossbeam channel and the handle's
//!   control channel and hands each item to the runtime through a 2-slot tokio channel, so
//!   the frame-drop policy stays where the pipeline put it (its bounded channel);
//! - the order of inputs: commands ahead of frames; on shutdown (or when the pipeline drops
//!   its sender) the frames already queued are delivered first, then [`SinkIo::finish`];
//! - the count of frames taken from the channel ([`StatsRecorder::frame_in`]);
//! - the tick: [`SinkIo::tick`] runs when the deadline [`SinkIo::next_tick`] names passes.

use std::future::Future;
use std::thread;
use std::time::Instant;

use crossbeam_channel::{Receiver, select_biased};
use tokio::sync::mpsc;

use super::error::SinkError;
use super::frame::{OutFrame, StreamInfo};
use super::stats::StatsRecorder;
use super::worker::{HeadCommand, Sink, SinkContext, SinkControl};

/// One destination's own I/O, run by [`SinkBase`]: the one trait a new sink implements.
///
/// Every method runs on the sink's worker thread inside a current-thread tokio runtime. A
/// method records what goes wrong in the [`StatsRecorder`] it was given at
/// [`SinkIo::open`]; none panics on bad input.
pub trait SinkIo: Send + 'static {
    /// What the sink waits for of its own between frames (a device's replies); `()` for a
    /// sink with no input.
    type Event;

    /// The sink's address (for statistics and errors).
    fn address(&self) -> &str;

    /// Whether the sink carries out [`HeadCommand`]s (it has a device to command).
    fn supports_commands(&self) -> bool {
        false
    }

    /// Opens the destination (before [`super::spawn`] returns, so an error here is its
    /// error). Keep a clone of `stats` to record into.
    fn open(
        &mut self,
        stream: &StreamInfo,
        stats: &StatsRecorder,
    ) -> impl Future<Output = Result<(), SinkError>>;

    /// Delivers one frame (already counted as taken from the channel).
    fn frame(&mut self, frame: &OutFrame) -> impl Future<Output = ()>;

    /// Carries out a command (only called when [`SinkIo::supports_commands`]).
    fn command(&mut self, command: HeadCommand) -> impl Future<Output = ()> {
        let _ = command;
        async {}
    }

    /// When [`SinkIo::tick`] should run next (`None`: no tick is due). Asked again after
    /// every input, so a periodic sink moves its deadline on in `tick`.
    fn next_tick(&self) -> Option<Instant> {
        None
    }

    /// The deadline of [`SinkIo::next_tick`] has passed (`now` is at or after it).
    fn tick(&mut self, now: Instant) -> impl Future<Output = ()> {
        let _ = now;
        async {}
    }

    /// Waits for the sink's own next input. Must be cancel-safe (it is raced against the
    /// channel and the tick): partial input is kept in the sink, never in the future. The
    /// default waits forever.
    fn wait(&mut self) -> impl Future<Output = Self::Event> {
        std::future::pending()
    }

    /// Handles what [`SinkIo::wait`] returned.
    fn event(&mut self, event: Self::Event) -> impl Future<Output = ()> {
        let _ = event;
        async {}
    }

    /// The stream is over and every queued frame was delivered: finish cleanly (head to
    /// neutral where the sink can, files closed complete).
    fn finish(&mut self) -> impl Future<Output = ()>;
}

/// Runs a [`SinkIo`] as a [`Sink`]: the worker loop of every built-in sink.
pub struct SinkBase<S: SinkIo> {
    io: S,
    runtime: Option<tokio::runtime::Runtime>,
    stats: Option<StatsRecorder>,
}

impl<S: SinkIo> std::fmt::Debug for SinkBase<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SinkBase")
            .field("address", &self.io.address())
            .finish()
    }
}

impl<S: SinkIo> SinkBase<S> {
    /// `io`, not yet opened.
    pub fn new(io: S) -> Self {
        SinkBase {
            io,
            runtime: None,
            stats: None,
        }
    }

    /// `io` as the boxed [`Sink`] a [`super::SinkFactory`] returns.
    pub fn boxed(io: S) -> Box<dyn Sink> {
        Box::new(SinkBase::new(io))
    }
}

impl<S: SinkIo> Sink for SinkBase<S> {
    fn address(&self) -> &str {
        self.io.address()
    }

    fn supports_commands(&self) -> bool {
        self.io.supports_commands()
    }

    fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(|e| SinkError::Io {
                context: format!("{}: starting the I/O runtime", self.io.address()),
                source: e,
            })?;
        runtime.block_on(self.io.open(stream, stats))?;
        self.runtime = Some(runtime);
        self.stats = Some(stats.clone());
        Ok(())
    }

    fn run(mut self: Box<Self>, ctx: SinkContext) {
        let (Some(runtime), Some(stats)) = (self.runtime.take(), self.stats.take()) else {
            ctx.stats.error("run without open");
            return;
        };
        let (tx, rx) = mpsc::channel::<Input>(2);
        let (stop_tx, stop_rx) = crossbeam_channel::bounded::<()>(0);
        let frames = ctx.frames.clone();
        let control = ctx.control.clone();
        let bridge = thread::Builder::new()
            .name("sink bridge".to_string())
            .spawn(move || bridge(frames, control, stop_rx, tx));
        let Ok(bridge) = bridge else {
            ctx.stats.error("could not start the bridge thread");
            runtime.block_on(self.io.finish());
            return;
        };
        runtime.block_on(drive(&mut self.io, &stats, rx));
        drop(stop_tx);
        let _ = bridge.join();
    }
}

/// What the bridge hands the runtime.
#[allow(clippy::large_enum_variant)] // frames are the common case: no allocation per frame
enum Input {
    Frame(OutFrame),
    Control(SinkControl),
    /// The pipeline dropped its sender: the stream is over.
    End,
}

/// Forwards crossbeam input into the runtime; control before frames, except that frames
/// already queued when shutdown is requested are forwarded before it.
fn bridge(
    frames: Receiver<OutFrame>,
    control: Receiver<SinkControl>,
    stop: Receiver<()>,
    tx: mpsc::Sender<Input>,
) {
    loop {
        let input = select_biased! {
            recv(stop) -> _ => return,
            recv(control) -> c => match c {
                Ok(c) => Input::Control(c),
                Err(_) => Input::Control(SinkControl::Shutdown),
            },
            recv(frames) -> f => match f {
                Ok(f) => Input::Frame(f),
                Err(_) => Input::End,
            },
        };
        let last = matches!(input, Input::End | Input::Control(SinkControl::Shutdown));
        if last {
            while let Ok(f) = frames.try_recv() {
                if tx.blocking_send(Input::Frame(f)).is_err() {
                    return;
                }
            }
        }
        if tx.blocking_send(input).is_err() || last {
            return;
        }
    }
}

/// Waits for `deadline` (forever for `None`).
async fn at(deadline: Option<Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(tokio::time::Instant::from_std(d)).await,
        None => std::future::pending().await,
    }
}

/// The loop: inputs from the bridge first, then the sink's own input, then its tick; on the
/// end of the stream, [`SinkIo::finish`].
async fn drive<S: SinkIo>(io: &mut S, stats: &StatsRecorder, mut rx: mpsc::Receiver<Input>) {
    loop {
        let tick_at = io.next_tick();
        tokio::select! {
            biased;
            input = rx.recv() => match input {
                None | Some(Input::End) | Some(Input::Control(SinkControl::Shutdown)) => break,
                Some(Input::Control(SinkControl::Command(c))) => io.command(c).await,
                Some(Input::Frame(f)) => {
                    stats.frame_in();
                    io.frame(&f).await;
                }
            },
            event = io.wait() => io.event(event).await,
            _ = at(tick_at) => io.tick(Instant::now()).await,
        }
    }
    io.finish().await;
}
