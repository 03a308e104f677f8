//! `fba+tcp://HOST:PORT` and `fba+udp://HOST:PORT` as sources (`fapstream relay --from`):
//! an FBA stream as [`super::fba_sink`] sends it, decoded by the FAP layer's decoder
//! ([`super::fba_stream::FbaReader`]) and handed to the engine's clock frame by frame.
//!
//! - `fba+tcp://HOST:PORT` connects to an FBA server (fapstream's `fba+tcp` sink) and reads
//!   its stream; the stream ends with the end code or when the server closes.
//! - `fba+udp://BIND:PORT` receives the datagrams sent to BIND:PORT; with `join=HOST:PORT`
//!   it sends a datagram there every second until frames arrive (an `fba+udp` sink then
//!   adds it as a receiver and starts it with an intra frame). It ends with the end code.
//!
//! A frame holds its mask's FAPs; a FAP outside the mask keeps its last value (as a
//! protocol frame without the key-frame flag does). A corrupt stream is counted
//! (`malformed`) and skipped up to the next intra frame.

use std::io::Read;
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use fapstream_protocol::FapValues;

use super::fba_stream::FbaReader;
use super::{SourceIo, resolve, start_source};
use crate::sink::Address;
use crate::source::{Opened, Source, SourceError, SourceFactory};

/// How long a read waits before the thread looks at its stop flag.
const POLL: Duration = Duration::from_millis(20);

/// The `fba+tcp` source scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct FbaTcpSourceFactory;

/// The `fba+udp` source scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct FbaUdpSourceFactory;

impl SourceFactory for FbaTcpSourceFactory {
    fn scheme(&self) -> &'static str {
        "fba+tcp"
    }

    fn usage(&self) -> &'static str {
        "fba+tcp://HOST:PORT: an FBA stream from a server (a fapstream fba+tcp sink)"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&[])?;
        Ok(Box::new(FbaSource {
            address: address.as_str().to_string(),
            target: resolve(address, 0)?,
            udp: None,
        }))
    }
}

impl SourceFactory for FbaUdpSourceFactory {
    fn scheme(&self) -> &'static str {
        "fba+udp"
    }

    fn usage(&self) -> &'static str {
        "fba+udp://BIND:PORT[?join=HOST:PORT]: FBA datagrams sent to BIND:PORT"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&["join"])?;
        let join = match address.raw_param("join") {
            None => None,
            Some(j) => Some(j.parse::<SocketAddr>().map_err(|_| {
                address.bad_value("join", j, "expected IP:PORT of an fba+udp sink's socket")
            })?),
        };
        Ok(Box::new(FbaSource {
            address: address.as_str().to_string(),
            target: resolve(address, 0)?,
            udp: Some(join),
        }))
    }
}

/// An FBA source by address, not yet opened.
#[derive(Debug)]
pub struct FbaSource {
    address: String,
    target: SocketAddr,
    /// `Some(join)` for UDP.
    udp: Option<Option<SocketAddr>>,
}

impl Source for FbaSource {
    fn address(&self) -> &str {
        &self.address
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let io = |source| SourceError::Io {
            address: self.address.clone(),
            source,
        };
        match self.udp {
            None => {
                let stream =
                    TcpStream::connect_timeout(&self.target, Duration::from_secs(5)).map_err(io)?;
                stream.set_read_timeout(Some(POLL)).map_err(io)?;
                let sender = self.target.to_string();
                start_source(&self.address, "fapstream-source-fba", None, move |s| {
                    s.counters.set_sender(sender);
                    read_tcp(stream, s)
                })
            }
            Some(join) => {
                let socket = UdpSocket::bind(self.target).map_err(io)?;
                socket.set_read_timeout(Some(POLL)).map_err(io)?;
                start_source(&self.address, "fapstream-source-fba", None, move |s| {
                    read_udp(socket, join, s)
                })
            }
        }
    }
}

/// Feeds `bytes` to the reader and hands the frames over, folded into `state`.
fn take(reader: &mut FbaReader, bytes: &[u8], state: &mut FapValues, s: &mut SourceIo) {
    let mut frames = Vec::new();
    if let Err(e) = reader.push(bytes, &mut frames) {
        s.counters.malformed.fetch_add(1, Relaxed);
        s.counters.io_error(format!("FBA stream: {e}"));
    }
    s.counters.decoded.fetch_add(frames.len() as u64, Relaxed);
    for f in &frames {
        state.hold(f);
        s.frame(state);
    }
}

fn read_tcp(mut stream: TcpStream, mut s: SourceIo) {
    let mut reader = FbaReader::new();
    let mut state = FapValues::default();
    let mut buf = vec![0u8; 8192];
    while !s.stopped() && !reader.ended {
        match stream.read(&mut buf) {
            Ok(0) => {
                s.counters.note("the server closed the stream".into());
                break;
            }
            Ok(n) => {
                s.counters.received.fetch_add(1, Relaxed);
                take(&mut reader, &buf[..n], &mut state, &mut s);
            }
            Err(e) if is_timeout(&e) => {}
            Err(e) => {
                s.counters.io_error(format!("reading: {e}"));
                break;
            }
        }
    }
}

fn read_udp(socket: UdpSocket, join: Option<SocketAddr>, mut s: SourceIo) {
    let mut reader = FbaReader::new();
    let mut state = FapValues::default();
    let mut buf = vec![0u8; 65536];
    let mut joined_at: Option<Instant> = None;
    while !s.stopped() && !reader.ended {
        if let Some(j) = join
            && s.counters.frames.load(Relaxed) == 0
            && joined_at.is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
        {
            if let Err(e) = socket.send_to(b"join", j) {
                s.counters.io_error(format!("joining {j}: {e}"));
            }
            joined_at = Some(Instant::now());
        }
        match socket.recv_from(&mut buf) {
            Ok((n, from)) => {
                s.counters.received.fetch_add(1, Relaxed);
                if s.counters.received.load(Relaxed) == 1 {
                    s.counters.set_sender(from.to_string());
                }
                take(&mut reader, &buf[..n], &mut state, &mut s);
            }
            Err(e) if is_timeout(&e) => {}
            Err(e) => s.counters.io_error(format!("receiving: {e}")),
        }
    }
}

/// A read timeout (the thread's poll), not an error.
pub(crate) fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}
