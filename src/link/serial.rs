//! `serial:///dev/ttyX?baud=115200`: COBS framing with a `0x00` delimiter (`PROTOCOL.md`
//! §6.1) through tokio-serial.
//!
//! - **Bandwidth.** The link models the wire at the baud rate (10 bits per byte, 8N1): a
//!   frame is written only if the wire will have finished the previous bytes by the time it
//!   has sent this one, i.e. at most one frame waits behind the one on the wire. A frame that
//!   does not fit waits in a **one-frame slot** on the host and is written as soon as the
//!   wire has room; a newer frame replaces it there (the replaced one is dropped and counted
//!   as [`DropReason::Bandwidth`]), so the newest frame is never the one lost, and nothing is
//!   queued without bound. A key frame in the slot is replaced only by another key frame (a
//!   newer non-key frame is dropped instead), so a key frame is never lost to the budget.
//!   Accounting: a frame put in the empty slot counts as sent (it is written when the wire
//!   has room, or at shutdown by [`Link::flush`]); each replacement counts one frame dropped.
//!   A pseudo-terminal does not enforce the baud rate, so this budget is what keeps
//!   behaviour the same on a pty and on a real UART. Hello, heartbeats and commands are never
//!   dropped or held for bandwidth (they are small; they go ahead of a waiting frame); they
//!   use the budget too.
//! - **Unplugging.** A USB adapter that is unplugged hangs up its tty: reads return 0 (EOF)
//!   or `EIO`, writes `EIO`, and the path vanishes. Each of these is [`LinkError::Lost`]; the
//!   session reopens the path with backoff ([`LinkError::NotFound`] while it is absent) and
//!   resumes with a Hello and a key frame. A path that does not exist at start is a clear
//!   error naming it.
//! - **A device that stops reading** (a pty nobody reads): a write that does not finish
//!   within its time budget is abandoned ([`DropReason::WriteTimeout`]); the next frame then
//!   starts with a `0x00` so the receiver resynchronises.

use std::collections::VecDeque;
use std::io;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_serial::{SerialPortBuilderExt, SerialStream};

use super::address::{LinkAddress, SessionParams, in_range, keys, session};
use super::wire::{Incoming, MAX_SERIAL_FRAME_LEN, OutMessage, SerialReceiver, frame_serial};
use super::{DropReason, Link, LinkError, ProtocolSink, Sent};
use crate::sink::{Address, AddressError, Sink, SinkBase, SinkError, SinkFactory};

/// Bits on the wire per byte (8N1: start, 8 data, stop).
pub const BITS_PER_BYTE: u32 = 10;
/// The shortest time a write may take before it is abandoned.
const MIN_WRITE_TIMEOUT: Duration = Duration::from_millis(50);

/// What a [`SerialLink`] opens.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SerialConfig {
    /// The port's path.
    pub path: PathBuf,
    /// Baud rate.
    pub baud: u32,
}

/// An open serial port with its COBS receiver and bandwidth budget.
#[derive(Debug)]
pub struct SerialLink {
    port: SerialStream,
    name: String,
    receiver: SerialReceiver,
    pending: VecDeque<Incoming>,
    read_buf: [u8; 512],
    out: Box<[u8; MAX_SERIAL_FRAME_LEN + 1]>,
    byte_time: Duration,
    wire_free_at: Instant,
    need_delimiter: bool,
    /// The frame waiting for room on the wire (see the module doc).
    slot: Option<OutMessage>,
}

fn lost(name: &str, source: io::Error) -> LinkError {
    LinkError::Lost {
        link: name.to_string(),
        source,
    }
}

impl SerialLink {
    /// Time one byte takes on the wire.
    pub fn byte_time(&self) -> Duration {
        self.byte_time
    }

    /// Frames `message` into the output buffer (a `0x00` first when the receiver must
    /// resynchronise); returns the bytes to write.
    fn frame_out(&mut self, message: &OutMessage) -> Result<usize, LinkError> {
        let start = usize::from(self.need_delimiter);
        self.out[0] = 0;
        let n = frame_serial(message.as_bytes(), &mut self.out[start..]).map_err(|e| {
            LinkError::Io {
                link: self.name.clone(),
                source: io::Error::new(io::ErrorKind::InvalidInput, e.to_string()),
            }
        })?;
        Ok(n + start)
    }

