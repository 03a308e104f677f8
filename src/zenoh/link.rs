//! [`ZenohLink`]: the protocol's messages published on `fapstream/<head>/frames` and read back
//! from `fapstream/<head>/telemetry`, run by the same [`ProtocolSink`] as UDP (Hello, key
//! frames, heartbeats, acknowledged commands, time sync, signing); [`ZenohFactory`] makes its
//! sinks (`zenoh://fapstream/head1/frames?connect=tcp/HOST:7447`).
//!
//! Every message is one publication of the same bytes as one UDP datagram, tagged with the
//! link's sender id (an 8-byte attachment; the head's device core binds its session to it as
//! it binds a UDP session to an address, `PROTOCOL.md` §13.4). The links of one sink registry
//! with the same bus parameters share one Zenoh session (several heads on one session).
//! Replies beyond [`REPLY_QUEUE`] not yet read are dropped and counted as rejected.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

use tokio::sync::mpsc;

use super::address::ZenohAddress;
use super::bus::{BusPool, Declared, Delivery, PutError};
use crate::link::{
    DropReason, Incoming, Link, LinkError, OutMessage, ProtocolSink, SESSION_KEYS, Sent,
    decode_message, session_params,
};
use crate::sink::{Address, Sink, SinkBase, SinkError, SinkFactory};

/// Replies held for the session at most.
pub const REPLY_QUEUE: usize = 256;

/// What a [`ZenohLink`] opens: its keys and the session's parameters (the session comes from
/// [`BusPool::shared`]).
#[derive(Clone, Debug)]
pub struct ZenohConfig {
    /// The keys and the session's parameters.
    pub address: ZenohAddress,
}

/// A publisher on the frames key and a subscription to the telemetry key.
#[derive(Debug)]
pub struct ZenohLink {
    name: String,
    publisher: Declared,
    _subscription: Declared,
    replies: mpsc::Receiver<Delivery>,
    overflow: Arc<AtomicU64>,
    reported: u64,
    sender: u64,
}

impl ZenohLink {
    /// The id this link tags its messages with.
    pub fn sender_id(&self) -> u64 {
        self.sender
    }
}

impl Link for ZenohLink {
    type Config = ZenohConfig;
    // The Hello's link bits define no message bus (PROTOCOL.md §5.1).
    const LINKS: u8 = 0;

    async fn open(config: &ZenohConfig) -> Result<Self, LinkError> {
        let a = &config.address;
        let name = format!("zenoh://{}", a.frames);
        let not_found = |e: super::ZenohError| LinkError::NotFound(format!("{name}: {e}"));
        let bus = BusPool::shared().get(&a.bus).map_err(not_found)?;
        let publisher = bus.publisher(&a.frames, a.express).map_err(not_found)?;
        let (tx, replies) = mpsc::channel(REPLY_QUEUE);
        let overflow = Arc::new(AtomicU64::new(0));
        let dropped = overflow.clone();
        let subscription = bus
            .subscribe(
                &a.telemetry,
                Box::new(move |d| {
                    if tx.try_send(d).is_err() {
                        dropped.fetch_add(1, Relaxed);
                    }
                }),
            )
            .map_err(not_found)?;
        Ok(ZenohLink {
            name,
            publisher,
            _subscription: subscription,
            replies,
            overflow,
            reported: 0,
            sender: rand::random(),
        })
    }

    fn describe(&self) -> &str {
        &self.name
    }

    async fn send(&mut self, message: &OutMessage) -> Result<Sent, LinkError> {
        let bytes = message.as_bytes();
        match self.publisher.put(bytes.to_vec(), self.sender) {
            Ok(()) => Ok(Sent::Wire(bytes.len())),
            Err(PutError::Congested) => Ok(Sent::Dropped(DropReason::Congested)),
            Err(PutError::Gone) => Err(LinkError::Lost {
                link: self.name.clone(),
                source: std::io::Error::other("the zenoh session has closed"),
            }),
        }
    }

    async fn recv(&mut self) -> Result<Incoming, LinkError> {
        let lost = self.overflow.load(Relaxed);
        if lost != self.reported {
            self.reported = lost;
            return Ok(Incoming::Notice(format!(
                "{}: {lost} replies dropped (not read in time)",
                self.name
            )));
        }
        match self.replies.recv().await {
            Some(d) => Ok(decode_message(&d.bytes)),
            None => Err(LinkError::Lost {
                link: self.name.clone(),
                source: std::io::Error::other("the zenoh subscription has ended"),
            }),
        }
    }
}

/// The `zenoh` sink scheme. Its sinks share sessions by bus parameters.
#[derive(Debug, Default, Clone, Copy)]
pub struct ZenohFactory;

impl SinkFactory for ZenohFactory {
    fn scheme(&self) -> &'static str {
        "zenoh"
    }

    fn usage(&self) -> &'static str {
        "zenoh://[USER:PASS@]fapstream/HEAD/frames[?connect=tcp/HOST:7447&listen=..&config=FILE&mode=peer|client&scouting=on&express=off&head=N&hb=MS&key=MS&keyfile=PATH]"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        if address.scheme() != "zenoh" {
            return Err(crate::link::wrong_scheme(address, "zenoh"));
        }
        let parsed = ZenohAddress::parse(address, &SESSION_KEYS)?;
        let session = session_params(address)?;
        let config = ZenohConfig { address: parsed };
        Ok(SinkBase::boxed(ProtocolSink::<ZenohLink>::new(
            address.as_str(),
            config,
            session,
        )))
    }
}
