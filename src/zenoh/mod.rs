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
//!   [`ZenohFactory`] its sink scheme. Frames go out with `Priority::RealTime` and
//!   `CongestionControl::Drop` (a slow subscriber never backs up the clock), not express:
//!   Zenoh batches them only under back-pressure, where express frames were dropped.
//! - `listen`: [`ZenohDeviceEnd`], the head's end for `fapstream sim --listen zenoh://...`.
//! - `source`: [`ZenohSource`], a stream taken off the bus and answered as a head would
//!   (`fapstream relay --from zenoh://...`: a gateway to a serial head, or a recorder).
//! - `control`: [`ControlQueryable`], the control port's commands as Zenoh queries, and
//!   [`ask_control`], their client (`fapstream control --control zenoh://...`).
//! - `router`: [`run_router`], a router-mode session (`fapstream zenoh-router`).
//!
//! The sessions of one process are shared by bus parameters ([`BusPool::shared`]).
//! Zenoh keeps runtime threads of its own for the life of the process once a session has
//! been opened (the crate's design); each [`Bus`] thread ends when its last user drops it.

mod address;
mod bus;
mod control;
mod link;
mod listen;
mod router;
mod source;

pub use address::{BUS_KEYS, BusConfig, BusMode, ZenohAddress};
pub use bus::{
    Answer, Bus, BusPool, Declared, Deliver, Delivery, PutError, QUERY_BACKLOG, Replies,
};
pub use control::{ControlQueryable, ask_control, query_control, serve_control};
pub use link::{REPLY_QUEUE, ZenohConfig, ZenohFactory, ZenohLink};
pub use listen::{FRAME_QUEUE, ZenohDeviceEnd, bus_end, sender_source};
pub use router::run_router;
pub use source::{BusPeer, ZenohSource, ZenohSourceFactory};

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
