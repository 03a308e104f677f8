//! `loopback` and `loopback://NAME`: an in-process link.
//!
//! The host side is a normal [`Link`] ([`LoopbackLink`]) that carries encoded messages
//! exactly as UDP does (one message per item, no framing). The far side is a
//! [`LoopbackPeer`], which a simulated device attaches to through the [`LoopbackHub`] the
//! registry was built with ([`crate::registry::sinks_with_loopback`]). With no peer attached, frames
//! are counted and dropped ([`DropReason::NoPeer`]). Each direction is a bounded queue of
//! [`QUEUE_LEN`] messages; a peer that stops reading loses messages
//! ([`DropReason::PeerFull`]), never blocks the host.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender, TrySendError};
use tokio::sync::mpsc;

use super::address::{LinkAddress, SESSION_KEYS, SessionParams, session};
use super::wire::{Incoming, Message, OutMessage, ProtocolError, decode_message};
use super::{DropReason, Link, LinkError, ProtocolSink, Sent};
use crate::sink::{Address, AddressError, Sink, SinkBase, SinkError, SinkFactory};

/// Messages each direction holds before it drops.
pub const QUEUE_LEN: usize = 1024;

struct Wire {
    to_device: (Sender<Vec<u8>>, Receiver<Vec<u8>>),
    to_host_tx: mpsc::Sender<Vec<u8>>,
    to_host_rx: Mutex<Option<mpsc::Receiver<Vec<u8>>>>,
    peer_attached: AtomicBool,
    host_open: AtomicBool,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Wire {
    fn new() -> Self {
        let (to_host_tx, to_host_rx) = mpsc::channel(QUEUE_LEN);
        Wire {
            to_device: crossbeam_channel::bounded(QUEUE_LEN),
            to_host_tx,
            to_host_rx: Mutex::new(Some(to_host_rx)),
            peer_attached: AtomicBool::new(false),
            host_open: AtomicBool::new(false),
        }
    }
}

/// Named loopback endpoints shared by the links a registry opens and the peers a simulator
/// attaches. Clones share the same endpoints; nothing is global to the process.
#[derive(Clone, Default)]
pub struct LoopbackHub {
    wires: Arc<Mutex<HashMap<String, Arc<Wire>>>>,
}

impl std::fmt::Debug for LoopbackHub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<String> = lock(&self.wires).keys().cloned().collect();
        f.debug_struct("LoopbackHub")
            .field("endpoints", &names)
            .finish()
    }
}

/// Why a peer could not attach or a link could not open.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("loopback `{name}`: {reason}")]
pub struct LoopbackError {
    /// The endpoint.
    pub name: String,
    /// What is wrong.
    pub reason: String,
}

impl LoopbackHub {
    /// A hub with no endpoints.
    pub fn new() -> Self {
        LoopbackHub::default()
    }

    fn wire(&self, name: &str) -> Arc<Wire> {
        lock(&self.wires)
            .entry(name.to_string())
            .or_insert_with(|| Arc::new(Wire::new()))
            .clone()
    }

    /// Attaches the device side of endpoint `name` (`default` is what a bare `loopback`
    /// address uses). One peer per endpoint at a time; dropping it detaches.
    pub fn attach(&self, name: &str) -> Result<LoopbackPeer, LoopbackError> {
        let wire = self.wire(name);
        if wire.peer_attached.swap(true, Ordering::AcqRel) {
            return Err(LoopbackError {
                name: name.to_string(),
                reason: "a peer is already attached".to_string(),
            });
        }
        Ok(LoopbackPeer {
            wire,
            name: name.to_string(),
        })
    }

    /// Opens the host side of endpoint `name` directly (what `loopback://NAME` does).
    pub fn open_link(&self, name: &str) -> Result<LoopbackLink, LinkError> {
        let wire = self.wire(name);
        let rx = lock(&wire.to_host_rx).take().ok_or_else(|| LinkError::Io {
            link: format!("loopback://{name}"),
            source: std::io::Error::new(
                std::io::ErrorKind::AddrInUse,
                "another host link holds this endpoint",
            ),
        })?;
        wire.host_open.store(true, Ordering::Release);
        Ok(LoopbackLink {
            wire,
            rx: Some(rx),
            name: format!("loopback://{name}"),
        })
    }
}

/// The device side of a loopback endpoint: thread-safe (`Send + Sync`), blocking or
/// non-blocking, bytes or decoded messages.
pub struct LoopbackPeer {
    wire: Arc<Wire>,
    name: String,
}

impl std::fmt::Debug for LoopbackPeer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopbackPeer")
            .field("name", &self.name)
            .finish()
    }
}

impl LoopbackPeer {
    /// The endpoint's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The queue of encoded messages from the host (for `crossbeam_channel::select!`).
    pub fn receiver(&self) -> &Receiver<Vec<u8>> {
        &self.wire.to_device.1
    }

    /// The next encoded message from the host, if one is waiting.
    pub fn try_recv(&self) -> Option<Vec<u8>> {
        self.wire.to_device.1.try_recv().ok()
    }

