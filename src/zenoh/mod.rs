//! FAP streams over Zenoh (`zenoh://fapstream/<head>/frames`): a pub/sub/query bus between
//! agents, heads, gateways, viewers and recorders, peer to peer or through routers.
//!
//! The protocol is unchanged: every message is the same bytes as one UDP datagram
//! (`PROTOCOL.md` §6.2, signed when keyed), published on a key instead of sent to an address.
//!
//! | key | who publishes | what |
//! |---|---|---|
//! | `fapstream/<head>/frames` | the host ([`ZenohLink`]) | Hello, FAP frames, heartbeats, commands |
//! | `fapstream/<head>/telemetry` | the head ([`ZenohDeviceEnd`], [`ZenohSource`]) | its Hello, acknowledgements, Telemetry |
//! | `fapstream/<head>/control` | a queryable of the streaming host ([`ControlQueryable`]) | the control port's commands, answered with its JSON replies |
//!
//! - `address`: the `zenoh://KEY?connect=..&listen=..&config=FILE&scouting=on` form
//!   ([`ZenohAddress`], [`BusConfig`]); multicast scouting is off unless asked for.
//! - `bus`: [`Bus`], one Zenoh session on a thread of its own, shared by every link of one
//!   configuration (several heads on one session). Zenoh must not be called from the tokio
//!   current-thread runtimes the sinks run in, so only this thread touches the session.
//! - `link`: [`ZenohLink`], a [`crate::link::Link`] run by the same
//!   [`crate::link::ProtocolSink`] as UDP (Hello, key frames, heartbeats, commands, signing);
//!   [`ZenohFactory`] its sink scheme. Frames go out with `Priority::RealTime`, express (a
//!   batch each, never held back; `express=off` lets Zenoh batch them under back-pressure)
//!   and `CongestionControl::Drop` (a slow subscriber never backs up the clock). Express
//!   takes a batch of the real-time queue per message, so the queue is Zenoh's largest (16)
//!   and a publication waits up to 5 ms for a batch before it is dropped.
//! - `listen`: [`ZenohDeviceEnd`], the head's end for `fapstream sim --listen zenoh://...`.
//! - `source`: [`ZenohSource`], a stream taken off the bus and answered as a head would
//!   (`fapstream relay --from zenoh://...`: a gateway to a serial head, or a recorder).
//! - `control`: [`ControlQueryable`], the control port's commands as Zenoh queries, and
//!   [`ask_control`], their client (`fapstream control --control zenoh://...`).
//! - `router`: [`run_router`], a router-mode session (`fapstream zenoh-router`).
//! - `warnings`: [`WarningLayer`], Zenoh's warnings (a refused TLS handshake) as `zenoh:`
//!   lines on stderr, for a binary's `tracing` subscriber.
//!
//! The sessions of one process are shared by bus parameters ([`BusPool::shared`]).
//!
//! **Threads.** fapstream's own threads (each [`Bus`] thread, each queryable's) end when the
//! last user of their session drops it. Zenoh 1.10's runtime workers do not: its five tokio
//! runtimes (`app`, `acc`, `tx`, `rx`, `net`: 6 worker threads, plus blocking-pool threads
//! that end after 10 s idle) are process statics in `zenoh-runtime`, started by the first
//! session and never shut down. Zenoh offers no way to run a session on a runtime of the
//! caller's, its `ZENOH_RUNTIME` setting (read once, from the environment) only sizes or
//! merges those runtimes, and its one way out, `zenoh_runtime::ZRuntimePoolGuard` (an
//! internal crate, not re-exported), drops the statics in place, so any session opened after
//! it would use freed memory: only a process's last act could use it. So a process that has
//! opened a session keeps those idle workers until it exits; opening and closing sessions
//! again adds none (`tests/zenoh/threads.rs` counts them).

mod address;
mod bus;
mod control;
mod link;
mod listen;
mod router;
mod source;
mod warnings;

pub use address::{BUS_KEYS, BusConfig, BusMode, PUBLISH_KEYS, ZenohAddress};
pub use bus::{
    Answer, Bus, BusPool, Declared, Deliver, Delivery, PutError, QUERY_BACKLOG, Replies,
};
pub use control::{ControlQueryable, ask_control, query_control, serve_control};
pub use link::{REPLY_QUEUE, ZenohConfig, ZenohFactory, ZenohLink};
pub use listen::{FRAME_QUEUE, ZenohDeviceEnd, bus_end, sender_source};
pub use router::run_router;
pub use source::{BusPeer, ZenohSource, ZenohSourceFactory};
pub use warnings::WarningLayer;

/// Why something on the Zenoh bus failed.
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    /// The address does not parse or names a bad value.
    #[error(transparent)]
    Address(#[from] crate::sink::AddressError),
    /// The Zenoh configuration was refused (a file that does not load, a bad endpoint).
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// The session could not be opened.
    #[error("opening the zenoh session: {0}")]
    Open(String),
    /// A publisher, subscriber or queryable could not be declared on a key.
    #[error("declaring {what} on `{key}`: {reason}")]
    Declare {
        /// Publisher, subscriber or queryable.
        what: &'static str,
        /// The key expression.
        key: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// The bus thread has ended (it could not start, or its session failed).
    #[error("the zenoh bus thread has ended")]
    BusGone,
    /// A query failed.
    #[error("query on `{key}`: {reason}")]
    Query {
        /// The key expression.
        key: String,
        /// What went wrong.
        reason: String,
    },
}
