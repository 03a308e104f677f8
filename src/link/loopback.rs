//! `loopback` and `loopback://NAME`: an in-process link.
//!
//! The host side is a normal [`Link`] ([`LoopbackLink`]) that carries encoded messages
//! exactly as UDP does (one message per item, no framing). The far side is a
//! [`LoopbackPeer`], which a simulated device attaches to through the [`LoopbackHub`] the
//! registry was built with ([`crate::registry::sinks_with_loopback`]). With no peer attached, frames
//! are counted and dropped ([`DropReason::NoPeer`]). Each direction is a bounded queue of
//! [`QUEUE_LEN`] messages; a peer that stops reading loses messages
//! ([`DropReason::PeerFull`]), never blocks the host.
//!
//! A peer may report figures of its own ([`LoopbackPeer::publish`], a simulated head's
//! report): the host link hands them to its sink, which publishes them as its own
//! (`SinkStatus::own`). A peer that promised a final report ([`LoopbackPeer::will_report`])
//! is given up to [`REPORT_WAIT`] at shutdown ([`Link::flush`]) to send it, after the host's
//! last frames.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TrySendError};
use tokio::sync::mpsc;

use super::address::{LinkAddress, SESSION_KEYS, SessionParams, session};
use super::wire::{Incoming, Message, OutMessage, ProtocolError, decode_message};
use super::{DropReason, Link, LinkError, ProtocolSink, Sent};
use crate::sink::{
    Address, AddressError, OwnFigures, Sink, SinkBase, SinkError, SinkFactory, SinkFigures,
};

/// Messages each direction holds before it drops.
pub const QUEUE_LEN: usize = 1024;
/// How long a closing host link waits for the final report a peer promised.
pub const REPORT_WAIT: Duration = Duration::from_secs(1);

/// What a peer reported about itself.
#[derive(Default)]
struct Report {
    /// The latest figures.
    figures: Option<OwnFigures>,
    /// The peer will send final figures when the host closes.
    promised: bool,
    /// The figures are final.
    last: bool,
}

struct Wire {
    to_device: (Sender<Vec<u8>>, Receiver<Vec<u8>>),
    to_host_tx: mpsc::Sender<Vec<u8>>,
    to_host_rx: Mutex<Option<mpsc::Receiver<Vec<u8>>>>,
    peer_attached: AtomicBool,
    host_open: AtomicBool,
    /// The host link has sent its last message (set by its flush at shutdown).
    host_done: AtomicBool,
    report: Mutex<Report>,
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
            host_done: AtomicBool::new(false),
            report: Mutex::new(Report::default()),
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
        wire.host_done.store(false, Ordering::Release);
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

impl LoopbackPeer {
    /// Promises a final report: the host link, closing, waits up to [`REPORT_WAIT`] for
    /// [`LoopbackPeer::publish_final`].
    pub fn will_report(&self) {
        lock(&self.wire.report).promised = true;
    }

    /// Publishes the peer's figures (replacing the previous ones); the host link's sink
    /// shows them as its own under [`SinkFigures::KEY`]. An unserialisable report is dropped.
    pub fn publish<F: SinkFigures>(&self, figures: &F) {
        self.set_report(figures, false);
    }

    /// Publishes the peer's final figures (after the host's last messages arrived).
    pub fn publish_final<F: SinkFigures>(&self, figures: &F) {
        self.set_report(figures, true);
    }

    fn set_report<F: SinkFigures>(&self, figures: &F, last: bool) {
        if let Ok(own) = OwnFigures::of(figures) {
            let mut r = lock(&self.wire.report);
            r.figures = Some(own);
            r.last |= last;
        }
    }

    /// Whether the host link has sent its last message (it is waiting for a final report).
    pub fn host_finished(&self) -> bool {
        self.wire.host_done.load(Ordering::Acquire)
    }
}

impl Drop for LoopbackPeer {
    fn drop(&mut self) {
        self.wire.peer_attached.store(false, Ordering::Release);
        while self.wire.to_device.1.try_recv().is_ok() {}
        // The figures stay for the host to read; the next peer makes its own promise.
        let mut r = lock(&self.wire.report);
        r.promised = false;
        r.last = false;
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

    async fn flush(&mut self) -> Result<(), LinkError> {
        self.wire.host_done.store(true, Ordering::Release);
        let until = Instant::now() + REPORT_WAIT;
        let waiting = || {
            let r = lock(&self.wire.report);
            r.promised && !r.last
        };
        while self.wire.peer_attached.load(Ordering::Acquire) && Instant::now() < until && waiting()
        {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        Ok(())
    }

    fn peer_figures(&self) -> Option<OwnFigures> {
        lock(&self.wire.report).figures.clone()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Figures {
        n: u32,
    }

    impl SinkFigures for Figures {
        const KEY: &'static str = "peer";
        fn summary(&self) -> String {
            format!("n {}", self.n)
        }
    }

    fn block_on<F: std::future::Future>(f: F) -> F::Output {
        tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap()
            .block_on(f)
    }

    #[test]
    fn the_closing_link_waits_for_the_final_report_a_peer_promised() {
        let hub = LoopbackHub::new();
        let peer = hub.attach("p").unwrap();
        let mut link = hub.open_link("p").unwrap();
        assert_eq!(link.peer_figures(), None);
        peer.will_report();
        peer.publish(&Figures { n: 1 });
        assert_eq!(link.peer_figures().unwrap().summary, "n 1");
        let reporter = std::thread::spawn(move || {
            while !peer.host_finished() {
                std::thread::sleep(Duration::from_millis(1));
            }
            std::thread::sleep(Duration::from_millis(50));
            peer.publish_final(&Figures { n: 2 });
            peer
        });
        let started = Instant::now();
        block_on(link.flush()).unwrap();
        let own = link.peer_figures().unwrap();
        assert_eq!((own.key, own.summary.as_str()), ("peer", "n 2"));
        assert_eq!(own.value["n"], 2);
        assert!(started.elapsed() >= Duration::from_millis(50));
        drop(reporter.join().unwrap());
    }

    #[test]
    fn a_peer_that_promised_nothing_does_not_hold_up_the_close() {
        let hub = LoopbackHub::new();
        let _peer = hub.attach("q").unwrap();
        let mut link = hub.open_link("q").unwrap();
        let started = Instant::now();
        block_on(link.flush()).unwrap();
        assert!(started.elapsed() < REPORT_WAIT / 2);
        assert_eq!(link.peer_figures(), None);
    }
}
