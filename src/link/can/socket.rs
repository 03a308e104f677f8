//! [`SocketCan`]: [`CanBus`] over a Linux SocketCAN raw socket (socketcan 4), registered
//! with the tokio reactor through `AsyncFd`.

use std::io;
use std::os::fd::{AsRawFd, RawFd};

use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanFdFrame, CanFdSocket, CanFilter, CanSocket, EmbeddedFrame, ExtendedId, Frame,
    Socket, SocketOptions, errors::ErrorCause,
};
use tokio::io::unix::AsyncFd;

use super::CanConfig;
use super::bus::{CanBus, CanRx};
use crate::link::wire::CanFrame;

/// Identifier bit 9: sent by a device (`PROTOCOL.md` §7.1).
const FROM_DEVICE_BIT: u32 = 1 << 9;

enum Raw {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

impl AsRawFd for Raw {
    fn as_raw_fd(&self) -> RawFd {
        match self {
            Raw::Classic(s) => s.as_raw_fd(),
            Raw::Fd(s) => s.as_raw_fd(),
        }
    }
}

/// A SocketCAN raw socket.
pub struct SocketCan {
    fd: AsyncFd<Raw>,
}

impl std::fmt::Debug for SocketCan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SocketCan")
            .field("fd", &self.fd.get_ref().as_raw_fd())
            .finish()
    }
}

/// Host node id bits 8..2 of an identifier.
const NODE_MASK: u32 = 0x7F << 2;

fn configure(s: &impl SocketOptions, node: u8) -> io::Result<()> {
    let eff = socketcan::id::CAN_EFF_FLAG;
    let id = eff | FROM_DEVICE_BIT | (u32::from(node) << 2);
    s.set_filters(&[CanFilter::new(id, eff | FROM_DEVICE_BIT | NODE_MASK)])?;
    s.set_error_filter_accept_all()
}

fn convert(frame: CanAnyFrame) -> CanRx {
    match frame {
        CanAnyFrame::Normal(f) if f.is_extended() => {
            CanFrame::new(f.raw_id(), f.data()).map_or(CanRx::Ignored, CanRx::Frame)
        }
        CanAnyFrame::Fd(f) if f.is_extended() => {
            CanFrame::new(f.raw_id(), f.data()).map_or(CanRx::Ignored, CanRx::Frame)
        }
        CanAnyFrame::Error(e) => {
            let err = e.into_error();
            if err.causes().any(|c| matches!(c, ErrorCause::BusOff)) {
                CanRx::BusOff
            } else {
                CanRx::Error(err.to_string())
            }
        }
        _ => CanRx::Ignored,
    }
}

impl SocketCan {
    /// Opens a non-blocking socket on `iface` for the device end of the bus (a head on the
    /// host): CAN FD frames enabled, receiving every frame a host sends (29-bit identifier,
    /// bit 9 clear; classic and FD) and error frames.
    pub fn open_device_end(iface: &str) -> io::Result<Self> {
        let s = CanFdSocket::open(iface)?;
        let eff = socketcan::id::CAN_EFF_FLAG;
        s.set_filters(&[CanFilter::new(eff, eff | FROM_DEVICE_BIT)])?;
        s.set_error_filter_accept_all()?;
        s.set_nonblocking(true)?;
        // SAFETY: as in `CanBus::open`: `Raw` owns the socket for the `AsyncFd`'s lifetime.
        let fd = unsafe { AsyncFd::register(Raw::Fd(s)) }?;
        Ok(SocketCan { fd })
    }

    /// [`CanBus::try_recv`], also saying whether the frame was a CAN FD frame.
    pub fn try_recv_kind(&mut self) -> io::Result<(CanRx, bool)> {
        match self.fd.get_ref() {
            Raw::Classic(s) => s.read_frame().map(|f| (convert(f.into()), false)),
            Raw::Fd(s) => s.read_frame().map(|f| {
                let fd = matches!(f, CanAnyFrame::Fd(_));
                (convert(f), fd)
            }),
        }
    }
}

impl CanBus for SocketCan {
    fn open(config: &CanConfig) -> io::Result<Self> {
        let iface = config.iface.as_str();
        let node = config.can.node;
        let raw = if config.can.fd {
            let s = CanFdSocket::open(iface)?;
            configure(&s, node)?;
            s.set_nonblocking(true)?;
            Raw::Fd(s)
        } else {
            let s = CanSocket::open(iface)?;
            configure(&s, node)?;
            s.set_nonblocking(true)?;
            Raw::Classic(s)
        };
        // SAFETY: `raw` owns the socket, so its descriptor stays open and refers to the same
        // socket until the `AsyncFd` (which owns `raw`) is dropped, and `as_raw_fd` always
        // returns that descriptor.
        let fd = unsafe { AsyncFd::register(raw) }?;
        Ok(SocketCan { fd })
    }

    fn try_send(&mut self, frame: &CanFrame, fd: bool) -> io::Result<()> {
        let id = ExtendedId::new(frame.id).ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidInput, "identifier above 29 bits")
        })?;
        let bad = || io::Error::new(io::ErrorKind::InvalidInput, "frame data too long");
        match self.fd.get_ref() {
            Raw::Classic(s) => {
                let f = socketcan::CanFrame::new(id, frame.data()).ok_or_else(bad)?;
                s.write_frame(&f)
            }
            Raw::Fd(s) => {
                if fd {
                    let f =
                        CanFdFrame::with_flags(id, frame.data(), FdFlags::BRS).ok_or_else(bad)?;
                    s.write_frame(&f)
                } else {
                    let f = socketcan::CanFrame::new(id, frame.data()).ok_or_else(bad)?;
                    s.write_frame(&f)
                }
            }
        }
    }

    fn try_recv(&mut self) -> io::Result<CanRx> {
        match self.fd.get_ref() {
            Raw::Classic(s) => s.read_frame().map(|f| convert(f.into())),
            Raw::Fd(s) => s.read_frame().map(convert),
        }
    }

    async fn readable(&mut self) -> io::Result<()> {
        let mut guard = self.fd.readable().await?;
        guard.clear_ready();
        Ok(())
    }
}
