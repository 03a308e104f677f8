//! The device end of a link, for a head run on the host that a real host talks to
//! (`fapstream sim --listen ADDR`): the same UDP, serial and CAN implementations and the same
//! address parser ([`crate::sink::Address`], [`LinkAddress`]) as the host's links, turned
//! round.
//!
//! - `udp://HOST:PORT`: a socket bound there; each datagram is one message (one that fails
//!   the receiver's checks keeps its bytes, so the head's own receiver counts it); the caller
//!   says where each message it sends goes ([`DeviceEnd::send_to`]): receiving never moves
//!   a reply address, the device core's sender binding decides it (`PROTOCOL.md` §13.4).
//! - `serial:///dev/ttyX[?baud=N]`: the host's [`SerialLink`] itself (COBS both ways, the
//!   baud-rate budget, hang-up detection).
//! - `can://IFACE`: [`CanDeviceEnd`] (host transfers classic and FD; replies in the kind and
//!   to the node of the last host message).
//!
//! Every message received comes with its sender ([`Peer`]), which maps exactly onto the
//! device core's [`Source`] (its sender binding, `PROTOCOL.md` §13.4). Links are used inside a tokio runtime (current-thread
//! is enough); [`DeviceEnd::recv`] is cancel-safe, so it can be raced against a timer.

use std::net::{IpAddr, Ipv6Addr, SocketAddr};
use std::path::PathBuf;

use fapstream_protocol::device::Source;

use tokio::net::UdpSocket;

use super::address::LinkAddress;
use super::can::CanDeviceEnd;
use super::serial::{SerialConfig, SerialLink};
use super::wire::{Incoming, MAX_SIGNED_MESSAGE_LEN, OutMessage, decode_message};
use super::{DropReason, Link, LinkError, Sent};
use crate::sink::{Address, AddressError};

/// Where a device end listens.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ListenAddress {
    /// A UDP socket bound to `HOST:PORT`.
    Udp(String),
    /// A serial device (a pty end or a real port).
    Serial {
        /// Device path.
        path: PathBuf,
        /// Baud rate.
        baud: u32,
    },
    /// A SocketCAN interface.
    Can(String),
}

/// Why a listen address was refused.
#[derive(Debug, thiserror::Error)]
pub enum ListenAddressError {
    /// The address does not parse, or names a parameter value the links refuse.
    #[error(transparent)]
    Address(#[from] AddressError),
    /// The address is a host link's, not one a device end can listen on.
    #[error("{address}: {message}")]
    NotListenable {
        /// The address as given.
        address: String,
        /// What is wrong and what would do.
        message: String,
    },
}

/// Parameters a device end takes, by scheme (the host's session parameters make no sense
/// at the device end).
fn allowed(scheme: &str) -> &'static [&'static str] {
    match scheme {
        "serial" => &["baud"],
        _ => &[],
    }
}

impl ListenAddress {
    /// Parses `udp://127.0.0.1:9000`, `serial:///dev/pts/3?baud=115200`, `can://vcan0`.
    pub fn parse(text: &str) -> Result<ListenAddress, ListenAddressError> {
        let refuse = |message: String| ListenAddressError::NotListenable {
            address: text.to_string(),
            message,
        };
        let address = Address::parse(text)?;
        let usage = "use udp://HOST:PORT, serial:///dev/PATH[?baud=N] or can://IFACE";
        if !matches!(address.scheme(), "udp" | "serial" | "can") {
            return Err(refuse(format!(
                "cannot listen on {}: {usage}",
                address.scheme()
            )));
        }
        if let Some((key, _)) = address
            .params()
            .iter()
            .find(|(k, _)| !allowed(address.scheme()).contains(&k.as_str()))
        {
            return Err(refuse(format!("unknown option {key:?} here ({usage})")));
        }
        Ok(match LinkAddress::from_address(&address)? {
            LinkAddress::Udp { target, .. } => ListenAddress::Udp(target),
            LinkAddress::Serial { path, baud, .. } => ListenAddress::Serial { path, baud },
            LinkAddress::Can { iface, .. } => ListenAddress::Can(iface),
            _ => return Err(refuse(usage.to_string())),
        })
    }
}

/// Who sent a message, as the link knows it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Peer {
    /// A UDP sender's address.
    Udp(SocketAddr),
    /// A CAN host node id (identifier bits 8..2).
    Can(u8),
    /// The far end of a serial line (there is only one).
    Serial,
}

impl Peer {
    /// The device core's source for this peer, exactly (no folding, so no two senders
    /// collide): a UDP address and port (IPv4 as IPv4-mapped), a CAN node id, a serial line
    /// as the one point-to-point source.
    pub fn source(&self) -> Source {
        match self {
            Peer::Udp(addr) => match addr.ip() {
                IpAddr::V4(ip) => Source::udp_v4(ip.octets(), addr.port()),
                IpAddr::V6(ip) => Source::Udp {
                    ip: ip.octets(),
                    port: addr.port(),
                },
            },
            Peer::Can(node) => Source::CanNode(*node),
            Peer::Serial => Source::PointToPoint,
        }
    }

