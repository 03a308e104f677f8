//! `fba+tcp://HOST:PORT` and `fba+udp://HOST:PORT`: the `.fba` bitstream, frame by frame,
//! to visage-style players (the layout is in [`super::fba_stream`]).
//!
//! - **`fba+tcp://BIND:PORT`** listens there; every player that connects gets the header
//!   (`00 00 01 BA`) and then the stream from an intra frame made for it at once (a late
//!   joiner decodes from its first frame on), one write per frame. A player that cannot
//!   keep up (more than 256 KiB unsent) or whose connection fails is dropped and counted;
//!   it may connect again. At the end each gets the end code.
//! - **`fba+udp://HOST:PORT`** sends one datagram per frame to HOST:PORT (unicast, or a
//!   multicast group with TTL `ttl`). A datagram holding an intra frame starts with the
//!   header, so a receiver may start at any of them; other datagrams hold one inter frame.
//!   Any datagram sent *to* the sink's socket (`bind=`) makes its sender a receiver too
//!   (up to 16), with an intra frame made for it at once. A lost datagram spoils the inter
//!   frames after it until the next intra frame (the bitstream has no sequence numbers):
//!   `intra_every` bounds that.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `intra_every` | an intra frame at least every this many frames (1..=1000) | 25 |
//! | `fap_quant` | the codec's global quantiser (1..=31) | 1 |
//! | `bind` | (udp) the sink's own socket, where receivers may join | `0.0.0.0:0` |
//! | `ttl` | (udp) multicast TTL (1..=255; 1 stays on the local network) | 1 |

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use serde::Serialize;
use tokio::net::{TcpListener, TcpStream, UdpSocket};

use super::fba_stream::{FBA_END, FBA_HEADER, FbaChunker};
use super::{ranged, resolve};
use crate::fap::fba::FbaOptions;
use crate::sink::{
    Address, OutFrame, Sink, SinkBase, SinkError, SinkFactory, SinkFigures, SinkIo, StatsRecorder,
    StreamInfo,
};

/// Unsent bytes after which a TCP player is dropped as too slow.
const MAX_UNSENT: usize = 256 * 1024;
/// Receivers a UDP sink sends to at most.
const MAX_RECEIVERS: usize = 16;
/// How often unsent TCP bytes are retried.
const RETRY: Duration = Duration::from_millis(10);

fn options(address: &Address) -> Result<FbaOptions, SinkError> {
    Ok(FbaOptions {
        intra_period: ranged(address, "intra_every", 25u32, 1..=1000, "frames")?,
        fap_quant: ranged(address, "fap_quant", 1u8, 1..=31, "")?,
    })
}

/// The `fba+tcp` scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct FbaTcpFactory;

impl SinkFactory for FbaTcpFactory {
    fn scheme(&self) -> &'static str {
        "fba+tcp"
    }

    fn usage(&self) -> &'static str {
        "fba+tcp://BIND:PORT[?intra_every=25&fap_quant=1]: the .fba bitstream to every player that connects"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_no_credentials()?;
        address.expect_keys(&["intra_every", "fap_quant"])?;
        let bind = resolve(address, 0)?;
        Ok(SinkBase::boxed(FbaTcpSink {
            address: address.as_str().to_string(),
            bind,
            opts: options(address)?,
            listener: None,
            clients: Vec::new(),
            chunker: None,
            stats: None,
            figures: FbaFigures::default(),
        }))
    }
}

/// The `fba+udp` scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct FbaUdpFactory;

impl SinkFactory for FbaUdpFactory {
    fn scheme(&self) -> &'static str {
        "fba+udp"
    }

    fn usage(&self) -> &'static str {
        "fba+udp://HOST:PORT[?intra_every=25&fap_quant=1&bind=ADDR&ttl=1]: the .fba bitstream, one datagram per frame"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_no_credentials()?;
        address.expect_keys(&["intra_every", "fap_quant", "bind", "ttl"])?;
        let dest = resolve(address, 0)?;
        let unspecified = if dest.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let bind_text = address.raw_param("bind").unwrap_or(unspecified);
        let bind: SocketAddr = bind_text.parse().map_err(|_| {
            address.bad_value("bind", bind_text, "expected IP:PORT, e.g. 0.0.0.0:5006")
        })?;
        Ok(SinkBase::boxed(FbaUdpSink {
            address: address.as_str().to_string(),
            dest,
            bind,
            ttl: ranged(address, "ttl", 1u32, 1..=255, "")?,
            opts: options(address)?,
            socket: None,
            receivers: Vec::new(),
            chunker: None,
            stats: None,
            figures: FbaFigures::default(),
            buf: vec![0; 2048],
        }))
    }
}

/// An FBA sink's own figures (key `fba`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FbaFigures {
    /// Players (TCP) or receivers (UDP) being sent to now.
    pub receivers: usize,
    /// Players that connected, or receivers that joined, so far.
    pub joined: u64,
    /// TCP players dropped (connection failed, or too slow).
    pub dropped: u64,
    /// Frames encoded.
    pub frames: u64,
    /// Of them, intra frames.
    pub intra_frames: u64,
    /// Bitstream bytes sent (all receivers).
    pub bytes: u64,
}