    /// Writes the `n` framed bytes, which take `airtime` on the wire.
    async fn write_out(&mut self, n: usize, airtime: Duration) -> Result<Sent, LinkError> {
        let free = self.wire_free_at.max(Instant::now());
        let budget = (airtime * 4).max(MIN_WRITE_TIMEOUT);
        let write = async {
            AsyncWriteExt::write_all(&mut self.port, &self.out[..n]).await?;
            AsyncWriteExt::flush(&mut self.port).await
        };
        match tokio::time::timeout(budget, write).await {
            Ok(Ok(())) => {
                self.need_delimiter = false;
                self.wire_free_at = free + airtime;
                Ok(Sent::Wire(n))
            }
            Ok(Err(e)) => Err(lost(&self.name, e)),
            Err(_) => {
                self.need_delimiter = true;
                Ok(Sent::Dropped(DropReason::WriteTimeout))
            }
        }
    }

    /// Puts a frame the wire has no room for into the waiting slot (`n` framed bytes).
    fn hold(&mut self, message: &OutMessage, n: usize) -> Sent {
        match &self.slot {
            // A key frame waits until a newer key frame replaces it.
            Some(old) if old.is_key_frame() && !message.is_key_frame() => {
                Sent::Dropped(DropReason::Bandwidth)
            }
            // The newer frame takes the slot; the one it replaces is the frame dropped.
            Some(_) => {
                self.slot = Some(message.clone());
                Sent::Dropped(DropReason::Bandwidth)
            }
            None => {
                self.slot = Some(message.clone());
                Sent::Wire(n)
            }
        }
    }

    /// When the wire has room for the waiting frame (`None`: no frame waits).
    fn slot_due(&self) -> Option<Instant> {
        let m = self.slot.as_ref()?;
        // The framed length is at most the COBS overhead above the message's; one byte per
        // 254 plus the delimiters.
        let framed = m.as_bytes().len() + m.as_bytes().len() / 254 + 3;
        Some(
            self.wire_free_at
                .checked_sub(self.byte_time * framed as u32)
                .unwrap_or(self.wire_free_at),
        )
    }

    /// Writes the waiting frame (emptying the slot only once it is written whole).
    async fn write_slot(&mut self) -> Result<(), LinkError> {
        let Some(m) = self.slot.clone() else {
            return Ok(());
        };
        let n = self.frame_out(&m)?;
        let airtime = self.byte_time * n as u32;
        self.write_out(n, airtime).await?;
        self.slot = None;
        Ok(())
    }
}

impl Link for SerialLink {
    const LINKS: u8 = super::wire::links::SERIAL;
    type Config = SerialConfig;

    async fn open(config: &SerialConfig) -> Result<Self, LinkError> {
        let shown = config.path.display().to_string();
        let name = format!("serial port {shown}");
        if let Err(e) = std::fs::metadata(&config.path) {
            return Err(if e.kind() == io::ErrorKind::NotFound {
                LinkError::NotFound(format!("serial port {shown} does not exist"))
            } else {
                LinkError::Io {
                    link: name,
                    source: e,
                }
            });
        }
        let port = tokio_serial::new(shown.as_str(), config.baud)
            .open_native_async()
            .map_err(|e| match e.kind {
                tokio_serial::ErrorKind::NoDevice => {
                    LinkError::NotFound(format!("serial port {shown}: no such device ({e})"))
                }
                tokio_serial::ErrorKind::Io(kind) => LinkError::Io {
                    link: name.clone(),
                    source: io::Error::new(kind, e.description),
                },
                _ => LinkError::Io {
                    link: name.clone(),
                    source: io::Error::other(e.description),
                },
            })?;
        let byte_time = Duration::from_nanos(
            u64::from(BITS_PER_BYTE) * 1_000_000_000 / u64::from(config.baud.max(1)),
        );
        Ok(SerialLink {
            port,
            name,
            receiver: SerialReceiver::new(),
            pending: VecDeque::new(),
            read_buf: [0; 512],
            out: Box::new([0; MAX_SERIAL_FRAME_LEN + 1]),
            byte_time,
            wire_free_at: Instant::now(),
            // PROTOCOL.md §6.1: one 0x00 before the first frame after opening.
            need_delimiter: true,
            slot: None,
        })
    }

