//! [`ZenohDeviceEnd`]: a head's end of the bus (`fapstream sim --listen
//! zenoh://fapstream/head1/frames`): subscribed to its frames key, publishing on its telemetry
//! key, with a session of its own.
//!
//! Each message comes with its sender: the publishing link's id (its attachment) as the
//! device core's [`Source::Address`], so the core binds its session to one host as it binds a
//! UDP session to an address (`PROTOCOL.md` §13.4); a publisher without an id is
//! `Source::Address(0)`. Messages not read in time beyond [`FRAME_QUEUE`] are dropped and
//! counted.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

use crossbeam_channel::{Receiver, bounded};
use fapstream_protocol::device::Source;

use super::ZenohError;
use super::address::ZenohAddress;
use super::bus::{Bus, BusPool, Declared, Delivery};
use crate::sim::listen::BusEnd;

/// Messages held for the head at most.
pub const FRAME_QUEUE: usize = 1024;

/// The head's end of the bus (see the module docs).
#[derive(Debug)]
pub struct ZenohDeviceEnd {
    name: String,
    publisher: Declared,
    _subscription: Declared,
    messages: Receiver<Delivery>,
    overflow: Arc<AtomicU64>,
    sender: u64,
}

impl ZenohDeviceEnd {
    /// Opens a session for `address` and declares the head's keys. A wildcard key is refused:
    /// a head listens on its own key.
    pub fn open(address: &ZenohAddress) -> Result<ZenohDeviceEnd, ZenohError> {
        if address.frames.contains('*') {
            return Err(ZenohError::Config(format!(
                "{}: a head listens on its own key, without wildcards",
                address.frames
            )));
        }
        let bus = BusPool::shared().get(&address.bus)?;
        ZenohDeviceEnd::on(&bus, address)
    }

    /// The head's keys on an open session `bus` (several heads may share one).
    pub fn on(bus: &Bus, address: &ZenohAddress) -> Result<ZenohDeviceEnd, ZenohError> {
        let publisher = bus.publisher(&address.telemetry, address.express)?;
        let (tx, messages) = bounded(FRAME_QUEUE);
        let overflow = Arc::new(AtomicU64::new(0));
        let dropped = overflow.clone();
        let subscription = bus.subscribe(
            &address.frames,
            Box::new(move |d| {
                if tx.try_send(d).is_err() {
                    dropped.fetch_add(1, Relaxed);
                }
            }),
        )?;
        Ok(ZenohDeviceEnd {
            name: format!("zenoh://{}", address.frames),
            publisher,
            _subscription: subscription,
            messages,
            overflow,
            sender: rand::random(),
        })
    }

    /// A short description for logs.
    pub fn describe(&self) -> &str {
        &self.name
    }

    /// Messages dropped because the head did not read them in time.
    pub fn dropped(&self) -> u64 {
        self.overflow.load(Relaxed)
    }

    /// The next message within `wait`, with its sender.
    pub fn recv_timeout(&self, wait: Duration) -> Option<(Vec<u8>, Source)> {
        let d = if wait.is_zero() {
            self.messages.try_recv().ok()?
        } else {
            self.messages.recv_timeout(wait).ok()?
        };
        Some((d.bytes, sender_source(d.sender)))
    }

    /// Publishes the bytes of one message on the telemetry key.
    pub fn publish(&self, bytes: &[u8]) -> bool {
        self.publisher.put(bytes.to_vec(), self.sender).is_ok()
    }
}

/// The device end of a `zenoh://` listen address, opened; `Ok(None)` for any other scheme
/// (`fapstream sim --listen`).
pub fn bus_end(text: &str) -> Result<Option<Box<dyn BusEnd>>, ZenohError> {
    if !text.starts_with("zenoh://") {
        return Ok(None);
    }
    let address = ZenohAddress::parse_text(text, &[])?;
    Ok(Some(Box::new(ZenohDeviceEnd::open(&address)?)))
}

/// The device core's source for a publisher's id.
pub fn sender_source(sender: Option<u64>) -> Source {
    Source::Address(sender.unwrap_or(0))
}

impl BusEnd for ZenohDeviceEnd {
    fn recv(&mut self, wait: Duration) -> Option<(Vec<u8>, Source)> {
        self.recv_timeout(wait)
    }

    fn send(&mut self, bytes: &[u8]) -> bool {
        self.publish(bytes)
    }
}
