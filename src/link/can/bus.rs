//! [`CanBus`]: the few socket operations the CAN link needs, so its logic (segmentation,
//! backoff, bus-off handling, counting) runs against a mock where the kernel has no CAN.

use std::future::Future;
use std::io;

use super::CanConfig;
use crate::link::wire::CanFrame;

/// `ENOBUFS`: the interface's transmit queue is full.
pub const ENOBUFS: i32 = 105;
/// `ENETDOWN`: the interface is down (administratively, or a controller in bus-off).
pub const ENETDOWN: i32 = 100;
/// `ENODEV`: no such interface.
pub const ENODEV: i32 = 19;
/// `ENXIO`: the device went away.
pub const ENXIO: i32 = 6;
/// `EAFNOSUPPORT`: the kernel has no PF_CAN.
pub const EAFNOSUPPORT: i32 = 97;

/// What a CAN socket delivered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CanRx {
    /// A data frame with a 29-bit identifier (classic or FD).
    Frame(CanFrame),
    /// An error frame reporting bus-off.
    BusOff,
    /// Another error frame (error-passive, lost arbitration, ...), as text.
    Error(String),
    /// A frame this link ignores (standard identifier, remote frame).
    Ignored,
}

/// A raw CAN socket bound to one interface, non-blocking.
pub trait CanBus: Sized + Send + 'static {
    /// Opens a socket on `config.iface` (CAN FD frames enabled if `config.can.fd`),
    /// non-blocking, receiving only frames that devices send to host node `config.can.node`
    /// (identifier bit 9 and bits 8..2) and error frames.
    fn open(config: &CanConfig) -> io::Result<Self>;

    /// Writes one frame without blocking: `WouldBlock` or `ENOBUFS` when the transmit queue
    /// is full, `ENETDOWN` when the interface is down or bus-off.
    fn try_send(&mut self, frame: &CanFrame, fd: bool) -> io::Result<()>;

    /// Reads one frame without blocking (`WouldBlock` when none is waiting).
    fn try_recv(&mut self) -> io::Result<CanRx>;

    /// Waits until [`CanBus::try_recv`] may have something.
    fn readable(&mut self) -> impl Future<Output = io::Result<()>>;
}
