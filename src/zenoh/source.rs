//! [`ZenohSource`]: a fapstream stream taken off the bus (`fapstream relay --from
//! zenoh://fapstream/head3/frames --to serial:///dev/ttyACM0`), answered as a head would by the
//! same device side as the `udp://` source ([`crate::source::udp`]: Hello, signatures with
//! `keyfile=`, sequence order, commands, the watchdog, the jitter buffer). A gateway on the
//! head's own computer, or a recorder (`--to file://x.fap`).
//!
//! Parameters: the bus's ([`super::address`]) and the `udp://` source's (`head`, `delay_ms`,
//! `late_ms`, `keyfile`, `key_id`).

use std::time::Duration;

use fapstream_protocol::device::Source as DeviceSource;

use super::address::ZenohAddress;
use super::listen::ZenohDeviceEnd;
use crate::sink::Address;
use crate::source::udp::{DEVICE_KEYS, Datagrams, DeviceParams, start};
use crate::source::{Opened, Source, SourceError, SourceFactory};

/// The `zenoh` source scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct ZenohSourceFactory;

impl SourceFactory for ZenohSourceFactory {
    fn scheme(&self) -> &'static str {
        "zenoh"
    }

    fn usage(&self) -> &'static str {
        "zenoh://fapstream/HEAD/frames[?connect=tcp/HOST:7447&listen=..&config=FILE&head=1&delay_ms=60&late_ms=40&keyfile=PATH&key_id=N]: a fapstream stream off the bus, answered as a head"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        Ok(Box::new(ZenohSource {
            address: address.as_str().to_string(),
            zenoh: ZenohAddress::parse(address, &DEVICE_KEYS)?,
            device: DeviceParams::from_address(address)?,
        }))
    }
}

/// A Zenoh source by address, not yet subscribed.
#[derive(Debug)]
pub struct ZenohSource {
    address: String,
    zenoh: ZenohAddress,
    device: DeviceParams,
}

impl Source for ZenohSource {
    fn address(&self) -> &str {
        &self.address
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let end = ZenohDeviceEnd::open(&self.zenoh).map_err(|e| SourceError::Io {
            address: self.address.clone(),
            source: std::io::Error::other(e.to_string()),
        })?;
        start(
            &self.address,
            BusDatagrams(end),
            &self.device,
            0,
            "fapstream-source-zenoh",
        )
    }
}

/// A publisher on the bus, by its sender id.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusPeer(DeviceSource);

impl std::fmt::Display for BusPeer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            DeviceSource::Address(id) => write!(f, "zenoh publisher {id:016x}"),
            other => write!(f, "{other:?}"),
        }
    }
}

struct BusDatagrams(ZenohDeviceEnd);

impl Datagrams for BusDatagrams {
    type Peer = BusPeer;

    fn recv(
        &mut self,
        buf: &mut [u8],
        wait: Duration,
    ) -> std::io::Result<Option<(usize, BusPeer)>> {
        Ok(self.0.recv_timeout(wait).map(|(bytes, source)| {
            // Longer than the buffer: cut to its length, which the worker counts as malformed.
            let n = bytes.len().min(buf.len());
            buf[..n].copy_from_slice(&bytes[..n]);
            (n, BusPeer(source))
        }))
    }

    fn send_to(&mut self, bytes: &[u8], _to: BusPeer) -> std::io::Result<()> {
        // Published on the telemetry key: the hosts pick their session's replies.
        if self.0.publish(bytes) {
            Ok(())
        } else {
            Err(std::io::Error::other("the zenoh bus dropped the message"))
        }
    }

    fn source(peer: BusPeer) -> DeviceSource {
        peer.0
    }
}
