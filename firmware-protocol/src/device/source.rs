//! [`Source`]: the link-level sender of a received message, as the link adapter knows it.

/// Where a received message came from on its link (`PROTOCOL.md` §13.4): the device core
/// binds the adopted host session to the source of the Hello that adopted it, and takes
/// stream messages and commands (an emergency stop excepted) only from that source.
///
/// Sources are compared exactly (no hashing, so no two senders collide).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Source {
    /// The other end of a point-to-point link (a serial line, USB CDC): every message comes
    /// from it. Also what [`Device::receive`](super::Device::receive) and
    /// [`Device::handle`](super::Device::handle) assume.
    PointToPoint,
    /// A CAN node, by the source node id of the identifier (`PROTOCOL.md` §7.1).
    CanNode(u8),
    /// An RS-485 or other multi-drop sender the link tells apart by an address of its own.
    Address(u64),
    /// A UDP peer: its IPv6 address (IPv4 as an IPv4-mapped address, `::ffff:a.b.c.d`) and
    /// port.
    Udp {
        /// The address, 16 bytes in network order.
        ip: [u8; 16],
        /// The port.
        port: u16,
    },
}

impl Source {
    /// A UDP peer with an IPv4 address.
    pub const fn udp_v4(ip: [u8; 4], port: u16) -> Source {
        Source::Udp {
            ip: [
                0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, ip[0], ip[1], ip[2], ip[3],
            ],
            port,
        }
    }
}
