//! `udp://HOST:PORT`: a fapstream stream coming in over UDP, answered as a head would, so
//! `fapstream stream --to udp://HOST:PORT` (Hello exchange first, `PROTOCOL.md` §9) streams
//! to it.
//!
//! The session is the protocol crate's own device side: a [`Device`] around a device core
//! with one placeholder channel (the core refuses an empty calibration table; the channel
//! drives nothing, and the Hello this source sends says 0 channels and every FAP taken).
//! It answers the host's Hello (with this source's identity and the session it adopted),
//! sends Heartbeats and Telemetry, verifies signatures when a key file is given
//! (`keyfile=`: then Hello, frames and commands are accepted only signed, §10), orders
//! frames by sequence number, acknowledges commands and honours an upstream emergency stop
//! or "go to neutral" (frames meanwhile are counted, not relayed) and its frame-silence
//! watchdog (the face is handed over at neutral, as a head goes). Using it rather than the
//! message layer alone keeps one implementation of those rules for heads and relays; what
//! it cannot give, the frame's values, is read from the same verified datagram.
//!
//! Accepted frames are folded into the full state (a FAP outside a frame's mask keeps its
//! last value; a key frame sends absent FAPs to 0, §5.3), go through the [`JitterBuffer`]
//! (`delay_ms=`: sized from the measured jitter unless given, 0 = none) and are handed over to the clock thread ([`super::handover()`]).
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `head` | this source's head id (0..=254; broadcasts are taken too) | 1 |
//! | `delay_ms` | the jitter buffer's delay beyond the fastest transit (0..=2000; 0: none), or `auto`: sized from the stream's measured jitter ([`JitterBuffer::sized`], 5..=200 ms) | `auto` |
//! | `late_ms` | a frame this late past its due time is still relayed (0..=2000) | 40 |
//! | `keyfile`, `key_id` | a signing key file, as for a sink (mode 0600) | none |

use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::Duration;

use fapstream_protocol::FapMask;
use fapstream_protocol::FapValues;
use fapstream_protocol::device::{
    ApplyOutcome, ChannelConfig, Device, DeviceInfo, FapTerms, Handled, Head, HeadConfig, Mode,
    SlewLimits, TravelRange, head_values,
};
use fapstream_protocol::message::{
    AckResult, Body, FapFrame, MAX_SIGNED_MESSAGE_LEN, Message, links,
};
use fapstream_protocol::playout::Pushed;
use fapstream_protocol::signing::Signer;
use fapstream_protocol::udp::MAX_DATAGRAM_LEN;

use super::handover::{HandoverWriter, handover};
use super::jitter::JitterBuffer;
use super::status::{SourceCounters, bump};
use super::{Opened, Source, SourceError, SourceFactory, SourceHandle};
use crate::engine::now_ns;
use crate::link::keyfile;
use crate::sink::Address;

/// How long the I/O thread waits for a datagram at most before it looks at its timers
/// (device heartbeats, the watchdog), µs.
const POLL_US: u64 = 5_000;
/// The shortest wait, µs (a due frame is released within this).
const MIN_WAIT_US: u64 = 200;
/// The highest stream rate this source announces, frames/s.
const MAX_RATE_HZ: u16 = 1000;

/// The `udp` scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct UdpSourceFactory;

impl SourceFactory for UdpSourceFactory {
    fn scheme(&self) -> &'static str {
        "udp"
    }

    fn usage(&self) -> &'static str {
        "udp://HOST:PORT[?head=1&delay_ms=auto|MS&late_ms=40&keyfile=PATH&key_id=N]: a fapstream stream, answered as a head"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&DEVICE_KEYS)?;
        let target = address.target();
        let bind = target
            .to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .ok_or_else(|| {
                address.bad_value("target", target, "expected HOST:PORT, e.g. 127.0.0.1:9001")
            })?;
        Ok(Box::new(UdpSource {
            address: address.as_str().to_string(),
            bind,
            device: DeviceParams::from_address(address)?,
        }))
    }
}

/// The parameters of a source answered as a head (`udp://`, and other transports' sources).
pub const DEVICE_KEYS: [&str; 5] = ["head", "delay_ms", "late_ms", "keyfile", "key_id"];

/// What a source answered as a head is (its [`DEVICE_KEYS`]).
#[derive(Clone, Debug)]
pub struct DeviceParams {
    head_id: u8,
    /// `None`: sized from the measured jitter; `Some(0)`: no jitter buffer.
    delay_us: Option<u32>,
    late_us: u32,
    keyfile: Option<PathBuf>,
    key_id: Option<u8>,
}

