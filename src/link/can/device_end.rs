//! [`CanDeviceEnd`]: the device end of a CAN bus, for a head run on the host (`sim --listen
//! can://IFACE`). It takes every host transfer, classic and FD, reassembling each kind with
//! the protocol crate's `Reassembler`, and answers with the same `Segmenter` the host link
//! uses (`PROTOCOL.md` §7), in the kind and to the host node of the last host message. A
//! message crosses as bytes both ways (signature trailer included, §10 S5).

use std::io;
use std::time::{Duration, Instant};

use super::bus::{CanRx, ENOBUFS};
use super::socket::SocketCan;
use super::{TX_BUDGET, TX_RETRY_FIRST, TX_RETRY_MAX, node_of};
use crate::link::backoff::Backoff;
use crate::link::wire::{CanKind, Incoming, OutMessage, Reassembler, Segmenter};
use crate::link::{DropReason, LinkError, Sent};

/// Frames read before the receive future yields, so a flood cannot starve the caller's
/// timers (the head's clock keeps running).
const FRAMES_BEFORE_YIELD: usize = 512;

/// The device end of a SocketCAN interface (see the module docs).
pub struct CanDeviceEnd {
    bus: SocketCan,
    name: String,
    classic: Box<Reassembler>,
    fd: Box<Reassembler>,
    reply_kind: CanKind,
    host_node: u8,
    opened: Instant,
}

impl std::fmt::Debug for CanDeviceEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CanDeviceEnd")
            .field("name", &self.name)
            .field("host_node", &self.host_node)
            .finish()
    }
}

impl CanDeviceEnd {
    /// Opens `iface` (CAN FD frames enabled, non-blocking; needs a tokio reactor).
    pub fn open(iface: &str) -> Result<CanDeviceEnd, LinkError> {
        let bus = SocketCan::open_device_end(iface).map_err(|e| super::open_error(iface, e))?;
        Ok(CanDeviceEnd {
            bus,
            name: format!("can://{iface}"),
            classic: Box::new(Reassembler::new(CanKind::Classic)),
            fd: Box::new(Reassembler::new(CanKind::Fd)),
            reply_kind: CanKind::Classic,
            host_node: 0,
            opened: Instant::now(),
        })
    }

    /// A short description (`can://vcan0`).
    pub fn describe(&self) -> &str {
        &self.name
    }

    /// The host node id of the last host message (its link-level source).
    pub fn host_node(&self) -> u8 {
        self.host_node
    }

    fn io(&self, source: io::Error) -> LinkError {
        LinkError::Io {
            link: self.name.clone(),
            source,
        }
    }

    /// Waits for the next whole host message (or a rejected transfer, or a bus notice).
    /// Cancel-safe: partial transfers stay in the reassemblers.
    pub async fn recv(&mut self) -> Result<Incoming, LinkError> {
        let mut frames = 0;
        loop {
            if frames >= FRAMES_BEFORE_YIELD {
                frames = 0;
                tokio::task::yield_now().await;
            }
            match self.bus.try_recv_kind() {
                Ok((CanRx::Frame(frame), is_fd)) => {
                    frames += 1;
                    if frame.id & super::FROM_DEVICE_BIT != 0 {
                        continue; // another device on the bus
                    }
                    let kind = if is_fd { CanKind::Fd } else { CanKind::Classic };
                    let rx = if is_fd {
                        &mut self.fd
                    } else {
                        &mut self.classic
                    };
                    let now_us = self.opened.elapsed().as_micros() as u64;
                    match rx.push(&frame, now_us) {
                        Some(Ok(m)) => {
                            self.reply_kind = kind;
                            self.host_node = node_of(frame.id);
                            return Ok(Incoming::received(m, rx.last_message_bytes()));
                        }
                        Some(Err(e)) => return Ok(Incoming::Rejected(e)),
                        None => {}
                    }
                }
                Ok((CanRx::BusOff, _)) => {
                    return Ok(Incoming::Notice(format!("{}: bus-off", self.name)));
                }
                Ok((CanRx::Error(text), _)) => {
                    return Ok(Incoming::Notice(format!(
                        "{}: error frame: {text}",
                        self.name
                    )));
                }
                Ok((CanRx::Ignored, _)) => {}
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    frames = 0;
                    use super::bus::CanBus as _;
                    self.bus.readable().await.map_err(|e| self.io(e))?;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    return Err(LinkError::Lost {
                        link: self.name.clone(),
                        source: e,
                    });
                }
            }
        }
    }

    /// Sends one message (as the head encoded it, signed or not) as one transfer at its
    /// type's priority, in the kind and to the host node of the last host message; a full
    /// transmit queue is retried for at most [`TX_BUDGET`].
    pub async fn send(&mut self, message: &OutMessage) -> Result<Sent, LinkError> {
        let segmenter = Segmenter::new(
            message.as_bytes(),
            message.priority(),
            self.host_node,
            self.reply_kind,
        )
        .map_err(|e| self.io(io::Error::new(io::ErrorKind::InvalidInput, e.to_string())))?;
        let fd = self.reply_kind == CanKind::Fd;
        let deadline = Instant::now() + TX_BUDGET;
        let mut bytes = 0;
        for frame in segmenter {
            let mut retry = Backoff::new(TX_RETRY_FIRST, TX_RETRY_MAX);
            loop {
                use super::bus::CanBus as _;
                match self.bus.try_send(&frame, fd) {
                    Ok(()) => {
                        bytes += frame.data().len();
                        break;
                    }
                    Err(e)
                        if e.kind() == io::ErrorKind::WouldBlock
                            || e.raw_os_error() == Some(ENOBUFS) =>
                    {
                        let wait: Duration = retry.next_delay();
                        if Instant::now() + wait > deadline {
                            return Ok(Sent::Dropped(DropReason::TxQueueFull));
                        }
                        tokio::time::sleep(wait).await;
                    }
                    Err(e) => return Err(self.io(e)),
                }
            }
        }
        Ok(Sent::Wire(bytes))
    }
}
