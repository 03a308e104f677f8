//! `can://IFACE?fd=1`: messages as CAN or CAN FD transfers (`PROTOCOL.md` §7), through the
//! protocol crate's `Segmenter` and `Reassembler`, over a [`CanBus`] (a SocketCAN raw
//! socket, [`SocketCan`], or a test double).
//!
//! - **Transmit queue full** (`ENOBUFS`, `WouldBlock`): the frame is retried after
//!   [`TX_RETRY_FIRST`], doubling up to [`TX_RETRY_MAX`], for at most [`TX_BUDGET`] per
//!   message; then the rest of the transfer is dropped ([`DropReason::TxQueueFull`], counted;
//!   a receiver discards the partial transfer at the next start frame).
//! - **Bus-off / interface down** (an error frame with bus-off, `ENETDOWN` on write or
//!   read): sending pauses for a backoff from [`BUS_OFF_FIRST`] doubling to
//!   [`BUS_OFF_MAX`]; frames in that time are dropped ([`DropReason::BusOff`]) and counted.
//!   The kernel (or `ip link set can0 type can restart-ms N`) restarts the controller; the
//!   first successful write resets the backoff.
//! - **Interface gone** (`ENODEV`/`ENXIO` after opening): [`LinkError::Lost`], so the
//!   session reopens with backoff. A missing interface at start (`ENODEV`) is a clear error
//!   naming it; a kernel without PF_CAN (`EAFNOSUPPORT`) says so.
//! - Only frames from devices to this host's node id (`node`, identifier bits 8..2) are
//!   received (a kernel filter on the real socket, a check here as well).
//! - [`CanDeviceEnd`]: the other end, for a head run on the host (`sim --listen can://..`).

mod bus;
mod device_end;
#[cfg(feature = "can")]
mod socket;
// Without the `can` feature every SocketCAN open is refused, saying so.
#[cfg(not(feature = "can"))]
#[path = "socket_off.rs"]
mod socket;

use std::io;
use std::time::{Duration, Instant};

pub use bus::{CanBus, CanRx, EAFNOSUPPORT, ENETDOWN, ENOBUFS, ENODEV, ENXIO};
pub use device_end::CanDeviceEnd;
pub use socket::SocketCan;

use super::address::{CanParams, LinkAddress, SessionParams, flag, in_range, keys, session};
use super::backoff::Backoff;
use super::wire::{CanKind, Incoming, OutMessage, Reassembler, Segmenter};
use super::{DropReason, Link, LinkError, ProtocolSink, Sent};
use crate::sink::{Address, AddressError, Sink, SinkBase, SinkError, SinkFactory};

/// First delay before retrying a frame the transmit queue refused.
pub const TX_RETRY_FIRST: Duration = Duration::from_micros(200);
/// Longest delay between retries of one frame.
pub const TX_RETRY_MAX: Duration = Duration::from_millis(5);
/// Longest time one message may spend waiting for the transmit queue.
pub const TX_BUDGET: Duration = Duration::from_millis(20);
/// First pause after bus-off.
pub const BUS_OFF_FIRST: Duration = Duration::from_millis(10);
/// Longest pause after bus-off.
pub const BUS_OFF_MAX: Duration = Duration::from_secs(1);

/// Identifier bit 9: sent by a device.
const FROM_DEVICE_BIT: u32 = 1 << 9;

/// The host node id of an identifier (bits 8..2, `PROTOCOL.md` §7.1).
fn node_of(id: u32) -> u8 {
    ((id >> 2) & 0x7F) as u8
}

/// What a [`CanLink`] opens.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CanConfig {
    /// The interface (`can0`, `vcan0`).
    pub iface: String,
    /// Classic or FD.
    pub can: CanParams,
}

/// Counters of one CAN link (since it was opened).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CanCounters {
    /// CAN frames written.
    pub frames_sent: u64,
    /// Writes refused with a full transmit queue (each retry counts).
    pub tx_queue_full: u64,
    /// Messages given up after [`TX_BUDGET`] of full queue.
    pub transfers_dropped: u64,
    /// Bus-off (or interface-down) events.
    pub bus_off: u64,
    /// Messages dropped because the bus was off.
    pub dropped_bus_off: u64,
    /// Other error frames received.
    pub error_frames: u64,
    /// CAN frames received (from devices).
    pub frames_received: u64,
}