    fn describe(&self) -> &str {
        &self.name
    }

    async fn send(&mut self, message: &OutMessage) -> Result<Sent, LinkError> {
        // The waiting frame is older: it goes first when the wire has room for it now.
        if self.slot_due().is_some_and(|due| due <= Instant::now()) {
            self.write_slot().await?;
        }
        let n = self.frame_out(message)?;
        let now = Instant::now();
        let airtime = self.byte_time * n as u32;
        let free = self.wire_free_at.max(now);
        if message.is_frame() && free > now + airtime {
            return Ok(self.hold(message, n));
        }
        self.write_out(n, airtime).await
    }

    async fn recv(&mut self) -> Result<Incoming, LinkError> {
        loop {
            if let Some(i) = self.pending.pop_front() {
                return Ok(i);
            }
            // While waiting for the device, the waiting frame is written once the wire has
            // room (reading is cancel-safe; the slot is emptied only after a whole write).
            let read = match self.slot_due() {
                Some(due) => {
                    tokio::select! {
                        biased;
                        _ = tokio::time::sleep_until(due.into()) => {
                            self.write_slot().await?;
                            continue;
                        }
                        r = AsyncReadExt::read(&mut self.port, &mut self.read_buf) => r,
                    }
                }
                None => AsyncReadExt::read(&mut self.port, &mut self.read_buf).await,
            };
            let n = read.map_err(|e| lost(&self.name, e))?;
            if n == 0 {
                return Err(lost(
                    &self.name,
                    io::Error::new(io::ErrorKind::UnexpectedEof, "the port hung up"),
                ));
            }
            let mut data = &self.read_buf[..n];
            while !data.is_empty() {
                let (used, got) = self.receiver.feed(data);
                data = &data[used.min(data.len())..];
                match got {
                    Some(Ok(m)) => self
                        .pending
                        .push_back(Incoming::received(m, self.receiver.last_message_bytes())),
                    Some(Err(e)) => self.pending.push_back(Incoming::Rejected(e)),
                    None if used == 0 => break,
                    None => {}
                }
            }
        }
    }

    async fn flush(&mut self) -> Result<(), LinkError> {
        // The waiting frame goes out when the wire has room, then the modelled wire
        // finishes what was written (bounded by the caller).
        if let Some(due) = self.slot_due() {
            tokio::time::sleep_until(due.into()).await;
            self.write_slot().await?;
        }
        let wait = self.wire_free_at.saturating_duration_since(Instant::now());
        tokio::time::sleep(wait).await;
        AsyncWriteExt::flush(&mut self.port)
            .await
            .map_err(|e| lost(&self.name, e))
    }
}

/// Parses a `serial://PATH` address: the port, `baud` and the session parameters.
pub(super) fn parse(a: &Address) -> Result<LinkAddress, AddressError> {
    a.expect_no_credentials()?;
    a.expect_keys(&keys(&["baud"]))?;
    if a.target().is_empty() {
        return Err(a.bad_value(
            "target",
            "",
            "expected serial://PATH, e.g. serial:///dev/ttyUSB0",
        ));
    }
    let baud = match a.param::<u32>("baud")? {
        None => 115_200,
        Some(b) => in_range(a, "baud", b, 50, 20_000_000)?,
    };
    Ok(LinkAddress::Serial {
        path: PathBuf::from(a.target()),
        baud,
        session: session(a)?,
    })
}

/// The `serial` scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct SerialFactory;

impl SinkFactory for SerialFactory {
    fn scheme(&self) -> &'static str {
        "serial"
    }

    fn usage(&self) -> &'static str {
        "serial:///dev/ttyX[?baud=115200&head=N&hb=MS&key=MS]"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        match parse(address)? {
            LinkAddress::Serial {
                path,
                baud,
                session,
            } => Ok(SinkBase::boxed(serial_sink(
                address.as_str(),
                path,
                baud,
                session,
            ))),
            _ => Err(super::wrong_scheme(address, "serial")),
        }
    }
}

/// The protocol sink of a serial address.
pub fn serial_sink(
    address: &str,
    path: PathBuf,
    baud: u32,
    session: SessionParams,
) -> ProtocolSink<SerialLink> {
    ProtocolSink::new(address, SerialConfig { path, baud }, session)
}
