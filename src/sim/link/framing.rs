//! Real framing for the simulated link: messages become the units a real link carries
//! (COBS serial frames, datagrams, CAN frames), each with its exact size and time on the wire,
//! and a [`Decoder`] (the protocol crate's own receivers) turns delivered units back into
//! messages or typed errors.

use fapstream_protocol::budget::{classic_frame_bits, fd_frame_bits};
use fapstream_protocol::can::{CanFrame, CanKind, Reassembler, Segmenter, default_priority};
use fapstream_protocol::message::{MAX_SIGNED_MESSAGE_LEN, Message};
use fapstream_protocol::serial::{MAX_FRAME_LEN, SerialReceiver, frame_bytes};
use fapstream_protocol::{Error, udp};

use super::spec::Transport;

/// Ethernet II (preamble 8, header 14, FCS 4, inter-frame gap 12), IPv4 (20) and UDP (8)
/// bytes around every datagram, counted when a datagram link has a bit rate.
pub const DATAGRAM_OVERHEAD_BYTES: usize = 38 + 20 + 8;

/// What one link unit carries.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Payload {
    /// Serial bytes (one COBS frame and its delimiter) or one datagram.
    Bytes(Vec<u8>),
    /// One CAN frame.
    Can(CanFrame),
}

/// One unit on the wire: a serial frame, a datagram or a CAN frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    /// The bytes (or frame) as sent.
    pub payload: Payload,
    /// Time on the wire, µs.
    pub wire_us: f64,
    /// Bits on the wire, framing overhead included.
    pub wire_bits: u64,
}

/// Encodes `msg` into the units `transport` carries. `leading_delimiter` prepends the `0x00` a
/// serial sender writes before its first frame.
pub fn encode_units(
    msg: &Message,
    transport: Transport,
    leading_delimiter: bool,
) -> Result<Vec<Unit>, Error> {
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = msg.encode(&mut buf)?;
    encode_bytes_units(
        &buf[..n],
        default_priority(&msg.body),
        transport,
        leading_delimiter,
    )
}

/// [`encode_units`] for an already encoded message (a signed one included, `PROTOCOL.md`
/// §10: the links carry its bytes as they are), with the CAN priority `priority`.
pub fn encode_bytes_units(
    bytes: &[u8],
    priority: u8,
    transport: Transport,
    leading_delimiter: bool,
) -> Result<Vec<Unit>, Error> {
    if bytes.len() > MAX_SIGNED_MESSAGE_LEN {
        return Err(Error::BadLength);
    }
    match transport {
        Transport::Serial { baud } => {
            let mut framed = [0u8; MAX_FRAME_LEN + 1];
            let start = usize::from(leading_delimiter);
            let n = frame_bytes(bytes, &mut framed[start..])?;
            let bytes = framed[..start + n].to_vec();
            let bits = 10 * bytes.len() as u64;
            Ok(vec![Unit {
                wire_bits: bits,
                payload: Payload::Bytes(bytes),
                wire_us: bits as f64 * 1e6 / baud as f64,
            }])
        }
        Transport::Datagram { bitrate } => {
            let n = bytes.len();
            let bits = 8 * (n + DATAGRAM_OVERHEAD_BYTES) as u64;
            Ok(vec![Unit {
                payload: Payload::Bytes(bytes.to_vec()),
                wire_us: bitrate.map_or(0.0, |b| bits as f64 * 1e6 / b as f64),
                wire_bits: bits,
            }])
        }
        Transport::Can {
            kind,
            bitrate,
            data_bitrate,
        } => {
            let seg = Segmenter::new(bytes, priority, CAN_HOST_NODE, kind)?;
            Ok(seg
                .map(|frame| {
                    let (bits, wire_us) =
                        can_frame_cost(kind, frame.data().len(), bitrate, data_bitrate);
                    Unit {
                        payload: Payload::Can(frame),
                        wire_us,
                        wire_bits: bits,
                    }
                })
                .collect())
        }
    }
}

/// Host node id in the CAN identifiers of the frames the simulated link carries.
pub const CAN_HOST_NODE: u8 = 0;

/// Bits and µs of one CAN frame with `len` data bytes, worst-case bit stuffing
/// (the rule of `PROTOCOL.md` §8, so the rates match its table).
pub(super) fn can_frame_cost(
    kind: CanKind,
    len: usize,
    bitrate: u64,
    data_bitrate: u64,
) -> (u64, f64) {
    match kind {
        CanKind::Classic => {
            let bits = classic_frame_bits(len) as u64;
            (bits, bits as f64 * 1e6 / bitrate as f64)
        }
        CanKind::Fd => {
            let (nominal, data) = fd_frame_bits(len);
            let us =
                nominal as f64 * 1e6 / bitrate as f64 + data as f64 * 1e6 / data_bitrate as f64;
            ((nominal + data) as u64, us)
        }
    }
}

/// The receiving side of a simulated link: the protocol crate's receiver for the transport.
#[derive(Clone, Debug)]
pub enum Decoder {
    /// COBS stream decoding with resynchronisation at `0x00`.
    Serial(Box<SerialReceiver>),
    /// One message per datagram.
    Datagram,
    /// CAN reassembly, four transfers in progress at most.
    Can(Box<Reassembler<4>>),
}

impl Decoder {
    /// A decoder for `transport`.
    pub fn new(transport: Transport) -> Decoder {
        match transport {
            Transport::Serial { .. } => Decoder::Serial(Box::default()),
            Transport::Datagram { .. } => Decoder::Datagram,
            Transport::Can { kind, .. } => Decoder::Can(Box::new(Reassembler::new(kind))),
        }
    }

    /// Feeds one unit delivered at `now_us`; every message or error it completes is pushed
    /// to `out`.
    pub fn push(&mut self, payload: &Payload, now_us: u64, out: &mut Vec<Result<Message, Error>>) {
        self.each(payload, now_us, |r, _| out.push(r));
    }

    /// [`Decoder::push`], also giving each message's bytes as received (header, body, CRC
    /// and signature), for signature checking (`PROTOCOL.md` §10.2).
    pub fn push_with_bytes(
        &mut self,
        payload: &Payload,
        now_us: u64,
        out: &mut Vec<Result<(Message, Vec<u8>), Error>>,
    ) {
        self.each(payload, now_us, |r, bytes| {
            out.push(r.map(|m| (m, bytes.to_vec())));
        });
    }

    /// Feeds one unit, handing `done` each message or error it completes with the bytes of
    /// the message as received.
    fn each(
        &mut self,
        payload: &Payload,
        now_us: u64,
        mut done: impl FnMut(Result<Message, Error>, &[u8]),
    ) {
        match (self, payload) {
            (Decoder::Serial(rx), Payload::Bytes(bytes)) => {
                let mut rest = &bytes[..];
                while !rest.is_empty() {
                    let (used, got) = rx.feed(rest);
                    if let Some(r) = got {
                        done(r, rx.last_message_bytes());
                    }
                    rest = &rest[used.max(1).min(rest.len())..];
                }
            }
            (Decoder::Datagram, Payload::Bytes(bytes)) => done(udp::decode_datagram(bytes), bytes),
            (Decoder::Can(rx), Payload::Can(frame)) => {
                if let Some(r) = rx.push(frame, now_us) {
                    done(r, rx.last_message_bytes());
                }
            }
            // A unit of another transport cannot reach this decoder (one link, one transport).
            _ => done(Err(Error::BadLength), &[]),
        }
    }
}
