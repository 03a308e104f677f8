//! `vaps://HOST[:4150]` as a source (`fapstream relay --from vaps://...`): fapstream as a
//! VAPS client, the way VREng's humanoid is one. It binds a UDP port, sends
//! `setup p=<port> r=<rate> ` and then `play [f=<file>]` as two writes, and reads the
//! datagrams ([`super::vaps_wire::parse_datagram`]): the header (a `2.0` stream's values are
//! divided by 20, as VREng does, to get 2.1 values), then one frame each, handed to the
//! engine's clock as they come (a FAP outside a frame's mask keeps its last value). The
//! stream ends with the empty datagram or when the server closes the TCP session; on stop,
//! `teardown` is sent. Datagrams from another address than the server's are ignored.
//!
//! Frames pass a jitter buffer ([`super::source_io`]) on the stream's own clock: the
//! header's rate and each frame's number. A server that skips frames to meet the rate asked
//! for numbers each datagram with its own tick (fapstream's does), so the smallest step
//! between consecutive numbers seen is one datagram period; a gap beyond it (a lost or
//! skipped datagram) keeps the clock right, and a datagram overtaken by a later one is put
//! back in order by its number.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `port` | the local UDP port frames are asked to (0: any free one) | 0 |
//! | `rate` | the rate asked for, frames/s (0.1..=1000) | 25 |
//! | `file` | the file name sent with `play f=` (none: a bare `play`) | none |
//! | `group` | ask for multicast to this IPv4 group (`a=GROUP t=1`), joined on the interface the server is reached by | none: unicast |
//! | `delay_ms`, `late_ms` | the jitter buffer ([`super::source_io`]) | `auto`, 40 |

use std::io::{Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpStream, UdpSocket};
use std::sync::atomic::Ordering::Relaxed;
use std::time::Duration;

use fapstream_protocol::FapValues;

use super::vaps_wire::{Datagram, VAPS_PORT, parse_datagram};
use super::{
    JITTER_KEYS, JitterParams, SourceIo, io_error, is_timeout, ranged, resolve, start_source,
};
use crate::sink::Address;
use crate::source::{Opened, Source, SourceError, SourceFactory};

/// The `vaps` source scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct VapsSourceFactory;

impl SourceFactory for VapsSourceFactory {
    fn scheme(&self) -> &'static str {
        "vaps"
    }

    fn usage(&self) -> &'static str {
        "vaps://HOST[:4150][?port=0&rate=25&file=NAME&group=IP&delay_ms=auto|MS&late_ms=40]: frames from a VAPS server, as VREng takes them"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&[
            "port",
            "rate",
            "file",
            "group",
            JITTER_KEYS[0],
            JITTER_KEYS[1],
        ])?;
        let group = match address.raw_param("group") {
            None => None,
            Some(g) => Some(
                g.parse::<Ipv4Addr>()
                    .ok()
                    .filter(Ipv4Addr::is_multicast)
                    .ok_or_else(|| {
                        address.bad_value("group", g, "expected an IPv4 multicast group")
                    })?,
            ),
        };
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
            group,
            jitter: JitterParams::parse(address)?,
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
    group: Option<Ipv4Addr>,
    jitter: JitterParams,
}

