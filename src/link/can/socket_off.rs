//! [`SocketCan`] in a build without the `can` cargo feature: every open is refused with an
//! error that says so, so a `can://` address parses and then fails clearly when opened.

use std::io;

use super::CanConfig;
use super::bus::{CanBus, CanRx};
use crate::link::wire::CanFrame;

/// Never opened: a build without the `can` feature has no SocketCAN socket.
#[derive(Debug)]
pub struct SocketCan(Never);

#[derive(Debug)]
enum Never {}

fn refused() -> io::Error {
    io::Error::new(
        io::ErrorKind::Unsupported,
        "fapstream was built without the `can` cargo feature (SocketCAN)",
    )
}

impl SocketCan {
    /// Refused: see the module doc.
    pub fn open_device_end(_iface: &str) -> io::Result<Self> {
        Err(refused())
    }

    /// Never called (no socket is ever opened).
    pub fn try_recv_kind(&mut self) -> io::Result<(CanRx, bool)> {
        match self.0 {}
    }
}

impl CanBus for SocketCan {
    fn open(_config: &CanConfig) -> io::Result<Self> {
        Err(refused())
    }

    fn try_send(&mut self, _frame: &CanFrame, _fd: bool) -> io::Result<()> {
        match self.0 {}
    }

    fn try_recv(&mut self) -> io::Result<CanRx> {
        match self.0 {}
    }

    async fn readable(&mut self) -> io::Result<()> {
        match self.0 {}
    }
}
