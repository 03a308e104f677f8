//! Sinks: the places FAP frames go, as the streaming pipeline sees them.
//!
//! This layer sits below every concrete destination (the protocol links of
//! [`crate::link`], and later host-side servo heads, player relays, a Zenoh link, the browser
//! view). The pipeline knows only what is here:
//!
//! - [`OutFrame`]: one frame to deliver (FAP values with their mask, host time, tick, key-frame
//!   request), handed over a bounded `crossbeam_channel` per sink.
//! - [`Sink`]: one destination's worker logic. [`spawn`] runs it on its own thread, draining the
//!   channel, and returns a [`SinkHandle`]: live [`SinkStatus`] (lock-free counters, and the sink's own [`SinkFigures`]), the
//!   [`DeviceReport`] a device reported, [`HeadCommand`]s (e-stop, resume, neutral) and
//!   [`SinkHandle::shutdown`], which sends the head to neutral where it can, closes files
//!   complete and returns the final statistics.
//! - [`SinkRegistry`]: [`SinkFactory`]s keyed by address scheme (`udp`, `serial`, `can`, `file`,
//!   `loopback`, ...). A new kind of destination is one more factory registered by scheme; the
//!   clock, the performer and the pipeline do not change.
//!
//! The clock thread never calls into a sink: it only pushes into the channel. A dead or slow
//! sink blocks nothing but its own worker thread.

mod address;
mod base;
mod device;
mod error;
mod frame;
mod registry;
pub(crate) mod schemes;
mod stats;
mod status;
mod worker;

pub use address::{Address, AddressError, percent_encode};
pub use base::{SinkBase, SinkIo};
pub use device::{
    AckRefusal, AuthRejections, DeviceIdentity, DeviceReport, DeviceState, LinkEvidence, Refusal,
    Silence, StopMode,
};
pub use error::SinkError;
pub use frame::{OutFrame, StreamInfo};
pub use registry::{SinkFactory, SinkRegistry};
pub use stats::StatsRecorder;
pub use status::{ChannelStatus, OwnFigures, SinkFigures, SinkStatus};
pub use worker::{
    DEFAULT_SHUTDOWN_TIMEOUT, HeadCommand, Sink, SinkContext, SinkControl, SinkHandle, spawn,
};