impl Source for VapsSource {
    fn address(&self) -> &str {
        &self.address
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let io = io_error(&self.address);
        let any: IpAddr = if self.server.is_ipv4() {
            "0.0.0.0".parse().expect("an address")
        } else {
            "::".parse().expect("an address")
        };
        let udp = UdpSocket::bind((any, self.port)).map_err(io)?;
        let port = udp.local_addr().map_err(io)?.port();
        let mut tcp =
            TcpStream::connect_timeout(&self.server, Duration::from_secs(5)).map_err(io)?;
        let _ = tcp.set_nodelay(true);
        let mut setup = format!("setup p={port} r={:.2} ", self.rate);
        if let Some(g) = self.group {
            let IpAddr::V4(local) = tcp.local_addr().map_err(io)?.ip() else {
                return Err(io(std::io::Error::other(format!(
                    "multicast group {g} asked of an IPv6 server"
                ))));
            };
            udp.join_multicast_v4(&g, &local).map_err(io)?;
            setup.push_str(&format!("a={g} t=1 "));
        }
        tcp.write_all(setup.as_bytes()).map_err(io)?;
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
        start_source(
            &self.address,
            "fapstream-source-vaps",
            self.jitter,
            move |s| {
                s.counters.set_sender(format!("{server} (udp port {port})"));
                Receiver {
                    udp,
                    tcp,
                    server,
                    version: None,
                    state: FapValues::default(),
                    clock: StreamClock::default(),
                }
                .run(s)
            },
        )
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
    clock: StreamClock,
}

/// The sender's clock as the stream shows it: the header's rate and the frame numbers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct StreamClock {
    /// One datagram period, µs (from the header's rate).
    period_us: f64,
    /// The last frame's number and time, µs.
    last: Option<(i64, f64)>,
    /// The smallest positive step between consecutive frame numbers seen.
    step: Option<i64>,
}

impl StreamClock {
    /// A stream at `fps` datagrams a second starts.
    fn start(fps: f64) -> Self {
        StreamClock {
            period_us: 1e6 / fps.max(0.1),
            ..StreamClock::default()
        }
    }

    /// Frame `number`'s time on the sender's clock, µs (the first frame is at 0).
    fn time_us(&mut self, number: i64) -> f64 {
        let Some((n, t)) = self.last else {
            self.last = Some((number, 0.0));
            return 0.0;
        };
        let d = number.saturating_sub(n);
        if d > 0 && self.step.is_none_or(|s| d < s) {
            self.step = Some(d);
        }
        let at = t + d as f64 / self.step.unwrap_or(1) as f64 * self.period_us;
        if d > 0 {
            self.last = Some((number, at));
        }
        at.max(0.0)
    }
}

impl Receiver {
    fn run(mut self, s: &mut SourceIo) {
        let mut buf = vec![0u8; 65536];
        while !s.stopped() {
            s.release();
            if self.server_closed(s) {
                break;
            }
            if let Err(e) = self.udp.set_read_timeout(Some(s.wait())) {
                s.counters
                    .io_error(format!("setting the read timeout: {e}"));
                break;
            }
            match self.udp.recv_from(&mut buf) {
                Ok((_, from)) if from.ip() != self.server.ip() => {
                    s.counters.ignored.fetch_add(1, Relaxed);
                }
                Ok((n, _)) => {
                    s.counters.received.fetch_add(1, Relaxed);
                    let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                    if !self.datagram(&text, s) {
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
            Ok(Datagram::Header { version, fps, .. }) => {
                self.version = Some(version);
                self.clock = StreamClock::start(fps);
                s.restart();
            }
            Ok(Datagram::Frame { values, number }) => {
                s.counters.decoded.fetch_add(1, Relaxed);
                let mut v = *values;
                if self.version == Some(20) {
                    for fap in v.mask.iter().filter(|&f| f >= 3) {
                        v.values[fap - 1] = (f64::from(v.values[fap - 1]) / 20.0).round() as i32;
                    }
                }
                self.state.hold(&v);
                let at = self.clock.time_us(number);
                let state = self.state;
                s.frame(&state, number as u16, at as u64);
            }
            Err(e) => {
                s.counters.malformed.fetch_add(1, Relaxed);
                s.counters.io_error(format!("datagram: {e}"));
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::StreamClock;

    /// A server at 25 datagrams/s numbering them with its 50 Hz ticks: 40 ms a datagram; a
    /// lost one leaves a gap of two periods; one overtaken is placed back between its
    /// neighbours.
    #[test]
    fn the_stream_clock_follows_the_numbers_at_the_header_s_rate() {
        let mut c = StreamClock::start(25.0);
        let times: Vec<f64> = [10, 12, 14, 18, 16, 20]
            .iter()
            .map(|&n| c.time_us(n))
            .collect();
        assert_eq!(times, [0.0, 40e3, 80e3, 160e3, 120e3, 200e3]);
        let mut first = StreamClock::start(10.0);
        assert_eq!(first.time_us(7), 0.0);
        assert_eq!(first.time_us(8), 100e3);
    }
}
