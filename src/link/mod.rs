//! Protocol links: the bytes of `firmware-protocol` messages over UDP, serial (COBS), CAN /
//! CAN FD, an in-process loopback, and recordings to `.fap` / `.fba` files.
//!
//! - [`Link`]: moves encoded messages (header + body + CRC, `PROTOCOL.md` §2-4), adding only
//!   its framing, and yields what the device sends back. One file per link: [`udp`],
//!   [`serial`], [`can`] (over the [`can::CanBus`] trait, so its logic is testable where the
//!   kernel has no CAN), [`loopback`].
//! - [`session`]: the protocol over a link: sequence numbers, the Hello exchange at start and
//!   after every reconnect, key frames at an interval and after every reconnect, heartbeats,
//!   commands; and [`ProtocolSink`] = session + link + worker thread (a current-thread tokio
//!   runtime per worker).
//! - [`file`](mod@file): `file://PATH.fap` and `file://PATH.fba` recordings (a [`crate::sink::Sink`]
//!   of FAP frames, through the FAP layer's crash-safe writers; not a protocol link).
//! - [`LinkAddress`] / [`parse_address`]: the address forms and their parameters (each
//!   scheme's parser lives in the scheme's file).
//! - [`listen`]: the device end of the same links ([`listen::DeviceEnd`]), for a head run on
//!   the host that a real host talks to (`sim --listen`).
//! - [`keyfile`]: signing key files (`keyfile=`): with one, a link signs everything it sends
//!   and verifies every reply (`PROTOCOL.md` §10).
//!
//! The factories of each scheme live in the scheme's file; the registry with all of them is
//! assembled above this layer, in [`crate::registry`].
//!
//! Behaviours (details in `docs/link.md`): a lost serial port or CAN interface is reopened
//! with exponential backoff while frames are dropped and counted; streaming resumes with a
//! Hello and a key frame. A frame that does not fit a serial link's baud rate waits in a
//! one-frame slot that a newer frame replaces (the replaced one is dropped and counted),
//! never queued without bound. UDP errors (ICMP port unreachable) are counted, not fatal.
//! Each protocol link judges its device ([`crate::sink::DeviceState`]: answered, silent,
//! refused, failing our signatures) from what it received.

mod address;
pub mod can;
pub mod file;
pub mod keyfile;
pub mod listen;
pub mod loopback;
pub mod serial;
pub mod session;
pub mod udp;

mod backoff;
mod evidence;
mod protocol_sink;
mod scheme;
mod wire;

use std::fmt;
use std::future::Future;
use std::io;

/// The session parameters of an address (for links outside this module, e.g. `zenoh`).
pub use address::session as session_params;
pub use address::{CanParams, FileFormat, LinkAddress, SESSION_KEYS, SessionParams};
pub use backoff::Backoff;
pub use protocol_sink::ProtocolSink;
pub use scheme::parse_address;
#[cfg(feature = "zenoh")]
pub(crate) use wire::decode_message;
pub use wire::{Incoming, OutMessage, RawMessage};

/// Why a link failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The destination does not exist (a serial port path, a CAN interface, a host name).
    /// At start this is a clear error; after a loss, reopening keeps trying with backoff.
    #[error("{0}")]
    NotFound(String),
    /// The link is gone (serial port hung up or vanished, CAN interface removed): the session
    /// reopens it with backoff.
    #[error("{link}: link lost")]
    Lost {
        /// The link's description.
        link: String,
        /// The operating system's error.
        source: io::Error,
    },
    /// A transient error (an ICMP port-unreachable, a failed write that may succeed next
    /// time): counted; the link stays open.
    #[error("{link}")]
    Io {
        /// The link's description.
        link: String,
        /// The operating system's error.
        source: io::Error,
    },
}

impl LinkError {
    /// Whether the session must reopen the link.
    pub fn is_lost(&self) -> bool {
        matches!(self, LinkError::Lost { .. } | LinkError::NotFound(_))
    }
}