impl SinkFigures for FbaFigures {
    const KEY: &'static str = "fba";

    fn summary(&self) -> String {
        format!(
            "{} frames ({} intra) to {} receivers ({} joined, {} dropped), {} bytes",
            self.frames, self.intra_frames, self.receivers, self.joined, self.dropped, self.bytes
        )
    }
}

/// Frames one chunk: counts it in `figures` and makes the chunker for the stream if it is
/// not there yet.
fn encode(
    chunker: &mut Option<FbaChunker>,
    figures: &mut FbaFigures,
    rate_hz: f64,
    opts: &FbaOptions,
    frame: &OutFrame,
) -> super::fba_stream::Chunk {
    let c = chunker.get_or_insert_with(|| FbaChunker::new(rate_hz, opts));
    let chunk = c.frame(&frame.values);
    figures.frames += 1;
    figures.intra_frames += u64::from(chunk.intra);
    chunk
}

/// One player connected to the TCP sink.
struct Player {
    stream: TcpStream,
    peer: SocketAddr,
    unsent: Vec<u8>,
    started: bool,
}

impl Player {
    /// Writes what it can of `unsent` without blocking; the bytes written, or the error.
    fn flush(&mut self) -> std::io::Result<usize> {
        let mut total = 0;
        while !self.unsent.is_empty() {
            match self.stream.try_write(&self.unsent) {
                Ok(n) => {
                    self.unsent.drain(..n);
                    total += n;
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) => return Err(e),
            }
        }
        Ok(total)
    }
}

/// The TCP sink (see the module documentation).
pub struct FbaTcpSink {
    address: String,
    bind: SocketAddr,
    opts: FbaOptions,
    listener: Option<TcpListener>,
    clients: Vec<Player>,
    chunker: Option<FbaChunker>,
    stats: Option<(StatsRecorder, f64)>,
    figures: FbaFigures,
}

impl FbaTcpSink {
    fn stats(&self) -> &StatsRecorder {
        &self.stats.as_ref().expect("opened").0
    }

    /// Flushes every player; drops the failed and the too slow.
    fn flush_all(&mut self) {
        let mut k = 0;
        while k < self.clients.len() {
            let p = &mut self.clients[k];
            let why = match p.flush() {
                Ok(n) => {
                    self.figures.bytes += n as u64;
                    (p.unsent.len() > MAX_UNSENT).then(|| "too slow: 256 KiB unsent".to_string())
                }
                Err(e) => Some(e.to_string()),
            };
            if let Some(why) = why {
                let p = self.clients.swap_remove(k);
                self.figures.dropped += 1;
                self.stats().error(format!(
                    "{}: player {} dropped: {why}",
                    self.address, p.peer
                ));
            } else {
                k += 1;
            }
        }
        self.figures.receivers = self.clients.len();
        self.stats().set_connected(!self.clients.is_empty());
        let f = self.figures.clone();
        self.stats().publish(&f);
    }
}

impl SinkIo for FbaTcpSink {
    type Event = std::io::Result<(TcpStream, SocketAddr)>;

    fn address(&self) -> &str {
        &self.address
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let listener = TcpListener::bind(self.bind)
            .await
            .map_err(|e| SinkError::Io {
                context: format!("{}: listening on {}", self.address, self.bind),
                source: e,
            })?;
        self.listener = Some(listener);
        self.stats = Some((stats.clone(), stream.rate_hz));
        stats.publish(&self.figures);
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        let rate = self.stats.as_ref().map_or(25.0, |s| s.1);
        let chunk = encode(
            &mut self.chunker,
            &mut self.figures,
            rate,
            &self.opts,
            frame,
        );
        let mut delivered = false;
        for p in &mut self.clients {
            p.started |= chunk.intra;
            if p.started {
                p.unsent.extend_from_slice(&chunk.bytes);
                delivered = true;
            }
        }
        if delivered {
            self.stats().frame_sent(chunk.intra);
        }
        self.flush_all();
    }

    fn next_tick(&self) -> Option<Instant> {
        self.clients
            .iter()
            .any(|p| !p.unsent.is_empty())
            .then(|| Instant::now() + RETRY)
    }

    async fn tick(&mut self, _now: Instant) {
        self.flush_all();
    }

    async fn wait(&mut self) -> Self::Event {
        match &self.listener {
            Some(l) => l.accept().await,
            None => std::future::pending().await,
        }
    }

    async fn event(&mut self, event: Self::Event) {
        match event {
            Ok((stream, peer)) => {
                let _ = stream.set_nodelay(true);
                self.clients.push(Player {
                    stream,
                    peer,
                    unsent: FBA_HEADER.to_vec(),
                    started: false,
                });
                if let Some(c) = self.chunker.as_mut() {
                    c.force_intra();
                }
                self.figures.joined += 1;
                self.flush_all();
            }
            Err(e) => self
                .stats()
                .error(format!("{}: accepting a player: {e}", self.address)),
        }
    }

