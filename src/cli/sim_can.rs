//! The CAN end of `fapstream sim --listen can://IFACE`: a SocketCAN raw socket with CAN FD
//! frames enabled, reassembling the host's transfers (classic and FD) with the protocol
//! crate's `Reassembler` and segmenting the head's replies (`PROTOCOL.md` §7). Messages cross
//! as bytes both ways (signature trailer included, §10 S5), so a signed host reaches a keyed
//! head intact.
//!
//! A message is many frames (a full FapFrame is 20 classic frames), so every call drains all
//! the frames waiting on the socket, not one: the socket is non-blocking and `poll(2)` does
//! the waiting. Only host frames (identifier bit 9 clear) are taken; the head answers in the
//! kind (classic or FD) and to the host node id of the last host message it received.

use std::io;
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

use anyhow::Context;
use fapstream_protocol::can::{
    CanFrame as WireFrame, CanId, CanKind, Reassembler, Segmenter, default_priority,
};
use fapstream_protocol::message::Message;
use socketcan::id::FdFlags;
use socketcan::{CanAnyFrame, CanFdFrame, CanFdSocket, EmbeddedFrame, ExtendedId, Frame, Socket};

use super::sim::RealLinkStats;

/// Most frames taken in one call, so the head's clock keeps running under a flood.
const MAX_FRAMES_PER_CALL: usize = 512;

/// A SocketCAN interface the bridge listens on.
pub struct CanPort {
    socket: CanFdSocket,
    classic: Box<Reassembler<4>>,
    fd: Box<Reassembler<4>>,
    reply_kind: CanKind,
    host_node: u8,
    opened: Instant,
}

impl CanPort {
    /// Opens `iface` (CAN FD frames enabled, non-blocking).
    pub fn open(iface: &str) -> anyhow::Result<CanPort> {
        let socket = CanFdSocket::open(iface)
            .with_context(|| format!("opening can://{iface} (is the interface up?)"))?;
        socket
            .set_nonblocking(true)
            .with_context(|| format!("can://{iface}: non-blocking mode"))?;
        Ok(CanPort {
            socket,
            classic: Box::new(Reassembler::new(CanKind::Classic)),
            fd: Box::new(Reassembler::new(CanKind::Fd)),
            reply_kind: CanKind::Classic,
            host_node: 0,
            opened: Instant::now(),
        })
    }

    /// Waits up to `wait` for frames, then takes every frame waiting; the bytes of the
    /// messages completed (as the host sent them, without CAN FD padding) go to `out`.
    pub fn receive(
        &mut self,
        wait: Duration,
        out: &mut Vec<Vec<u8>>,
        stats: &mut RealLinkStats,
    ) -> anyhow::Result<()> {
        if self.drain(out, stats)? == 0 && self.wait_readable(wait)? {
            self.drain(out, stats)?;
        }
        Ok(())
    }

    /// Whether the socket became readable within `wait` (rounded up to whole ms).
    fn wait_readable(&self, wait: Duration) -> anyhow::Result<bool> {
        let ms = wait.as_micros().div_ceil(1000).clamp(1, 1000) as libc::c_int;
        let mut p = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd for the duration of the call; the socket outlives it.
        let n = unsafe { libc::poll(&mut p, 1, ms) };
        if n < 0 {
            let e = io::Error::last_os_error();
            if e.kind() == io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(e).context("waiting for the CAN socket");
        }
        Ok(n > 0)
    }

    /// Reads every frame waiting (at most [`MAX_FRAMES_PER_CALL`]); returns how many.
    fn drain(
        &mut self,
        out: &mut Vec<Vec<u8>>,
        stats: &mut RealLinkStats,
    ) -> anyhow::Result<usize> {
        let mut frames = 0;
        while frames < MAX_FRAMES_PER_CALL {
            match self.socket.read_frame() {
                Ok(frame) => {
                    frames += 1;
                    self.take(&frame, out, stats);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e).context("reading the CAN socket"),
            }
        }
        Ok(frames)
    }

    /// One frame from the bus: a host frame goes to the reassembler of its kind.
    fn take(&mut self, frame: &CanAnyFrame, out: &mut Vec<Vec<u8>>, stats: &mut RealLinkStats) {
        let (id, data, kind) = match frame {
            CanAnyFrame::Normal(f) if f.is_extended() => (f.raw_id(), f.data(), CanKind::Classic),
            CanAnyFrame::Fd(f) if f.is_extended() => (f.raw_id(), f.data(), CanKind::Fd),
            // Standard identifiers, remote and error frames are not the protocol's.
            _ => return,
        };
        let Ok(can_id) = CanId::from_raw(id) else {
            stats.rejected += 1;
            return;
        };
        if can_id.from_device {
            // Another device on the bus.
            return;
        }
        let Some(wire) = WireFrame::new(id, data) else {
            stats.rejected += 1;
            return;
        };
        let rx = if kind == CanKind::Fd {
            &mut self.fd
        } else {
            &mut self.classic
        };
        let now_us = self.opened.elapsed().as_micros() as u64;
        match rx.push(&wire, now_us) {
            Some(Ok(_)) => {
                self.reply_kind = kind;
                self.host_node = can_id.host_node;
                out.push(rx.last_message_bytes().to_vec());
            }
            Some(Err(_)) => stats.rejected += 1,
            None => {}
        }
    }

    /// Writes the bytes of one message (signed or not) as one transfer at its type's
    /// priority, in the kind and to the host node of the last host message.
    pub fn send(&mut self, message: &[u8]) -> bool {
        let Ok(m) = Message::decode(message) else {
            return false;
        };
        let Ok(seg) = Segmenter::new(
            message,
            default_priority(&m.body),
            self.host_node,
            self.reply_kind,
        ) else {
            return false;
        };
        for f in seg {
            let Some(id) = ExtendedId::new(f.id) else {
                return false;
            };
            if !self.write(id, f.data()) {
                return false;
            }
        }
        true
    }

    /// Writes one frame, waiting up to 20 ms in all for room in a full transmit queue.
    fn write(&self, id: ExtendedId, data: &[u8]) -> bool {
        let deadline = Instant::now() + Duration::from_millis(20);
        loop {
            let r = match self.reply_kind {
                CanKind::Classic => {
                    socketcan::CanFrame::new(id, data).map(|fr| self.socket.write_frame(&fr))
                }
                CanKind::Fd => CanFdFrame::with_flags(id, data, FdFlags::BRS)
                    .map(|fr| self.socket.write_frame(&fr)),
            };
            match r {
                Some(Ok(())) => return true,
                Some(Err(e))
                    if (e.kind() == io::ErrorKind::WouldBlock
                        || e.raw_os_error() == Some(libc::ENOBUFS))
                        && Instant::now() < deadline =>
                {
                    std::thread::sleep(Duration::from_micros(200));
                }
                _ => return false,
            }
        }
    }
}