/// What became of one message handed to [`Link::send`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sent {
    /// Written to the OS (socket, tty, CAN socket): this many bytes on the wire, framing
    /// included.
    Wire(usize),
    /// Not sent; counted by the caller.
    Dropped(DropReason),
}

/// Why a link dropped a message at the sender.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DropReason {
    /// The serial link's baud rate has no room for it (the previous frames are still on the
    /// wire).
    Bandwidth,
    /// The CAN transmit queue stayed full (ENOBUFS) through every backoff step.
    TxQueueFull,
    /// The CAN controller is bus-off (or the interface is down); sending resumes after a
    /// backoff.
    BusOff,
    /// Nothing is attached to the far end of a loopback link.
    NoPeer,
    /// The far end of a loopback link is not reading (its queue is full).
    PeerFull,
    /// The write did not complete in time (the device stopped reading).
    WriteTimeout,
    /// A message bus's send queue was full (the Zenoh session is behind).
    Congested,
}

impl DropReason {
    /// Whether this drop signals a fault worth recording as an error (not just a full
    /// budget).
    pub fn is_fault(self) -> bool {
        !matches!(self, DropReason::Bandwidth | DropReason::NoPeer)
    }
}

impl fmt::Display for DropReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DropReason::Bandwidth => "no room at the link's baud rate",
            DropReason::TxQueueFull => "CAN transmit queue full (ENOBUFS) after backoff",
            DropReason::BusOff => "CAN bus-off or interface down",
            DropReason::NoPeer => "nothing attached to the loopback link",
            DropReason::PeerFull => "loopback peer not reading",
            DropReason::WriteTimeout => "write timed out",
            DropReason::Congested => "message bus congested",
        })
    }
}

/// One link: sends encoded protocol messages with its own framing and yields the messages
/// the device sends back.
///
/// Links are used on one worker thread inside a current-thread tokio runtime, so their
/// futures need not be `Send`. [`Link::recv`] must be cancel-safe (it is raced against the
/// frame channel and timers): partial input is kept in the link, never in the future.
pub trait Link: Sized {
    /// What [`Link::open`] needs (kept to reopen the link after a loss).
    type Config: Clone + Send + 'static;

    /// The Hello's `links` bit of this kind of link (`PROTOCOL.md` §5.1; 0 for none).
    const LINKS: u8;

    /// Opens the link. [`LinkError::NotFound`] names what does not exist.
    fn open(config: &Self::Config) -> impl Future<Output = Result<Self, LinkError>>;

    /// A short description for errors and logs (`udp://127.0.0.1:9000`, `/dev/ttyACM0`).
    fn describe(&self) -> &str;

    /// Sends one encoded message (adds framing only).
    fn send(&mut self, message: &OutMessage) -> impl Future<Output = Result<Sent, LinkError>>;

    /// Waits for the next message from the device (or a rejected one, or a link notice).
    /// Links that never receive wait forever.
    fn recv(&mut self) -> impl Future<Output = Result<Incoming, LinkError>>;

    /// Waits until everything sent has left the host (serial: the tty's output buffer has
    /// drained), with a bound; used at shutdown.
    fn flush(&mut self) -> impl Future<Output = Result<(), LinkError>> {
        async { Ok(()) }
    }

    /// Figures the far end published about itself (a simulated head behind a loopback
    /// link); the sink publishes them as its own (`SinkStatus::own`). `None` for links whose
    /// far end is a real device.
    fn peer_figures(&self) -> Option<crate::sink::OwnFigures> {
        None
    }
}

/// The error of a factory asked for an address of another scheme.
pub(crate) fn wrong_scheme(address: &crate::sink::Address, scheme: &str) -> crate::sink::SinkError {
    crate::sink::SinkError::Unsupported(format!("the {scheme} factory cannot open `{address}`"))
}