    async fn finish(&mut self) {
        for p in &mut self.clients {
            if p.started {
                p.unsent.extend_from_slice(&FBA_END);
            }
        }
        let deadline = Instant::now() + Duration::from_millis(500);
        while self.clients.iter().any(|p| !p.unsent.is_empty()) && Instant::now() < deadline {
            self.flush_all();
            tokio::time::sleep(RETRY).await;
        }
        self.flush_all();
        for mut p in self.clients.drain(..) {
            let _ = tokio::io::AsyncWriteExt::shutdown(&mut p.stream).await;
        }
        self.figures.receivers = 0;
        self.stats().set_connected(false);
        let f = self.figures.clone();
        self.stats().publish(&f);
    }
}

/// One receiver of the UDP sink.
#[derive(Clone, Copy, Debug)]
struct Receiver {
    addr: SocketAddr,
    started: bool,
}

/// The UDP sink (see the module documentation).
pub struct FbaUdpSink {
    address: String,
    dest: SocketAddr,
    bind: SocketAddr,
    ttl: u32,
    opts: FbaOptions,
    socket: Option<UdpSocket>,
    receivers: Vec<Receiver>,
    chunker: Option<FbaChunker>,
    stats: Option<(StatsRecorder, f64)>,
    figures: FbaFigures,
    buf: Vec<u8>,
}

impl FbaUdpSink {
    fn stats(&self) -> &StatsRecorder {
        &self.stats.as_ref().expect("opened").0
    }

    fn publish(&self) {
        let f = self.figures.clone();
        self.stats().publish(&f);
    }
}

impl SinkIo for FbaUdpSink {
    type Event = std::io::Result<SocketAddr>;

    fn address(&self) -> &str {
        &self.address
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let io = |what: String| {
            let address = self.address.clone();
            move |e| SinkError::Io {
                context: format!("{address}: {what}"),
                source: e,
            }
        };
        let socket = UdpSocket::bind(self.bind)
            .await
            .map_err(io(format!("binding {}", self.bind)))?;
        if self.dest.ip().is_multicast() && self.dest.is_ipv4() {
            socket
                .set_multicast_ttl_v4(self.ttl)
                .map_err(io("setting the multicast TTL".into()))?;
        }
        self.socket = Some(socket);
        self.receivers.push(Receiver {
            addr: self.dest,
            started: false,
        });
        self.figures.receivers = 1;
        self.stats = Some((stats.clone(), stream.rate_hz));
        stats.set_connected(true);
        self.publish();
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        let rate = self.stats.as_ref().map_or(25.0, |s| s.1);
        let chunk = encode(
            &mut self.chunker,
            &mut self.figures,
            rate,
            &self.opts,
            frame,
        );
        let mut with_header = Vec::new();
        if chunk.intra {
            with_header.extend_from_slice(&FBA_HEADER);
            with_header.extend_from_slice(&chunk.bytes);
        }
        let datagram = if chunk.intra {
            &with_header
        } else {
            &chunk.bytes
        };
        let Some(socket) = self.socket.as_ref() else {
            return;
        };
        let (mut sent, mut errors) = (0u64, Vec::new());
        for r in &mut self.receivers {
            r.started |= chunk.intra;
            if !r.started {
                continue;
            }
            match socket.send_to(datagram, r.addr).await {
                Ok(n) => {
                    sent += 1;
                    self.figures.bytes += n as u64;
                }
                Err(e) => errors.push(format!("sending to {}: {e}", r.addr)),
            }
        }
        for e in errors {
            self.stats().error(format!("{}: {e}", self.address));
        }
        if sent > 0 {
            self.stats().frame_sent(chunk.intra);
            self.stats().wrote(datagram.len());
        } else {
            self.stats().frame_dropped();
        }
        self.publish();
    }

    async fn wait(&mut self) -> Self::Event {
        let FbaUdpSink { socket, buf, .. } = self;
        match socket {
            Some(s) => s.recv_from(buf).await.map(|(_, from)| from),
            None => std::future::pending().await,
        }
    }

    async fn event(&mut self, event: Self::Event) {
        match event {
            Ok(from) if self.receivers.iter().any(|r| r.addr == from) => {}
            Ok(from) if self.receivers.len() >= MAX_RECEIVERS => self.stats().error(format!(
                "{}: receiver {from} refused: {MAX_RECEIVERS} receivers already",
                self.address
            )),
            Ok(from) => {
                self.receivers.push(Receiver {
                    addr: from,
                    started: false,
                });
                if let Some(c) = self.chunker.as_mut() {
                    c.force_intra();
                }
                self.figures.joined += 1;
                self.figures.receivers = self.receivers.len();
                self.publish();
            }
            // An ICMP "port unreachable" from a receiver not listening (yet): counted only
            // by the sends that fail.
            Err(_) => {}
        }
    }

    async fn finish(&mut self) {
        if let Some(socket) = self.socket.as_ref() {
            for r in self.receivers.iter().filter(|r| r.started) {
                let _ = socket.send_to(&FBA_END, r.addr).await;
            }
        }
        self.stats().set_connected(false);
        self.publish();
    }
}
