//! The test rig: a keyed [`Device`] behind a UDP socket (answering each datagram's source, as
//! the reference adapter does), a signing and verifying host, a file-backed floor store.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::Duration;

use fapstream_protocol::FapValues;
use fapstream_protocol::device::{Device, DeviceInfo, Handled};
use fapstream_protocol::message::{
    Body, CommandKind, Hello, MAX_SIGNED_MESSAGE_LEN, Message, MessageType,
};
use fapstream_protocol::samples;

#[path = "../common/fast_head.rs"]
mod fast_head;
use fapstream_protocol::signing::{
    AuthError, FloorStore, Signature, Signer, SigningKey, SigningPolicy, Verifier,
};
use fast_head::head;

/// The group key every device and the host hold.
pub const SECRET: [u8; 32] = [0x3C; 32];
/// Its key id.
pub const KEY_ID: u8 = 1;
/// Identities of two devices of the key group.
pub const DEVICE_A: u64 = 0x0A0A_0A0A_0000_0001;
pub const DEVICE_B: u64 = 0x0B0B_0B0B_0000_0002;
/// A plausible host clock (2026-06-01 in signature units).
pub const NOW: u64 = 36_020_160_000_000;

/// A bound socket on loopback with a read timeout.
pub fn socket() -> UdpSocket {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    s
}

/// One keyed device behind a UDP socket.
pub struct DeviceRig {
    pub device: Device<4>,
    pub socket: UdpSocket,
    pub now_us: u64,
}

impl DeviceRig {
    /// A device of identity `unique_id` holding the group key with floor `floor`.
    pub fn new(unique_id: u64, floor: u64) -> DeviceRig {
        let mut info = DeviceInfo::new(samples::header(0, false).head_id);
        info.identity.unique_id = unique_id;
        let mut device = Device::new(head(), info);
        device
            .add_key(SigningKey::new(KEY_ID, &SECRET), floor)
            .expect("room for a key");
        DeviceRig {
            device,
            socket: socket(),
            now_us: 1_000,
        }
    }

    pub fn addr(&self) -> SocketAddr {
        self.socket.local_addr().expect("addr")
    }

    /// Receives one datagram, hands it to the device and answers its source with the
    /// device's (signed) reply, if any. Returns what the device did.
    pub fn serve_one(&mut self) -> Handled {
        let mut buf = [0u8; 512];
        let (n, from) = self.socket.recv_from(&mut buf).expect("a datagram");
        self.now_us += 1_000;
        let handled = self
            .device
            .receive(&buf[..n], self.now_us)
            .expect("well-formed");
        if let Some(body) = handled.reply() {
            let m = self.device.message(body, self.now_us);
            let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
            let len = self.device.encode(&m, &mut out).expect("encodes");
            self.socket.send_to(&out[..len], from).expect("send");
        }
        handled
    }

    /// [`DeviceRig::serve_one`], then persists the floor to `store`.
    pub fn serve_persisting(&mut self, store: &mut FileFloor) -> Handled {
        let h = self.serve_one();
        self.device.persist_floor(store).expect("store");
        h
    }
}

/// A host: its socket, signer and verifier (the device types it requires signed: all but
/// Heartbeat), bound to the device identity it believes in.
pub struct Host {
    pub socket: UdpSocket,
    pub signer: Signer,
    pub verifier: Verifier<1>,
    pub clock: u64,
}

impl Host {
    /// A host whose signatures cover `identity` (0: it does not know the device yet).
    pub fn new(identity: u64) -> Host {
        let key = SigningKey::new(KEY_ID, &SECRET).bound(identity);
        let policy = SigningPolicy::OPTIONAL
            .require(MessageType::Hello as u8)
            .require(MessageType::CommandAck as u8)
            .require(MessageType::Telemetry as u8);
        let mut verifier = Verifier::new(policy);
        verifier.add_key(key.clone(), 0).expect("room");
        Host {
            socket: socket(),
            signer: Signer::new(key, 0),
            verifier,
            clock: NOW,
        }
    }

    /// Encodes and signs `m` at the host clock (advanced by one unit per message).
    pub fn signed(&mut self, m: &Message) -> Vec<u8> {
        self.clock += 1;
        let mut plain = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let n = m.encode(&mut plain).expect("encodes");
        let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let len = self
            .signer
            .sign(&plain[..n], &mut out, self.clock)
            .expect("signs");
        out[..len].to_vec()
    }

    pub fn send(&self, bytes: &[u8], to: SocketAddr) {
        self.socket.send_to(bytes, to).expect("send");
    }

    /// The next datagram this host receives.
    pub fn recv(&self) -> Vec<u8> {
        let mut buf = [0u8; 512];
        let (n, _) = self.socket.recv_from(&mut buf).expect("a reply");
        buf[..n].to_vec()
    }

    /// Verifies a received datagram; the decoded message if it passes.
    pub fn verify(&mut self, bytes: &[u8]) -> Result<(Message, Option<Signature>), AuthError> {
        let v = self.verifier.verify(bytes)?;
        Ok((Message::decode(bytes).expect("decodes"), v.signature))
    }

    /// Binds signer and verifier to `identity` (learnt from a device's Hello).
    pub fn bind(&mut self, identity: u64) {
        self.verifier.bind(identity);
        let key = self.signer.key().bound(identity);
        self.signer.set_key(key);
    }
}

/// Nothing waiting on `s` within 200 ms.
pub fn silent(s: &UdpSocket) -> bool {
    s.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let mut buf = [0u8; 512];
    let r = s.recv_from(&mut buf);
    s.set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    matches!(r, Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut))
}

/// Host messages of the sample session.
pub fn hello() -> Message {
    let h = Hello {
        session: samples::SESSION,
        ..samples::host_hello(60)
    };
    Message::new(samples::header(0, false), Body::Hello(h))
}

pub fn command(kind: CommandKind, seq: u16) -> Message {
    samples::command(kind, seq)
}

pub fn frame(fap3: i32, seq: u16) -> Message {
    let mut v = FapValues::default();
    v.set(3, fap3);
    samples::fap_message(v, true, seq)
}

/// A replay floor kept in a real file (decimal text), as the simulated head keeps it.
pub struct FileFloor {
    pub path: PathBuf,
    pub writes: u32,
}

impl FileFloor {
    pub fn new(dir: &Path) -> FileFloor {
        FileFloor {
            path: dir.join("floor"),
            writes: 0,
        }
    }
}

impl FloorStore for FileFloor {
    type Error = std::io::Error;

    fn load(&mut self) -> std::io::Result<Option<u64>> {
        match std::fs::read_to_string(&self.path) {
            Ok(s) => s
                .trim()
                .parse()
                .map(Some)
                .map_err(|e| std::io::Error::new(ErrorKind::InvalidData, e)),
            Err(e) if e.kind() == ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn store(&mut self, floor: u64) -> std::io::Result<()> {
        self.writes += 1;
        std::fs::write(&self.path, floor.to_string())
    }
}

/// A fresh directory under the target's temp area.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fapstream-signing-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}
