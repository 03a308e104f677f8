//! `vaps://BIND[:4150]`: fapstream as a VREng VAPS server. VREng's humanoids connect over
//! TCP and ask for frames ([`super::vaps_wire`] has the messages); each client that sent
//! `setup p=PORT r=RATE` and `play` gets the header datagram, then one datagram per frame
//! of the live stream at the lower of the stream's rate and its own (frames in between are
//! skipped, each datagram numbered with its frame's tick), unicast to the address its TCP
//! connection came from. Multicast only when the setup asks (`t=`, group `a=` or VREng's
//! 224.255.0.25), sent with TTL `ttl` (1 by default: the local network; VREng's own
//! server uses 127). `stop` or `teardown` ends the client's stream with the empty datagram
//! and closes its session, as VREng's server does; so does an unknown command (counted as
//! an error). Up to 16 clients at a time.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `ttl` | multicast TTL (1..=255) | 1 |

use std::future::poll_fn;
use std::net::{IpAddr, SocketAddr};
use std::task::Poll;

use serde::Serialize;
use tokio::net::{TcpListener, TcpStream, UdpSocket};

use super::vaps_wire::{
    Command, DEFAULT_CLIENT_RATE, DEFAULT_GROUP, Setup, VAPS_PORT, frame_datagram, header_datagram,
    parse_commands,
};
use super::{ranged, resolve};
use crate::sink::{
    Address, OutFrame, Sink, SinkBase, SinkError, SinkFactory, SinkFigures, SinkIo, StatsRecorder,
    StreamInfo,
};

/// Clients served at a time.
const MAX_CLIENTS: usize = 16;

/// The `vaps` scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct VapsFactory;

impl SinkFactory for VapsFactory {
    fn scheme(&self) -> &'static str {
        "vaps"
    }

    fn usage(&self) -> &'static str {
        "vaps://BIND[:4150][?ttl=1]: a VREng VAPS server, one UDP datagram per frame to each client"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_no_credentials()?;
        address.expect_keys(&["ttl"])?;
        Ok(SinkBase::boxed(VapsSink {
            address: address.as_str().to_string(),
            bind: resolve(address, VAPS_PORT)?,
            ttl: ranged(address, "ttl", 1u32, 1..=255, "")?,
            listener: None,
            udp: None,
            clients: Vec::new(),
            stats: None,
            stream: StreamInfo::default(),
            figures: VapsFigures::default(),
            buf: vec![0; 4096],
        }))
    }
}

/// The VAPS server's own figures (key `vaps`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VapsFigures {
    /// Clients connected now.
    pub clients: usize,
    /// Of them, being sent frames.
    pub playing: usize,
    /// Clients served so far.
    pub sessions: u64,
    /// Commands read.
    pub commands: u64,
    /// Commands refused (unknown, bad fields, play before setup).
    pub refused: u64,
    /// Frame datagrams sent (all clients).
    pub datagrams: u64,
    /// Frames skipped for a client slower than the stream.
    pub skipped: u64,
}

impl SinkFigures for VapsFigures {
    const KEY: &'static str = "vaps";

    fn summary(&self) -> String {
        format!(
            "{} datagrams to {} sessions ({} playing now), {} frames skipped for slower clients, {} commands refused",
            self.datagrams, self.sessions, self.playing, self.skipped, self.refused
        )
    }
}

/// One VREng client.
struct Client {
    stream: TcpStream,
    peer: SocketAddr,
    /// Where its datagrams go (after setup).
    dest: Option<SocketAddr>,
    /// Its rate (setup's `r=`).
    rate: f64,
    playing: bool,
    /// When its next frame is due, µs on the frames' clock.
    next_due_us: Option<u64>,
}

/// What [`SinkIo::wait`] saw.
#[derive(Debug)]
pub enum VapsEvent {
    /// A client connected (or accepting failed).
    Accepted(std::io::Result<(TcpStream, SocketAddr)>),
    /// Client `n` has something to read.
    Readable(usize),
}

