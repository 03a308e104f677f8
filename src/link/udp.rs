//! `udp://HOST:PORT`: one message per datagram (`PROTOCOL.md` §6.2) on a connected socket;
//! replies are read from the same socket. An ICMP port-unreachable (nobody listening yet)
//! surfaces as `ECONNREFUSED` on a later send or receive: it is counted, never fatal.

use std::io;

use tokio::net::UdpSocket;

use super::address::{LinkAddress, SESSION_KEYS, SessionParams, session};
use super::wire::{Incoming, MAX_SIGNED_MESSAGE_LEN, OutMessage, decode_message};
use super::{Link, LinkError, ProtocolSink, Sent};
use crate::sink::{Address, AddressError, Sink, SinkBase, SinkError, SinkFactory};

/// Where a [`UdpLink`] sends.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UdpConfig {
    /// `HOST:PORT`, resolved when the link opens.
    pub target: String,
}

/// A connected UDP socket.
#[derive(Debug)]
pub struct UdpLink {
    socket: UdpSocket,
    name: String,
    buf: Box<[u8; MAX_SIGNED_MESSAGE_LEN + 1]>,
}

impl UdpLink {
    /// The local address the socket is bound to.
    pub fn local_addr(&self) -> io::Result<std::net::SocketAddr> {
        self.socket.local_addr()
    }

    /// The link's error for a socket error; a refusal (an ICMP port unreachable for an
    /// earlier datagram) says that nothing listens at the far end.
    fn io_error(&self, e: io::Error) -> LinkError {
        let source = if e.kind() == io::ErrorKind::ConnectionRefused {
            io::Error::new(
                e.kind(),
                "port unreachable (ICMP): nothing listening at the far end",
            )
        } else {
            e
        };
        LinkError::Io {
            link: self.name.clone(),
            source,
        }
    }
}

impl Link for UdpLink {
    const LINKS: u8 = super::wire::links::UDP;
    type Config = UdpConfig;

    async fn open(config: &UdpConfig) -> Result<Self, LinkError> {
        let name = format!("udp://{}", config.target);
        let mut addrs = tokio::net::lookup_host(&config.target)
            .await
            .map_err(|e| LinkError::NotFound(format!("{name}: cannot resolve the host: {e}")))?;
        let peer = addrs
            .next()
            .ok_or_else(|| LinkError::NotFound(format!("{name}: the host has no address")))?;
        let local: std::net::SocketAddr = if peer.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let io_err = |source| LinkError::Io {
            link: name.clone(),
            source,
        };
        let socket = UdpSocket::bind(local).await.map_err(io_err)?;
        socket.connect(peer).await.map_err(io_err)?;
        Ok(UdpLink {
            socket,
            name,
            buf: Box::new([0; MAX_SIGNED_MESSAGE_LEN + 1]),
        })
    }

    fn describe(&self) -> &str {
        &self.name
    }

    async fn send(&mut self, message: &OutMessage) -> Result<Sent, LinkError> {
        let bytes = message.as_bytes();
        // A refusal belongs to an earlier datagram; this one is not sent.
        self.socket
            .send(bytes)
            .await
            .map(Sent::Wire)
            .map_err(|e| self.io_error(e))
    }

    async fn recv(&mut self) -> Result<Incoming, LinkError> {
        // A refusal is not fatal: the worker counts it (the device's verdict: silent, ICMP).
        match self.socket.recv(&mut self.buf[..]).await {
            Ok(n) => Ok(decode_message(&self.buf[..n])),
            Err(e) => Err(self.io_error(e)),
        }
    }
}

/// Parses a `udp://HOST:PORT` address: its target and the session parameters.
pub(super) fn parse(a: &Address) -> Result<LinkAddress, AddressError> {
    a.expect_no_credentials()?;
    a.expect_keys(&SESSION_KEYS)?;
    Ok(LinkAddress::Udp {
        target: udp_target(a)?,
        session: session(a)?,
    })
}

fn udp_target(a: &Address) -> Result<String, AddressError> {
    let t = a.target();
    let bad = |reason: &str| a.bad_value("target", t, reason);
    let (host, port) = t
        .rsplit_once(':')
        .ok_or_else(|| bad("expected HOST:PORT"))?;
    let host_ok = if let Some(inner) = host.strip_prefix('[') {
        inner
            .strip_suffix(']')
            .is_some_and(|h| h.parse::<std::net::Ipv6Addr>().is_ok())
    } else {
        !host.is_empty()
            && !host.contains(':')
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || ".-_".contains(c))
    };
    if !host_ok {
        return Err(bad(
            "bad host (a name, an IPv4 address, or [IPv6] in brackets)",
        ));
    }
    match port.parse::<u16>() {
        Ok(p) if p != 0 => Ok(t.to_string()),
        _ => Err(bad("port must be 1..=65535")),
    }
}

/// The `udp` scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct UdpFactory;

impl SinkFactory for UdpFactory {
    fn scheme(&self) -> &'static str {
        "udp"
    }

    fn usage(&self) -> &'static str {
        "udp://HOST:PORT[?head=N&hb=MS&key=MS]"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        match parse(address)? {
            LinkAddress::Udp { target, session } => {
                Ok(SinkBase::boxed(udp_sink(address.as_str(), target, session)))
            }
            _ => Err(super::wrong_scheme(address, "udp")),
        }
    }
}

/// The protocol sink of a UDP address.
pub fn udp_sink(address: &str, target: String, session: SessionParams) -> ProtocolSink<UdpLink> {
    ProtocolSink::new(address, UdpConfig { target }, session)
}
