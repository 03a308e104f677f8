//! A device core behind a real UDP socket on loopback, the way a head's firmware runs it:
//! every datagram goes to `Device::receive_from` with its peer address as the source; the
//! answer to a message goes back to its sender; what the device sends of its own (Telemetry,
//! Heartbeat) goes to the reply address, which moves only when `Handled::moves_reply` says
//! so (`PROTOCOL.md` §6.2, §13.4). Hosts and attackers are other sockets sending bytes.

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use fapstream_protocol::FapValues;
use fapstream_protocol::device::{Device, DeviceInfo, Handled};
use fapstream_protocol::message::{
    Body, Command, CommandAck, CommandKind, Header, Hello, MAX_SIGNED_MESSAGE_LEN, Message,
    Telemetry,
};
use fapstream_protocol::samples;

#[path = "../common/fast_head.rs"]
mod fast_head;
use fapstream_protocol::signing::{SigningKey, sign};
use fast_head::head;

/// The head id of the device under test.
pub const ID: u8 = samples::header(0, false).head_id;
/// The stop id the device starts from (the firmware's random value).
pub const FIRST_STOP: u32 = 0x1234_5678;
/// The signing key of the keyed rigs.
pub const SECRET: [u8; 32] = [0x5A; 32];

/// A device on a UDP socket, with the reply address its link keeps.
pub struct Rig {
    pub device: Device<4>,
    socket: UdpSocket,
    /// Where the device's own messages go (None until a message allowed it).
    pub reply_to: Option<SocketAddr>,
    /// Everything `receive_from` returned, in order.
    pub handled: Vec<Handled>,
    pub now_us: u64,
}

/// A sender: a socket of its own (a host, a panel, an attacker).
pub struct Peer {
    pub socket: UdpSocket,
    device: SocketAddr,
    key: Option<SigningKey>,
    /// The next signature timestamp (each peer its own, all increasing).
    pub ts: u64,
}

impl Rig {
    /// An unsigned device (telemetry only on request, so tests see exactly what they ask).
    pub fn new() -> Rig {
        let mut info = DeviceInfo::new(ID);
        info.heartbeat_interval_ms = 0;
        info.telemetry_interval_ms = 0;
        let mut device = Device::new(head(), info);
        device.set_stop_id(FIRST_STOP);
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind the device socket");
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .expect("timeout");
        Rig {
            device,
            socket,
            reply_to: None,
            handled: Vec::new(),
            now_us: 1_000_000,
        }
    }

    /// A device that requires signing with [`SECRET`] (key id 1).
    pub fn keyed() -> Rig {
        let mut rig = Rig::new();
        rig.device
            .add_key(SigningKey::new(1, &SECRET), 0)
            .expect("room for a key");
        rig
    }

    /// A new unsigned sender.
    pub fn peer(&self) -> Peer {
        self.peer_with(None)
    }

    /// A new sender that signs with [`SECRET`].
    pub fn signed_peer(&self) -> Peer {
        self.peer_with(Some(SigningKey::new(1, &SECRET)))
    }

    fn peer_with(&self, key: Option<SigningKey>) -> Peer {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind a peer socket");
        socket
            .set_read_timeout(Some(Duration::from_millis(300)))
            .expect("timeout");
        Peer {
            socket,
            device: self.socket.local_addr().expect("device address"),
            key,
            ts: 1,
        }
    }

    /// Handles every datagram that has arrived (waits briefly for the first), 1 ms of
    /// device time apart; answers each sender; returns how many were handled.
    pub fn pump(&mut self) -> usize {
        let mut n = 0;
        let mut buf = [0u8; 2048];
        loop {
            let (len, from) = match self.socket.recv_from(&mut buf) {
                Ok(got) => got,
                Err(_) => return n,
            };
            n += 1;
            self.now_us += 1_000;
            self.socket.set_nonblocking(true).expect("nonblocking");
            let Ok(handled) = self
                .device
                .receive_from(&buf[..len], from.into(), self.now_us)
            else {
                continue;
            };
            if handled.moves_reply() {
                self.reply_to = Some(from);
            }
            if let Some(body) = handled.reply() {
                self.send(body, from);
            }
            self.handled.push(handled);
            self.socket.set_nonblocking(false).expect("blocking");
        }
    }

    /// Sends a message of the device's own (as its Telemetry timer would) to the reply
    /// address.
    pub fn send_own(&mut self, body: Body) {
        if let Some(to) = self.reply_to {
            self.send(body, to);
        }
    }

    /// The device's next Telemetry page, as Telemetry would carry it.
    pub fn telemetry(&mut self) -> Telemetry {
        self.device.telemetry()
    }

    fn send(&mut self, body: Body, to: SocketAddr) {
        let m = self.device.message(body, self.now_us);
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let n = m.encode(&mut buf).expect("device message encodes");
        self.socket.send_to(&buf[..n], to).expect("send");
    }

    /// The last Handled.
    pub fn last(&self) -> &Handled {
        self.handled.last().expect("something was handled")
    }
}

impl Peer {
    /// The bytes of `m`, signed if this peer has a key.
    pub fn bytes(&mut self, m: &Message) -> Vec<u8> {
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let n = m.encode(&mut buf).expect("encodes");
        match &self.key {
            None => buf[..n].to_vec(),
            Some(key) => {
                let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
                let n = sign(&buf[..n], key, self.ts, &mut out).expect("signs");
                self.ts += 1;
                out[..n].to_vec()
            }
        }
    }

    /// Sends raw bytes to the device.
    pub fn send_bytes(&self, bytes: &[u8]) {
        self.socket.send_to(bytes, self.device).expect("send");
    }

    /// Sends `m` (signed if this peer has a key).
    pub fn send(&mut self, m: &Message) {
        let b = self.bytes(m);
        self.send_bytes(&b);
    }

    /// Receives the next message from the device, if one comes within the timeout.
    pub fn recv(&self) -> Option<Message> {
        let mut buf = [0u8; 2048];
        let (n, _) = self.socket.recv_from(&mut buf).ok()?;
        let (message, _) = fapstream_protocol::signing::split(&buf[..n]).ok()?;
        Message::decode(message).ok()
    }

    /// Receives messages until a CommandAck arrives (or none comes in time).
    pub fn ack(&self) -> Option<CommandAck> {
        while let Some(m) = self.recv() {
            if let Body::CommandAck(a) = m.body {
                return Some(a);
            }
        }
        None
    }

    /// Receives messages until a device Hello arrives.
    pub fn hello(&self) -> Option<Hello> {
        while let Some(m) = self.recv() {
            if let Body::Hello(h) = m.body {
                return Some(h);
            }
        }
        None
    }
}

/// A host Hello of `session`.
pub fn hello(session: u32) -> Message {
    let h = Hello {
        session,
        ..samples::host_hello(50)
    };
    Message::new(samples::header(0, false), Body::Hello(h))
}

/// A command with header `seq` in `session`.
pub fn command(kind: CommandKind, seq: u16, session: u32) -> Message {
    Message::new(
        samples::header(seq, false),
        Body::Command(Command::new(kind, session)),
    )
}

/// A FapFrame with header `seq` setting FAP 3 to `value`.
pub fn frame(seq: u16, value: i32) -> Message {
    let mut v = FapValues::default();
    v.set(3, value);
    samples::fap_message(v, false, seq)
}

/// `m` with the header's head id replaced.
pub fn for_head(mut m: Message, head_id: u8) -> Message {
    m.header = Header {
        head_id,
        ..m.header
    };
    m
}