/// The VAPS server (see the module documentation).
pub struct VapsSink {
    address: String,
    bind: SocketAddr,
    ttl: u32,
    listener: Option<TcpListener>,
    udp: Option<UdpSocket>,
    clients: Vec<Client>,
    stats: Option<StatsRecorder>,
    stream: StreamInfo,
    figures: VapsFigures,
    buf: Vec<u8>,
}

impl VapsSink {
    fn stats(&self) -> &StatsRecorder {
        self.stats.as_ref().expect("opened")
    }

    fn publish(&mut self) {
        self.figures.clients = self.clients.len();
        self.figures.playing = self.clients.iter().filter(|c| c.playing).count();
        let f = self.figures.clone();
        let s = self.stats();
        s.set_connected(f.playing > 0);
        s.publish(&f);
    }

    async fn send(&self, to: SocketAddr, datagram: &[u8]) -> bool {
        let Some(udp) = self.udp.as_ref() else {
            return false;
        };
        match udp.send_to(datagram, to).await {
            Ok(_) => true,
            Err(e) => {
                self.stats()
                    .error(format!("{}: sending to {to}: {e}", self.address));
                false
            }
        }
    }

    /// Ends client `i`'s session (the empty datagram first if it was playing).
    async fn close(&mut self, i: usize, why: Option<String>) {
        let c = self.clients.swap_remove(i);
        if c.playing
            && let Some(d) = c.dest
        {
            self.send(d, b"").await;
        }
        if let Some(why) = why {
            self.stats()
                .error(format!("{}: client {}: {why}", self.address, c.peer));
        }
        self.publish();
    }

    /// Applies `setup` to client `i`.
    fn setup(&mut self, i: usize, s: &Setup) -> Result<(), String> {
        if !s.bad.is_empty() {
            return Err(format!("setup fields not understood: {}", s.bad.join(" ")));
        }
        let port = s.port.ok_or("setup without p=<udp port>")?;
        let c = &mut self.clients[i];
        let ip = if s.multicast || s.group.is_some() {
            IpAddr::V4(s.group.unwrap_or(DEFAULT_GROUP))
        } else {
            c.peer.ip()
        };
        c.dest = Some(SocketAddr::new(ip, port));
        c.rate = s.rate.filter(|r| *r > 0.0).unwrap_or(DEFAULT_CLIENT_RATE);
        Ok(())
    }

    /// Starts client `i`'s stream: the header datagram.
    async fn play(&mut self, i: usize) -> Result<(), String> {
        let dest = self.clients[i].dest.ok_or("play before setup")?;
        let rate = self.stream.rate_hz.min(self.clients[i].rate);
        let header = header_datagram(&self.stream.name, rate);
        if self.send(dest, header.as_bytes()).await {
            let c = &mut self.clients[i];
            c.playing = true;
            c.next_due_us = None;
        }
        Ok(())
    }

    /// Carries out the commands of client `i`; whether its session goes on.
    async fn commands(&mut self, i: usize, text: &str) -> bool {
        for cmd in parse_commands(text) {
            self.figures.commands += 1;
            let outcome = match &cmd {
                Command::Setup(s) => match self.setup(i, s) {
                    Ok(()) if s.file.is_some() => self.play(i).await,
                    other => other,
                },
                Command::Play { .. } => self.play(i).await,
                Command::Stop | Command::Teardown => {
                    self.close(i, None).await;
                    return false;
                }
                Command::Unknown(t) => {
                    self.figures.refused += 1;
                    self.close(i, Some(format!("unknown command {t:?}: session ended")))
                        .await;
                    return false;
                }
            };
            if let Err(why) = outcome {
                self.figures.refused += 1;
                self.stats().error(format!(
                    "{}: client {}: {why}",
                    self.address, self.clients[i].peer
                ));
            }
        }
        self.publish();
        true
    }
}

impl SinkIo for VapsSink {
    type Event = VapsEvent;