impl DeviceParams {
    /// Reads the [`DEVICE_KEYS`] of `address` (defaults for the absent ones).
    pub fn from_address(address: &Address) -> Result<DeviceParams, SourceError> {
        let head_id = address.param::<u8>("head")?.unwrap_or(1);
        if head_id == 255 {
            return Err(address
                .bad_value("head", "255", "255 is the broadcast id; expected 0..=254")
                .into());
        }
        let ms = |key: &str, default: u32| -> Result<u32, SourceError> {
            let v = address.param::<u32>(key)?.unwrap_or(default);
            if v > 2000 {
                return Err(address
                    .bad_value(key, &v.to_string(), "expected 0..=2000 ms")
                    .into());
            }
            Ok(v)
        };
        // No delay given (or `auto`): sized from the stream's measured jitter.
        let delay_us = match address.raw_param("delay_ms") {
            None | Some("auto") => None,
            Some(_) => Some(ms("delay_ms", 0)? * 1000),
        };
        Ok(DeviceParams {
            head_id,
            delay_us,
            late_us: ms("late_ms", 40)? * 1000,
            keyfile: address.raw_param("keyfile").map(PathBuf::from),
            key_id: address.param::<u8>("key_id")?,
        })
    }
}

/// A UDP source by address, not yet bound.
#[derive(Debug)]
pub struct UdpSource {
    address: String,
    bind: SocketAddr,
    device: DeviceParams,
}

/// How a source answered as a head moves messages: one message per datagram, each with its
/// sender (UDP here; a message bus elsewhere).
pub trait Datagrams: Send + 'static {
    /// Who sent a message (where its answers go).
    type Peer: Copy + std::fmt::Display + Send;
    /// Waits up to `wait` for one message into `buf`: its length and sender, `None` if none.
    fn recv(
        &mut self,
        buf: &mut [u8],
        wait: Duration,
    ) -> std::io::Result<Option<(usize, Self::Peer)>>;
    /// Sends one message to `to`.
    fn send_to(&mut self, bytes: &[u8], to: Self::Peer) -> std::io::Result<()>;
    /// The device core's source for `peer` (its sender binding, `PROTOCOL.md` §13.4).
    fn source(peer: Self::Peer) -> fapstream_protocol::device::Source;
}

impl Datagrams for UdpSocket {
    type Peer = SocketAddr;

    fn recv(
        &mut self,
        buf: &mut [u8],
        wait: Duration,
    ) -> std::io::Result<Option<(usize, SocketAddr)>> {
        self.set_read_timeout(Some(wait))?;
        match self.recv_from(buf) {
            Ok(r) => Ok(Some(r)),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }

    fn send_to(&mut self, bytes: &[u8], to: SocketAddr) -> std::io::Result<()> {
        UdpSocket::send_to(self, bytes, to).map(|_| ())
    }

    fn source(peer: SocketAddr) -> fapstream_protocol::device::Source {
        crate::link::listen::Peer::Udp(peer).source()
    }
}

impl Source for UdpSource {
    fn address(&self) -> &str {
        &self.address
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let socket = UdpSocket::bind(self.bind).map_err(|source| SourceError::Io {
            address: self.address.clone(),
            source,
        })?;
        start(
            &self.address,
            socket,
            &self.device,
            links::UDP,
            "fapstream-source-udp",
        )
    }
}

/// Starts a source answered as a head on `transport`: loads the key, builds the device core
/// (its Hello announcing `link_bits`) and runs the I/O thread `thread_name`.
pub fn start<T: Datagrams>(
    address: &str,
    transport: T,
    params: &DeviceParams,
    link_bits: u8,
    thread_name: &str,
) -> Result<Opened, SourceError> {
    let address = address.to_string();
    let key = match &params.keyfile {
        Some(path) => {
            Some(
                keyfile::load(path, params.key_id).map_err(|source| SourceError::Key {
                    address: address.clone(),
                    source,
                })?,
            )
        }
        None => None,
    };
    let io = |source| SourceError::Io {
        address: address.clone(),
        source,
    };
    let head = Head::<1>::new(&[placeholder_channel()], HeadConfig::default())
        .map_err(|e| io(std::io::Error::other(format!("{e:?}"))))?;
    let mut info = DeviceInfo::new(params.head_id);
    info.max_rate_hz = MAX_RATE_HZ;
    info.links = link_bits;
    info.identity.unique_id = key.and_then(|k| k.device).unwrap_or(0);
    let mut device = Box::new(Device::new(head, info));
    if let Some(k) = &key {
        // A fresh device has room for DEVICE_KEYS (2) keys.
        let _ = device.add_key(k.signing_key(), 0);
    }
    let counters = Arc::new(SourceCounters::default());
    counters.running.store(true, Relaxed);
    let (writer, feed) = handover(counters.clone());
    let stop = Arc::new(AtomicBool::new(false));
    let worker = Worker {
        socket: transport,
        device,
        signer: key.map(|k| Signer::new(k.signing_key(), 0)),
        jitter: JitterBuffer::for_delay(params.delay_us, params.late_us),
        writer,
        counters: counters.clone(),
        stop: stop.clone(),
        peer: None,
        state: FapValues::default(),
        trips: 0,
    };
    let thread = std::thread::Builder::new()
        .name(thread_name.into())
        .spawn(move || worker.run())
        .map_err(|source| SourceError::Thread {
            address: address.clone(),
            source,
        })?;
    Ok(Opened {
        feed: Box::new(feed),
        handle: SourceHandle::new(&address, counters, stop, Some(thread)),
        rate_hz: None,
    })
}

/// The I/O thread's state.
struct Worker<T: Datagrams> {
    socket: T,
    device: Box<Device<1>>,
    signer: Option<Signer>,
    jitter: Option<Box<JitterBuffer>>,
    writer: HandoverWriter,
    counters: Arc<SourceCounters>,
    stop: Arc<AtomicBool>,
    /// Where the host's Hello came from: where Heartbeats and Telemetry go.
    peer: Option<T::Peer>,
    /// Every FAP the stream has set, held.
    state: FapValues,
    /// The device core's watchdog trips seen so far.
    trips: u32,
}

/// The one channel of the device core: FAP 3 on a unit range. It moves nothing; it exists
/// because a core without channels is refused.
fn placeholder_channel() -> ChannelConfig {
    ChannelConfig::new(
        FapTerms::one(3),
        TravelRange {
            min: -1.0,
            neutral: 0.0,
            max: 1.0,
        },
        SlewLimits {
            max_velocity: 1.0,
            max_acceleration: 1.0,
        },
    )
}

/// The upstream mode as [`super::SourceStatus::mode`] names it.
pub fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Idle => "idle",
        Mode::Following => "following",
        Mode::Watchdog => "watchdog",
        Mode::Parked => "parked",
        Mode::EmergencyStop => "emergency_stop",
    }
}