    /// The next encoded message from the host, waiting up to `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Vec<u8>> {
        self.wire.to_device.1.recv_timeout(timeout).ok()
    }

    /// The next message from the host, decoded and checked (`PROTOCOL.md` §4).
    pub fn recv_message_timeout(
        &self,
        timeout: Duration,
    ) -> Option<Result<Message, ProtocolError>> {
        self.recv_timeout(timeout)
            .map(|b| fapstream_protocol::udp::decode_datagram(&b))
    }

    /// Whether a host link has the endpoint open.
    pub fn host_connected(&self) -> bool {
        self.wire.host_open.load(Ordering::Acquire)
    }

    /// Sends encoded message bytes to the host; false if no host link is open or its queue
    /// is full (the message is lost, as on a real link).
    pub fn send(&self, bytes: &[u8]) -> bool {
        self.host_connected() && self.wire.to_host_tx.try_send(bytes.to_vec()).is_ok()
    }

    /// Encodes and sends `message` ([`LoopbackPeer::send`]).
    pub fn send_message(&self, message: &Message) -> Result<bool, ProtocolError> {
        let mut buf = [0u8; fapstream_protocol::message::MAX_SIGNED_MESSAGE_LEN];
        let n = message.encode(&mut buf)?;
        Ok(self.send(&buf[..n]))
    }
}

impl Drop for LoopbackPeer {
    fn drop(&mut self) {
        self.wire.peer_attached.store(false, Ordering::Release);
        while self.wire.to_device.1.try_recv().is_ok() {}
    }
}

/// What a [`LoopbackLink`] opens.
#[derive(Clone, Debug)]
pub struct LoopbackConfig {
    /// The hub the endpoint lives in.
    pub hub: LoopbackHub,
    /// The endpoint's name.
    pub name: String,
}

/// The host side of a loopback endpoint.
pub struct LoopbackLink {
    wire: Arc<Wire>,
    rx: Option<mpsc::Receiver<Vec<u8>>>,
    name: String,
}

impl std::fmt::Debug for LoopbackLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopbackLink")
            .field("name", &self.name)
            .finish()
    }
}

impl Drop for LoopbackLink {
    fn drop(&mut self) {
        self.wire.host_open.store(false, Ordering::Release);
        if let Some(mut rx) = self.rx.take() {
            while rx.try_recv().is_ok() {}
            *lock(&self.wire.to_host_rx) = Some(rx);
        }
    }
}

impl Link for LoopbackLink {
    const LINKS: u8 = 0;
    type Config = LoopbackConfig;

    async fn open(config: &LoopbackConfig) -> Result<Self, LinkError> {
        config.hub.open_link(&config.name)
    }

    fn describe(&self) -> &str {
        &self.name
    }

    async fn send(&mut self, message: &OutMessage) -> Result<Sent, LinkError> {
        if !self.wire.peer_attached.load(Ordering::Acquire) {
            return Ok(Sent::Dropped(DropReason::NoPeer));
        }
        let bytes = message.as_bytes();
        match self.wire.to_device.0.try_send(bytes.to_vec()) {
            Ok(()) => Ok(Sent::Wire(bytes.len())),
            Err(TrySendError::Full(_)) => Ok(Sent::Dropped(DropReason::PeerFull)),
            Err(TrySendError::Disconnected(_)) => Ok(Sent::Dropped(DropReason::NoPeer)),
        }
    }

    async fn recv(&mut self) -> Result<Incoming, LinkError> {
        match self.rx.as_mut() {
            Some(rx) => match rx.recv().await {
                Some(bytes) => Ok(decode_message(&bytes)),
                None => std::future::pending().await,
            },
            None => std::future::pending().await,
        }
    }
}

/// Parses a `loopback` or `loopback://NAME` address and the session parameters.
pub(super) fn parse(a: &Address) -> Result<LinkAddress, AddressError> {
    a.expect_no_credentials()?;
    a.expect_keys(&SESSION_KEYS)?;
    let name = if a.target().is_empty() {
        "default".to_string()
    } else {
        a.target().to_string()
    };
    Ok(LinkAddress::Loopback {
        name,
        session: session(a)?,
    })
}

/// The `loopback` scheme, over one hub.
#[derive(Debug, Clone, Default)]
pub struct LoopbackFactory {
    hub: LoopbackHub,
}

impl LoopbackFactory {
    /// Loopback links into `hub`.
    pub fn new(hub: LoopbackHub) -> Self {
        LoopbackFactory { hub }
    }
}

impl SinkFactory for LoopbackFactory {
    fn scheme(&self) -> &'static str {
        "loopback"
    }

    fn usage(&self) -> &'static str {
        "loopback[://NAME][?head=N&hb=MS&key=MS]"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        match parse(address)? {
            LinkAddress::Loopback { name, session } => Ok(SinkBase::boxed(loopback_sink(
                address.as_str(),
                self.hub.clone(),
                name,
                session,
            ))),
            _ => Err(super::wrong_scheme(address, "loopback")),
        }
    }
}

/// The protocol sink of a loopback address.
pub fn loopback_sink(
    address: &str,
    hub: LoopbackHub,
    name: String,
    session: SessionParams,
) -> ProtocolSink<LoopbackLink> {
    ProtocolSink::new(address, LoopbackConfig { hub, name }, session)
}
