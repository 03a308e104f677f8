//! `vaps://HOST[:4150]` as a source (`fapstream relay --from vaps://...`): fapstream as a
//! VAPS client, the way VREng's humanoid is one. It binds a UDP port, sends
//! `setup p=<port> r=<rate> ` and then `play [f=<file>]` as two writes, and reads the
//! datagrams ([`super::vaps_wire::parse_datagram`]): the header (a `2.0` stream's values are
//! divided by 20, as VREng does, to get 2.1 values), then one frame each, handed to the
//! engine's clock as they come (a FAP outside a frame's mask keeps its last value). The
//! stream ends with the empty datagram or when the server closes the TCP session; on stop,
//! `teardown` is sent. Datagrams from another address than the server's are ignored.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `port` | the local UDP port frames are asked to (0: any free one) | 0 |
//! | `rate` | the rate asked for, frames/s (0.1..=1000) | 25 |
//! | `file` | the file name sent with `play f=` (none: a bare `play`) | none |

use std::io::{Read, Write};
use std::net::{IpAddr, SocketAddr, TcpStream, UdpSocket};
use std::sync::atomic::Ordering::Relaxed;
use std::time::Duration;

use fapstream_protocol::FapValues;

use super::fba_source::is_timeout;
use super::vaps_wire::{Datagram, VAPS_PORT, parse_datagram};
use super::{SourceIo, ranged, resolve, start_source};
use crate::sink::Address;
use crate::source::{Opened, Source, SourceError, SourceFactory};

/// How long a read waits before the thread looks at its stop flag and the TCP session.
const POLL: Duration = Duration::from_millis(20);

/// The `vaps` source scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct VapsSourceFactory;

impl SourceFactory for VapsSourceFactory {
    fn scheme(&self) -> &'static str {
        "vaps"
    }

    fn usage(&self) -> &'static str {
        "vaps://HOST[:4150][?port=0&rate=25&file=NAME]: frames from a VAPS server, as VREng takes them"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&["port", "rate", "file"])?;
        let file = address.raw_param("file").map(str::to_string);
        if let Some(f) = &file
            && (f.is_empty() || f.contains(char::is_whitespace))
        {
            return Err(address
                .bad_value("file", f, "expected a file name without spaces")
                .into());
        }
        Ok(Box::new(VapsSource {
            address: address.as_str().to_string(),
            server: resolve(address, VAPS_PORT)?,
            port: ranged(address, "port", 0u16, 0..=u16::MAX, "")?,
            rate: ranged(address, "rate", 25.0f64, 0.1..=1000.0, "frames/s")?,
            file,
        }))
    }
}

/// A VAPS source by address, not yet connected.
#[derive(Debug)]
pub struct VapsSource {
    address: String,
    server: SocketAddr,
    port: u16,
    rate: f64,
    file: Option<String>,
}

impl Source for VapsSource {
    fn address(&self) -> &str {
        &self.address
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let io = |source| SourceError::Io {
            address: self.address.clone(),
            source,
        };
        let any: IpAddr = if self.server.is_ipv4() {
            "0.0.0.0".parse().expect("an address")
        } else {
            "::".parse().expect("an address")
        };
        let udp = UdpSocket::bind((any, self.port)).map_err(io)?;
        udp.set_read_timeout(Some(POLL)).map_err(io)?;
        let port = udp.local_addr().map_err(io)?.port();
        let mut tcp =
            TcpStream::connect_timeout(&self.server, Duration::from_secs(5)).map_err(io)?;
        let _ = tcp.set_nodelay(true);
        tcp.write_all(format!("setup p={port} r={:.2} ", self.rate).as_bytes())
            .map_err(io)?;
        // VREng writes the two commands separately; a short pause keeps them in two reads
        // for a server that reads one command per read, as VREng's does.
        std::thread::sleep(Duration::from_millis(20));
        let play = match &self.file {
            Some(f) => format!("play f={f}"),
            None => "play".to_string(),
        };
        tcp.write_all(play.as_bytes()).map_err(io)?;
        tcp.set_nonblocking(true).map_err(io)?;
        let server = self.server;
        start_source(&self.address, "fapstream-source-vaps", None, move |s| {
            s.counters.set_sender(format!("{server} (udp port {port})"));
            Receiver {
                udp,
                tcp,
                server,
                version: None,
                state: FapValues::default(),
            }
            .run(s)
        })
    }
}

/// The I/O thread's state.
struct Receiver {
    udp: UdpSocket,
    tcp: TcpStream,
    server: SocketAddr,
    /// The header's version (20 or 21), once it came.
    version: Option<u8>,
    state: FapValues,
}

impl Receiver {
    fn run(mut self, mut s: SourceIo) {
        let mut buf = vec![0u8; 65536];
        while !s.stopped() {
            if self.server_closed(&s) {
                break;
            }
            match self.udp.recv_from(&mut buf) {
                Ok((_, from)) if from.ip() != self.server.ip() => {
                    s.counters.ignored.fetch_add(1, Relaxed);
                }
                Ok((n, _)) => {
                    s.counters.received.fetch_add(1, Relaxed);
                    let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                    if !self.datagram(&text, &mut s) {
                        s.counters.note("the server ended the stream".into());
                        break;
                    }
                }
                Err(e) if is_timeout(&e) => {}
                Err(e) => s.counters.io_error(format!("receiving: {e}")),
            }
        }
        if s.stopped() {
            let _ = self.tcp.write_all(b"teardown");
        }
    }

    /// Whether the server closed the TCP session.
    fn server_closed(&mut self, s: &SourceIo) -> bool {
        let mut b = [0u8; 256];
        match self.tcp.read(&mut b) {
            Ok(0) => {
                s.counters.note("the server closed the session".into());
                true
            }
            Ok(_) => false,
            Err(e) if is_timeout(&e) => false,
            Err(e) => {
                s.counters.io_error(format!("the session: {e}"));
                true
            }
        }
    }

    /// One datagram; false at the end of the stream.
    fn datagram(&mut self, text: &str, s: &mut SourceIo) -> bool {
        match parse_datagram(text, self.version.is_some()) {
            Ok(Datagram::End) => return false,
            Ok(Datagram::Header { version, .. }) => self.version = Some(version),
            Ok(Datagram::Frame { values, .. }) => {
                s.counters.decoded.fetch_add(1, Relaxed);
                let mut v = *values;
                if self.version == Some(20) {
                    for fap in v.mask.iter().filter(|&f| f >= 3) {
                        v.values[fap - 1] = (f64::from(v.values[fap - 1]) / 20.0).round() as i32;
                    }
                }
                self.state.hold(&v);
                let state = self.state;
                s.frame(&state);
            }
            Err(e) => {
                s.counters.malformed.fetch_add(1, Relaxed);
                s.counters.io_error(format!("datagram: {e}"));
            }
        }
        true
    }
}