/// The device's clock: µs on the engine's clock.
fn now_us() -> u64 {
    now_ns() / 1000
}

impl<T: Datagrams> Worker<T> {
    fn run(mut self) {
        let mut buf = vec![0u8; MAX_DATAGRAM_LEN + 1];
        while !self.stop.load(Relaxed) {
            let now = now_us();
            let wait = match self.jitter.as_ref().and_then(|j| j.next_due()) {
                Some(due) => due.saturating_sub(now).min(POLL_US),
                None => POLL_US,
            };
            let wait = Duration::from_micros(wait.max(MIN_WAIT_US));
            match self.socket.recv(&mut buf, wait) {
                Ok(Some((n, from))) => self.datagram(&buf[..n], from, now_us()),
                Ok(None) => {}
                Err(e) => {
                    self.counters.io_error(format!("receiving: {e}"));
                    std::thread::sleep(wait);
                }
            }
            self.housekeeping(now_us());
        }
        self.counters.running.store(false, Relaxed);
    }

    /// One datagram from `from`: decoded, judged by the device core, relayed or counted.
    fn datagram(&mut self, bytes: &[u8], from: T::Peer, now: u64) {
        let c = &self.counters;
        bump(&c.received);
        if bytes.len() > MAX_DATAGRAM_LEN {
            bump(&c.malformed);
            return;
        }
        let msg = match Message::decode(bytes) {
            Ok(m) => m,
            Err(e) => {
                self.device.note_link_error(&e);
                bump(&c.malformed);
                return;
            }
        };
        bump(&c.decoded);
        // The sender's address is the message's source: the device core binds the session to
        // the Hello's and lets no other sender touch the stream (PROTOCOL.md §13.4).
        let source = T::source(from);
        let handled = match self.device.receive_from(bytes, source, now) {
            Ok(h) => h,
            Err(_) => {
                bump(&c.malformed);
                return;
            }
        };
        match (&handled, &msg.body) {
            (Handled::Frame(ApplyOutcome::Applied), Body::FapFrame(f)) => {
                self.accept(msg.header.seq, msg.header.timestamp_us, f, now)
            }
            (Handled::Frame(ApplyOutcome::Stale), _) => bump(&c.stale),
            (Handled::Frame(ApplyOutcome::Duplicate), _) => bump(&c.duplicate),
            (Handled::Frame(_), _) => bump(&c.stopped),
            (Handled::Targets(_), _) => bump(&c.unsupported),
            (Handled::Unauthenticated(_) | Handled::HelloUnauthenticated { .. }, _) => {
                bump(&c.unauthenticated)
            }
            (Handled::Command { ack, .. }, _) if ack.result == AckResult::Unauthenticated => {
                bump(&c.unauthenticated)
            }
            (Handled::Command { .. }, _) => {
                // Stopped or parked upstream: nothing held may reach the face later.
                if matches!(
                    self.device.head().mode(),
                    Mode::EmergencyStop | Mode::Parked
                ) && let Some(j) = self.jitter.as_mut()
                {
                    j.clear();
                }
            }
            (Handled::Hello { new_session, .. }, Body::Hello(h)) => {
                c.set_sender(format!(
                    "{from} session {:08x} at {} Hz",
                    h.session, h.max_rate_hz
                ));
                if *new_session && let Some(j) = self.jitter.as_mut() {
                    j.clear();
                }
            }
            (Handled::Ignored | Handled::Foreign | Handled::HelloRefused { .. }, _) => {
                bump(&c.ignored)
            }
            _ => {}
        }
        // Its own messages (Telemetry, Heartbeat) go only where a verified message of the
        // session came from.
        if handled.moves_reply() {
            self.peer = Some(from);
        }
        if let Some(body) = handled.reply() {
            self.send(body, from, now);
        }
    }

