//! Sources by address: where the frames of a stream come from when they are not performed
//! here (`fapstream relay --from ADDR`), beside the sinks they go to ([`crate::sink`]).
//!
//! ```text
//!  udp://HOST:PORT      I/O thread: device session (Hello, signatures, commands)
//!  (a fapstream host) --> -> full frames -> JitterBuffer -> HandoverWriter --+
//!                                                                          | triple buffer
//!  file://X.fap|.fba    recording read at open (no thread)                 v (lock-free)
//!                     --> PackedRecording ---------------------------> clock thread
//!                                                         (engine::Pipeline, FrameSource)
//! ```
//!
//! - [`Source`]: the one trait a source implements (open, which starts it running; its
//!   [`SourceHandle`] gives the status and stops it), made from an address by a
//!   [`SourceFactory`] registered in a [`SourceRegistry`] ([`crate::registry::sources`] has the built-in
//!   schemes). A new source is one file implementing both plus one line in [`crate::registry::sources`].
//! - [`SourceStatus`]: frames received, decoded, rejected by reason, late, held, handed over,
//!   taken by the clock, the sender's identity.
//! - [`handover()`]: the latest frame from an I/O thread to the clock thread,
//!   lock-free and allocation-free (a triple buffer).
//! - [`JitterBuffer`]: frames released at their sender timestamp plus a delay, by the
//!   protocol's playout rules, counted by rule.
//! - [`udp`]: a fapstream stream coming in over UDP, answered as a head would;
//!   [`file`](mod@file): a `.fap` or `.fba` recording at its own rate.

pub mod file;
mod handover;
mod jitter;
pub mod udp;

mod error;
mod registry;
mod status;
mod status_text;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::thread::JoinHandle;

pub use error::SourceError;
pub use handover::{Handed, HandoverFeed, HandoverWriter, handover};
pub use jitter::{
    JITTER_CAPACITY, JITTER_MULTIPLE, JitterBuffer, JitterEstimate, OFFSET_RESET_US,
    OFFSET_WINDOW_US, RESIZE_STEP_US, SHRINK_PER_FRAME_US, SIZED_CEIL_US, SIZED_FLOOR_US,
    SIZING_SAMPLES,
};
pub use registry::{SourceFactory, SourceRegistry};
pub use status::{JitterStatus, Rejections, SourceCounters, SourceStatus};

use crate::engine::FrameSource;
use crate::engine::now_ns;

/// A source of FAP frames, made by its [`SourceFactory`] from an address (validated, not yet
/// opened).
pub trait Source: Send {
    /// The address it was made from.
    fn address(&self) -> &str;

    /// Opens it (binds its socket, reads its file: every error is reported here) and starts
    /// it running: frames then reach the returned [`Opened::feed`], to be driven by the
    /// engine's clock ([`crate::engine::Pipeline::start`]).
    fn open(self: Box<Self>) -> Result<Opened, SourceError>;
}

/// An opened, running source.
pub struct Opened {
    /// What the clock thread asks for a frame every tick (it never blocks).
    pub feed: Box<dyn FrameSource>,
    /// Status and stop.
    pub handle: SourceHandle,
    /// The rate the source's frames come at, when it says (a file's frame rate; a host's
    /// announced stream rate is only known once it sent its Hello).
    pub rate_hz: Option<f64>,
}

impl std::fmt::Debug for Opened {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Opened")
            .field("handle", &self.handle)
            .field("rate_hz", &self.rate_hz)
            .finish_non_exhaustive()
    }
}

/// A running source's status and stop. Dropping it stops the source.
#[derive(Debug)]
pub struct SourceHandle {
    address: String,
    counters: Arc<SourceCounters>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl SourceHandle {
    /// A handle over `counters`, stopping `thread` (if the source has one) through `stop`.
    pub fn new(
        address: &str,
        counters: Arc<SourceCounters>,
        stop: Arc<AtomicBool>,
        thread: Option<JoinHandle<()>>,
    ) -> Self {
        SourceHandle {
            address: address.to_string(),
            counters,
            stop,
            thread,
        }
    }

    /// The address.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// A snapshot of the figures.
    pub fn status(&self) -> SourceStatus {
        self.counters.snapshot(&self.address)
    }

    /// How long since the last frame was accepted (`None`: none yet).
    pub fn since_last_frame(&self) -> Option<std::time::Duration> {
        match self.counters.last_frame_ns.load(Relaxed) {
            0 => None,
            at => Some(std::time::Duration::from_nanos(now_ns().saturating_sub(at))),
        }
    }

    /// Stops the source (its I/O thread ends; the feed then ends the stream) and returns
    /// the final figures.
    pub fn stop(mut self) -> SourceStatus {
        self.halt();
        self.status()
    }

    fn halt(&mut self) {
        self.stop.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.counters.running.store(false, Relaxed);
    }
}

impl Drop for SourceHandle {
    fn drop(&mut self) {
        self.halt();
    }
}