/// CAN transfers over a [`CanBus`].
#[derive(Debug)]
pub struct CanLink<B: CanBus = SocketCan> {
    bus: B,
    name: String,
    kind: CanKind,
    fd: bool,
    reassembler: Reassembler,
    counters: CanCounters,
    bus_off_until: Option<Instant>,
    bus_off_backoff: Backoff,
    node: u8,
    opened: Instant,
}

fn open_error(iface: &str, e: io::Error) -> LinkError {
    match e.raw_os_error() {
        Some(ENODEV) => LinkError::NotFound(format!("CAN interface {iface} does not exist")),
        Some(EAFNOSUPPORT) => LinkError::NotFound(format!(
            "CAN interface {iface}: this kernel has no SocketCAN (PF_CAN) support"
        )),
        _ => LinkError::Io {
            link: format!("can://{iface}"),
            source: e,
        },
    }
}

impl<B: CanBus> CanLink<B> {
    /// A link over an already opened bus.
    pub fn with_bus(bus: B, config: &CanConfig) -> Self {
        let kind = if config.can.fd {
            CanKind::Fd
        } else {
            CanKind::Classic
        };
        CanLink {
            bus,
            name: format!("can://{}", config.iface),
            kind,
            fd: config.can.fd,
            reassembler: Reassembler::new(kind),
            counters: CanCounters::default(),
            bus_off_until: None,
            bus_off_backoff: Backoff::new(BUS_OFF_FIRST, BUS_OFF_MAX),
            node: config.can.node,
            opened: Instant::now(),
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> CanCounters {
        self.counters
    }

    /// The bus (for tests that inspect a double).
    pub fn bus(&self) -> &B {
        &self.bus
    }

    /// The bus, mutably.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// Whether sending is paused after a bus-off.
    pub fn bus_off(&self) -> bool {
        self.bus_off_until.is_some_and(|t| Instant::now() < t)
    }

    fn enter_bus_off(&mut self) -> Duration {
        let pause = self.bus_off_backoff.next_delay();
        self.counters.bus_off += 1;
        self.bus_off_until = Some(Instant::now() + pause);
        pause
    }

    fn io(&self, source: io::Error) -> LinkError {
        LinkError::Io {
            link: self.name.clone(),
            source,
        }
    }
}

impl<B: CanBus> Link for CanLink<B> {
    const LINKS: u8 = super::wire::links::CAN;
    type Config = CanConfig;

    async fn open(config: &CanConfig) -> Result<Self, LinkError> {
        let bus = B::open(config).map_err(|e| open_error(&config.iface, e))?;
        Ok(CanLink::with_bus(bus, config))
    }

    fn describe(&self) -> &str {
        &self.name
    }

    async fn send(&mut self, message: &OutMessage) -> Result<Sent, LinkError> {
        if self.bus_off() {
            self.counters.dropped_bus_off += 1;
            return Ok(Sent::Dropped(DropReason::BusOff));
        }
        let segmenter =
            Segmenter::new(message.as_bytes(), message.priority(), self.node, self.kind)
                .map_err(|e| self.io(io::Error::new(io::ErrorKind::InvalidInput, e.to_string())))?;
        let deadline = Instant::now() + TX_BUDGET;
        let mut bytes = 0;
        for frame in segmenter {
            let mut retry = Backoff::new(TX_RETRY_FIRST, TX_RETRY_MAX);
            loop {
                match self.bus.try_send(&frame, self.fd) {
                    Ok(()) => {
                        self.counters.frames_sent += 1;
                        bytes += frame.data().len();
                        break;
                    }
                    Err(e)
                        if e.kind() == io::ErrorKind::WouldBlock
                            || e.raw_os_error() == Some(ENOBUFS) =>
                    {
                        self.counters.tx_queue_full += 1;
                        let wait = retry.next_delay();
                        if Instant::now() + wait > deadline {
                            self.counters.transfers_dropped += 1;
                            return Ok(Sent::Dropped(DropReason::TxQueueFull));
                        }
                        tokio::time::sleep(wait).await;
                    }
                    Err(e) if e.raw_os_error() == Some(ENETDOWN) => {
                        self.enter_bus_off();
                        self.counters.dropped_bus_off += 1;
                        return Ok(Sent::Dropped(DropReason::BusOff));
                    }
                    Err(e) if matches!(e.raw_os_error(), Some(ENODEV | ENXIO)) => {
                        return Err(LinkError::Lost {
                            link: self.name.clone(),
                            source: e,
                        });
                    }
                    Err(e) => return Err(self.io(e)),
                }
            }
        }
        self.bus_off_until = None;
        self.bus_off_backoff.reset();
        Ok(Sent::Wire(bytes))
    }

    async fn recv(&mut self) -> Result<Incoming, LinkError> {
        loop {
            match self.bus.try_recv() {
                Ok(CanRx::Frame(frame)) => {
                    if frame.id & FROM_DEVICE_BIT == 0 || node_of(frame.id) != self.node {
                        continue;
                    }
                    self.counters.frames_received += 1;
                    let now_us = self.opened.elapsed().as_micros() as u64;
                    match self.reassembler.push(&frame, now_us) {
                        Some(Ok(m)) => {
                            let bytes = self.reassembler.last_message_bytes();
                            return Ok(Incoming::received(m, bytes));
                        }
                        Some(Err(e)) => return Ok(Incoming::Rejected(e)),
                        None => {}
                    }
                }
                Ok(CanRx::BusOff) => {
                    let pause = self.enter_bus_off();
                    return Ok(Incoming::Notice(format!(
                        "{}: bus-off; sending paused for {} ms",
                        self.name,
                        pause.as_millis()
                    )));
                }
                Ok(CanRx::Error(text)) => {
                    self.counters.error_frames += 1;
                    return Ok(Incoming::Notice(format!(
                        "{}: error frame: {text}",
                        self.name
                    )));
                }
                Ok(CanRx::Ignored) => {}
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    self.bus.readable().await.map_err(|e| self.io(e))?;
                }
                Err(e) if e.raw_os_error() == Some(ENETDOWN) => {
                    let pause = self.enter_bus_off();
                    // Reads fail for as long as the interface is down: wait before the next.
                    tokio::time::sleep(pause).await;
                    return Ok(Incoming::Notice(format!(
                        "{}: interface down; sending paused for {} ms",
                        self.name,
                        pause.as_millis()
                    )));
                }
                Err(e) if matches!(e.raw_os_error(), Some(ENODEV | ENXIO)) => {
                    return Err(LinkError::Lost {
                        link: self.name.clone(),
                        source: e,
                    });
                }
                Err(e) => return Err(self.io(e)),
            }
        }
    }
}

/// Parses a `can://IFACE` address: the interface, `fd`, `node` and the session parameters.
pub(super) fn parse(a: &Address) -> Result<LinkAddress, AddressError> {
    a.expect_no_credentials()?;
    a.expect_keys(&keys(&["fd", "node"]))?;
    let iface = a.target();
    let ok = !iface.is_empty()
        && iface.len() <= 15
        && iface
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
    if !ok {
        return Err(a.bad_value(
            "target",
            iface,
            "expected a network interface name of 1..=15 letters, digits, _ - .",
        ));
    }
    Ok(LinkAddress::Can {
        iface: iface.to_string(),
        can: CanParams {
            fd: flag(a, "fd")?.unwrap_or(false),
            node: match a.param::<u32>("node")? {
                None => 0,
                Some(n) => in_range(a, "node", n, 0, 127)? as u8,
            },
        },
        session: session(a)?,
    })
}

/// The `can` scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct CanFactory;

impl SinkFactory for CanFactory {
    fn scheme(&self) -> &'static str {
        "can"
    }

    fn usage(&self) -> &'static str {
        "can://IFACE[?fd=0|1&head=N&hb=MS&key=MS]"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        match parse(address)? {
            LinkAddress::Can {
                iface,
                can,
                session,
            } => Ok(SinkBase::boxed(can_sink(
                address.as_str(),
                iface,
                can,
                session,
            ))),
            _ => Err(super::wrong_scheme(address, "can")),
        }
    }
}

/// The protocol sink of a CAN address (over SocketCAN).
pub fn can_sink(
    address: &str,
    iface: String,
    can: CanParams,
    session: SessionParams,
) -> ProtocolSink<CanLink<SocketCan>> {
    ProtocolSink::new(address, CanConfig { iface, can }, session)
}