    /// The peer a device core's source names ([`Peer::source`] turned round; an IPv4-mapped
    /// UDP address as IPv4); `None` for a source no device end here has
    /// ([`Source::Address`]).
    pub fn from_source(source: Source) -> Option<Peer> {
        Some(match source {
            Source::Udp { ip, port } => {
                let ip = Ipv6Addr::from(ip);
                let ip = ip.to_ipv4_mapped().map_or(IpAddr::V6(ip), IpAddr::V4);
                Peer::Udp(SocketAddr::new(ip, port))
            }
            Source::CanNode(node) => Peer::Can(node),
            Source::PointToPoint => Peer::Serial,
            Source::Address(_) => return None,
        })
    }
}

/// One thing a device end received.
#[derive(Debug)]
pub struct Arrival {
    /// What the link's receiver made of it.
    pub incoming: Incoming,
    /// Who sent it (a rejected serial frame or CAN transfer, and a notice, without).
    pub peer: Option<Peer>,
    /// The bytes of a UDP datagram the receiver rejected, as they arrived: the head's own
    /// receiver checks and counts them too (a bad CRC reaches its `crc_errors`).
    pub rejected_bytes: Option<Vec<u8>>,
}

/// A UDP socket at the device end.
#[derive(Debug)]
struct UdpDeviceEnd {
    socket: UdpSocket,
    name: String,
    buf: Box<[u8; MAX_SIGNED_MESSAGE_LEN + 1]>,
}

/// The device end of one link (see the module docs).
#[derive(Debug)]
pub struct DeviceEnd(End);

#[derive(Debug)]
enum End {
    Udp(UdpDeviceEnd),
    Serial(Box<SerialLink>),
    Can(Box<CanDeviceEnd>),
}

impl DeviceEnd {
    /// Opens the device end at `address` (inside a tokio runtime). A port, interface or
    /// address that cannot be had is a clear error naming it.
    pub async fn open(address: &ListenAddress) -> Result<DeviceEnd, LinkError> {
        Ok(DeviceEnd(match address {
            ListenAddress::Udp(target) => {
                let name = format!("udp://{target}");
                let socket = UdpSocket::bind(target.as_str()).await.map_err(|e| {
                    LinkError::NotFound(format!("{name}: cannot bind the socket: {e}"))
                })?;
                End::Udp(UdpDeviceEnd {
                    socket,
                    name,
                    buf: Box::new([0; MAX_SIGNED_MESSAGE_LEN + 1]),
                })
            }
            ListenAddress::Serial { path, baud } => {
                let config = SerialConfig {
                    path: path.clone(),
                    baud: *baud,
                };
                End::Serial(Box::new(SerialLink::open(&config).await?))
            }
            ListenAddress::Can(iface) => End::Can(Box::new(CanDeviceEnd::open(iface)?)),
        }))
    }

    /// A short description for errors and logs.
    pub fn describe(&self) -> &str {
        match &self.0 {
            End::Udp(u) => &u.name,
            End::Serial(s) => s.describe(),
            End::Can(c) => c.describe(),
        }
    }

    /// The local address of a UDP end (e.g. after binding port 0).
    pub fn udp_local_addr(&self) -> Option<SocketAddr> {
        match &self.0 {
            End::Udp(u) => u.socket.local_addr().ok(),
            _ => None,
        }
    }

    /// Waits for the next message from a host, with its sender (a rejected serial frame or
    /// CAN transfer, or a link notice, without). Receiving moves no reply address.
    /// Cancel-safe.
    pub async fn recv(&mut self) -> Result<Arrival, LinkError> {
        match &mut self.0 {
            End::Udp(u) => {
                let (n, from) =
                    u.socket
                        .recv_from(&mut u.buf[..])
                        .await
                        .map_err(|source| LinkError::Io {
                            link: u.name.clone(),
                            source,
                        })?;
                let incoming = decode_message(&u.buf[..n]);
                let rejected_bytes =
                    matches!(incoming, Incoming::Rejected(_)).then(|| u.buf[..n].to_vec());
                Ok(Arrival {
                    incoming,
                    peer: Some(Peer::Udp(from)),
                    rejected_bytes,
                })
            }
            End::Serial(s) => Ok(Arrival {
                incoming: s.recv().await?,
                peer: Some(Peer::Serial),
                rejected_bytes: None,
            }),
            End::Can(c) => {
                let incoming = c.recv().await?;
                let peer =
                    matches!(incoming, Incoming::Received(..)).then(|| Peer::Can(c.host_node()));
                Ok(Arrival {
                    incoming,
                    peer,
                    rejected_bytes: None,
                })
            }
        }
    }

    /// Sends the bytes of one message as the head encoded them (signed or not): over UDP to
    /// `to` (a UDP peer; without one it is dropped, [`DropReason::NoPeer`]), COBS-framed on
    /// serial, one transfer on CAN (to the node of the last host transfer; `to` is not
    /// needed on either).
    pub async fn send_to(&mut self, bytes: &[u8], to: Option<Peer>) -> Result<Sent, LinkError> {
        let message = OutMessage::from_bytes(bytes).map_err(|e| LinkError::Io {
            link: self.describe().to_string(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()),
        })?;
        match &mut self.0 {
            End::Udp(u) => {
                let Some(Peer::Udp(to)) = to else {
                    return Ok(Sent::Dropped(DropReason::NoPeer));
                };
                u.socket
                    .send_to(message.as_bytes(), to)
                    .await
                    .map(Sent::Wire)
                    .map_err(|source| LinkError::Io {
                        link: u.name.clone(),
                        source,
                    })
            }
            End::Serial(s) => s.send(&message).await,
            End::Can(c) => c.send(&message).await,
        }
    }
}