    fn address(&self) -> &str {
        &self.address
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let io = |what: String, e| SinkError::Io {
            context: format!("{}: {what}", self.address),
            source: e,
        };
        let listener = TcpListener::bind(self.bind)
            .await
            .map_err(|e| io(format!("listening on {}", self.bind), e))?;
        let any = if self.bind.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let udp = UdpSocket::bind(any)
            .await
            .map_err(|e| io("binding the UDP socket".into(), e))?;
        if self.bind.is_ipv4() {
            udp.set_multicast_ttl_v4(self.ttl)
                .map_err(|e| io("setting the multicast TTL".into(), e))?;
        }
        self.listener = Some(listener);
        self.udp = Some(udp);
        self.stream = stream.clone();
        self.stats = Some(stats.clone());
        self.publish();
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        let half_period = 5e5 / self.stream.rate_hz.max(1e-3);
        let ts = frame.timestamp_us;
        let mut datagram: Option<Vec<u8>> = None;
        let mut due = Vec::new();
        for (i, c) in self.clients.iter_mut().enumerate() {
            if !c.playing {
                continue;
            }
            let period = 1e6 / c.rate.min(self.stream.rate_hz).max(1e-3);
            if c.next_due_us
                .is_some_and(|d| (ts as f64 + half_period) < d as f64)
            {
                self.figures.skipped += 1;
                continue;
            }
            let next = match c.next_due_us {
                Some(d) if (ts as f64) < d as f64 + period => d as f64 + period,
                _ => ts as f64 + period,
            };
            c.next_due_us = Some(next as u64);
            due.push(i);
        }
        let mut sent = false;
        for i in due {
            let Some(dest) = self.clients[i].dest else {
                continue;
            };
            let d = datagram
                .get_or_insert_with(|| frame_datagram(&frame.values, frame.tick).into_bytes());
            let d = d.clone();
            if self.send(dest, &d).await {
                self.figures.datagrams += 1;
                self.stats().wrote(d.len());
                sent = true;
            }
        }
        if sent {
            self.stats().frame_sent(false);
        }
        if self.figures.datagrams.is_multiple_of(25) {
            self.publish();
        }
    }

    async fn wait(&mut self) -> VapsEvent {
        let VapsSink {
            listener, clients, ..
        } = self;
        poll_fn(|cx| {
            if let Some(l) = listener.as_ref()
                && let Poll::Ready(r) = l.poll_accept(cx)
            {
                return Poll::Ready(VapsEvent::Accepted(r));
            }
            for (i, c) in clients.iter().enumerate() {
                if c.stream.poll_read_ready(cx).is_ready() {
                    return Poll::Ready(VapsEvent::Readable(i));
                }
            }
            Poll::Pending
        })
        .await
    }

    async fn event(&mut self, event: VapsEvent) {
        match event {
            VapsEvent::Accepted(Err(e)) => self
                .stats()
                .error(format!("{}: accepting a client: {e}", self.address)),
            VapsEvent::Accepted(Ok((stream, peer))) => {
                if self.clients.len() >= MAX_CLIENTS {
                    self.stats().error(format!(
                        "{}: client {peer} refused: {MAX_CLIENTS} clients already",
                        self.address
                    ));
                    return;
                }
                self.clients.push(Client {
                    stream,
                    peer,
                    dest: None,
                    rate: DEFAULT_CLIENT_RATE,
                    playing: false,
                    next_due_us: None,
                });
                self.figures.sessions += 1;
                self.publish();
            }
            VapsEvent::Readable(i) if i < self.clients.len() => {
                match self.clients[i].stream.try_read(&mut self.buf) {
                    Ok(0) => self.close(i, None).await,
                    Ok(n) => {
                        let text = String::from_utf8_lossy(&self.buf[..n]).into_owned();
                        self.commands(i, &text).await;
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                    Err(e) => self.close(i, Some(format!("reading: {e}"))).await,
                }
            }
            VapsEvent::Readable(_) => {}
        }
    }

    async fn finish(&mut self) {
        while !self.clients.is_empty() {
            self.close(self.clients.len() - 1, None).await;
        }
        self.publish();
    }
}
