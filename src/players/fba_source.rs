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
//!
//! Frames pass a jitter buffer (`delay_ms=`, `late_ms=`, [`super::source_io`]) on the
//! stream's own clock: frame k of the stream is due k frame periods (the intra frames'
//! rate) after the first. Over UDP a lost datagram shifts the frames after it one period
//! early on that clock (they are released a period sooner, or at once as late), until the
//! buffer's transit estimate has moved on (two windows of
//! [`crate::source::OFFSET_WINDOW_US`]).

use std::io::Read;
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use fapstream_protocol::FapValues;

use super::fba_stream::FbaReader;
use super::{JITTER_KEYS, JitterParams, SourceIo, io_error, is_timeout, resolve, start_source};
use crate::sink::Address;
use crate::source::{Opened, Source, SourceError, SourceFactory};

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
        "fba+tcp://HOST:PORT[?delay_ms=auto|MS&late_ms=40]: an FBA stream from a server (a fapstream fba+tcp sink)"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&JITTER_KEYS)?;
        Ok(Box::new(FbaSource {
            address: address.as_str().to_string(),
            target: resolve(address, 0)?,
            udp: None,
            jitter: JitterParams::parse(address)?,
        }))
    }
}

impl SourceFactory for FbaUdpSourceFactory {
    fn scheme(&self) -> &'static str {
        "fba+udp"
    }

    fn usage(&self) -> &'static str {
        "fba+udp://BIND:PORT[?join=HOST:PORT&delay_ms=auto|MS&late_ms=40]: FBA datagrams sent to BIND:PORT"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&["join", JITTER_KEYS[0], JITTER_KEYS[1]])?;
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
            jitter: JitterParams::parse(address)?,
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
    jitter: JitterParams,
}

impl Source for FbaSource {
    fn address(&self) -> &str {
        &self.address
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let io = io_error(&self.address);
        let (name, jitter) = ("fapstream-source-fba", self.jitter);
        match self.udp {
            None => {
                let stream =
                    TcpStream::connect_timeout(&self.target, Duration::from_secs(5)).map_err(io)?;
                let sender = self.target.to_string();
                start_source(&self.address, name, jitter, move |s| {
                    s.counters.set_sender(sender);
                    read_tcp(stream, s)
                })
            }
            Some(join) => {
                let socket = UdpSocket::bind(self.target).map_err(io)?;
                start_source(&self.address, name, jitter, move |s| {
                    read_udp(socket, join, s)
                })
            }
        }
    }
}

/// The stream being read: the decoder, the held state and the stream's clock.
#[derive(Default)]
struct Stream {
    reader: FbaReader,
    state: FapValues,
    /// Frames taken so far.
    count: u64,
    /// The next frame's time on the stream's clock, µs.
    next_us: f64,
}

impl Stream {
    /// Feeds `bytes` to the reader and hands the frames over, folded into the state, each
    /// at its time on the stream's clock.
    fn take(&mut self, bytes: &[u8], s: &mut SourceIo) {
        let mut frames = Vec::new();
        if let Err(e) = self.reader.push(bytes, &mut frames) {
            s.counters.malformed.fetch_add(1, Relaxed);
            s.counters.io_error(format!("FBA stream: {e}"));
        }
        s.counters.decoded.fetch_add(frames.len() as u64, Relaxed);
        let period_us = 1e6 / self.reader.fps.max(0.1);
        for f in &frames {
            self.state.hold(f);
            s.frame(&self.state, self.count as u16, self.next_us as u64);
            self.count += 1;
            self.next_us += period_us;
        }
    }
}

fn read_tcp(mut stream: TcpStream, s: &mut SourceIo) {
    let mut fba = Stream::default();
    let mut buf = vec![0u8; 8192];
    while !s.stopped() && !fba.reader.ended {
        s.release();
        if let Err(e) = stream.set_read_timeout(Some(s.wait())) {
            s.counters
                .io_error(format!("setting the read timeout: {e}"));
            break;
        }
        match stream.read(&mut buf) {
            Ok(0) => {
                s.counters.note("the server closed the stream".into());
                break;
            }
            Ok(n) => {
                s.counters.received.fetch_add(1, Relaxed);
                fba.take(&buf[..n], s);
            }
            Err(e) if is_timeout(&e) => {}
            Err(e) => {
                s.counters.io_error(format!("reading: {e}"));
                break;
            }
        }
    }
}

fn read_udp(socket: UdpSocket, join: Option<SocketAddr>, s: &mut SourceIo) {
    let mut fba = Stream::default();
    let mut buf = vec![0u8; 65536];
    let mut joined_at: Option<Instant> = None;
    while !s.stopped() && !fba.reader.ended {
        s.release();
        if let Some(j) = join
            && s.counters.frames.load(Relaxed) == 0
            && joined_at.is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
        {
            if let Err(e) = socket.send_to(b"join", j) {
                s.counters.io_error(format!("joining {j}: {e}"));
            }
            joined_at = Some(Instant::now());
        }
        if let Err(e) = socket.set_read_timeout(Some(s.wait())) {
            s.counters
                .io_error(format!("setting the read timeout: {e}"));
            break;
        }
        match socket.recv_from(&mut buf) {
            Ok((n, from)) => {
                s.counters.received.fetch_add(1, Relaxed);
                if s.counters.received.load(Relaxed) == 1 {
                    s.counters.set_sender(from.to_string());
                }
                fba.take(&buf[..n], s);
            }
            Err(e) if is_timeout(&e) => {}
            Err(e) => s.counters.io_error(format!("receiving: {e}")),
        }
    }
}