    /// An accepted frame: folded into the state, then held by the jitter buffer or handed
    /// over at once.
    fn accept(&mut self, seq: u16, timestamp_us: u32, frame: &FapFrame, now: u64) {
        bump(&self.counters.frames);
        self.counters.last_frame_ns.store(now_ns(), Relaxed);
        self.state.hold(&head_values(frame));
        match self.jitter.as_mut() {
            None => self.writer.publish(&self.state),
            Some(j) => {
                if let Pushed::Overflow { forced, .. } = j.push(seq, timestamp_us, self.state, now)
                {
                    self.writer.publish(&forced.payload);
                }
            }
        }
    }

    /// The device's own messages, the watchdog, the jitter buffer's due frames.
    fn housekeeping(&mut self, now: u64) {
        while let Some(m) = self.device.poll(now) {
            if let Some(peer) = self.peer {
                self.send_message(&m, peer);
            }
        }
        let trips = self.device.head().counters().watchdog_trips;
        if trips != self.trips {
            self.trips = trips;
            self.neutral();
        }
        self.counters.set_mode(mode_name(self.device.head().mode()));
        if let Some(j) = self.jitter.as_mut() {
            while let Some(r) = j.pop_due(now) {
                self.writer.publish(&r.payload);
            }
            let delay_ms = u64::from(j.config().delay_us / 1000);
            self.counters.store_jitter(delay_ms, &j.counters(), j.len());
        }
    }

    /// Upstream went silent: the face goes to neutral (every FAP set so far at 0), as the
    /// head's watchdog would send it.
    fn neutral(&mut self) {
        if let Some(j) = self.jitter.as_mut() {
            j.clear();
        }
        let mask = self.state.mask;
        self.state = FapValues {
            mask,
            ..FapValues::default()
        };
        self.writer.publish(&self.state);
        bump(&self.counters.watchdog_neutral);
    }

    fn send(&mut self, body: Body, to: T::Peer, now: u64) {
        let m = self.device.message(body, now);
        self.send_message(&m, to);
    }

    /// Encodes (signed when holding a key, except a refusal as Unauthenticated, which goes
    /// unsigned so a host without the key learns why) and sends `m` to `to`.
    fn send_message(&mut self, m: &Message, to: T::Peer) {
        let mut announced;
        let m = match &m.body {
            Body::Hello(h) => {
                // A relay has no channels of its own and takes every FAP.
                let mut hello = *h;
                hello.channel_count = 0;
                hello.faps_supported = FapMask::all();
                announced = m.clone();
                announced.body = Body::Hello(hello);
                &announced
            }
            _ => m,
        };
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let refusal = matches!(
            &m.body,
            Body::CommandAck(a) if a.result == AckResult::Unauthenticated
        );
        let encoded = m.encode(&mut buf).and_then(|n| match self.signer.as_mut() {
            Some(signer) if !refusal => {
                signer.advance_past(self.device.signature_high_water());
                signer.sign_in_place(&mut buf, n, 0)
            }
            _ => Ok(n),
        });
        let result = match encoded {
            Ok(n) => self.socket.send_to(&buf[..n], to).map(|_| ()),
            Err(e) => Err(std::io::Error::other(format!("encoding: {e:?}"))),
        };
        match result {
            Ok(()) => bump(&self.counters.replies_sent),
            Err(e) => self.counters.io_error(format!("sending to {to}: {e}")),
        }
    }
}
