//! Link budget: bytes and bits one message costs on each link, and the highest message rate
//! a link can carry for one head (`PROTOCOL.md` §8).
//!
//! Bit counts:
//! - Serial: 10 bits per byte (8N1: start, 8 data, stop).
//! - Classic CAN, extended (29-bit) identifier: 67 + 8n bits per frame of n data bytes (SOF,
//!   identifier 11 + 18, SRR, IDE, RTR, r1, r0, DLC 4, CRC 15, CRC delimiter, ACK 2,
//!   EOF 7, intermission 3), plus worst-case bit stuffing of one bit per four over the
//!   54 + 8n stuffed bits (SOF to CRC).
//! - CAN FD, extended identifier, bit rate switch: 36 arbitration bits (SOF, identifier,
//!   SRR, IDE, RRS, FDF, res, BRS) with worst-case stuffing, and 13 bits after the CRC (CRC
//!   delimiter, ACK 2, EOF 7, intermission 3), all at the nominal rate; ESI, DLC 4 and the
//!   data with worst-case stuffing, the stuff count 4 and the CRC (17 bits up to 16 data
//!   bytes, else 21) with its fixed stuff bits (one per four bits) at the data rate.

use crate::can::CanKind;

/// What one message costs on one link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkCost {
    /// Bytes of the message on the link: for serial the framed bytes (COBS and delimiter),
    /// for CAN the data bytes of all frames (tail bytes and padding included).
    pub bytes: usize,
    /// CAN frames (1 for serial).
    pub frames: usize,
    /// Time on the wire, microseconds.
    pub wire_time_us: f64,
    /// Highest rate of such messages the link carries, messages per second.
    pub max_rate_hz: f64,
}

impl LinkCost {
    fn from_time(bytes: usize, frames: usize, wire_time_s: f64) -> LinkCost {
        LinkCost {
            bytes,
            frames,
            wire_time_us: wire_time_s * 1e6,
            max_rate_hz: 1.0 / wire_time_s,
        }
    }
}

/// Cost of a serial frame of `framed_len` bytes (COBS and delimiter included) at `baud`.
pub fn serial(framed_len: usize, baud: u32) -> LinkCost {
    let bits = 10.0 * framed_len as f64;
    LinkCost::from_time(framed_len, 1, bits / f64::from(baud))
}

/// Worst-case stuff bits over `n` stuffed bits (one after every four bits after the first).
const fn stuff_bits(n: usize) -> usize {
    if n == 0 { 0 } else { (n - 1) / 4 }
}

/// Bits of one classic CAN frame with a 29-bit identifier and `n` data bytes, worst-case
/// stuffed (`PROTOCOL.md` §8): 67 + 8n bits (SOF, identifier, SRR, IDE, RTR, r1, r0, DLC,
/// CRC 15, delimiters, ACK, EOF, intermission) plus one stuff bit per four of the 54 + 8n
/// bits from SOF to the CRC.
pub const fn classic_frame_bits(n: usize) -> usize {
    67 + 8 * n + stuff_bits(54 + 8 * n)
}

/// Bits of one CAN FD frame (29-bit identifier, bit rate switch) with `n` data bytes, as
/// (bits at the nominal rate, bits at the data rate), worst-case stuffed (`PROTOCOL.md` §8):
/// 36 arbitration bits with stuffing and 13 after the CRC at the nominal rate; ESI, DLC,
/// data with stuffing, the stuff count and CRC-17/21 with its fixed stuff bits at the data
/// rate.
pub const fn fd_frame_bits(n: usize) -> (usize, usize) {
    let nominal = 36 + stuff_bits(36) + 13;
    let crc = if n <= 16 { 17 } else { 21 };
    let dynamic = 5 + 8 * n;
    let fixed = 4 + crc;
    let data = dynamic + stuff_bits(dynamic) + fixed + fixed.div_ceil(4);
    (nominal, data)
}

/// Data lengths of the frames of a `message_len`-byte message, in order.
fn frame_lens(message_len: usize, kind: CanKind) -> impl Iterator<Item = usize> {
    let per = kind.payload_per_frame();
    let count = kind.frame_count(message_len);
    (0..count).map(move |i| {
        if i + 1 < count {
            per + 1
        } else {
            kind.frame_len(message_len - i * per + 1)
        }
    })
}

/// Cost of a `message_len`-byte message on classic CAN at `bitrate` bit/s.
pub fn can_classic(message_len: usize, bitrate: u32) -> LinkCost {
    let mut bits = 0usize;
    let mut bytes = 0usize;
    for n in frame_lens(message_len, CanKind::Classic) {
        bits += classic_frame_bits(n);
        bytes += n;
    }
    let frames = CanKind::Classic.frame_count(message_len);
    LinkCost::from_time(bytes, frames, bits as f64 / f64::from(bitrate))
}

/// Cost of a `message_len`-byte message on CAN FD at `nominal` / `data` bit/s.
pub fn can_fd(message_len: usize, nominal: u32, data: u32) -> LinkCost {
    let mut t = 0.0f64;
    let mut bytes = 0usize;
    for n in frame_lens(message_len, CanKind::Fd) {
        let (a, d) = fd_frame_bits(n);
        t += a as f64 / f64::from(nominal) + d as f64 / f64::from(data);
        bytes += n;
    }
    LinkCost::from_time(bytes, CanKind::Fd.frame_count(message_len), t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_bits() {
        // 8 data bytes: 131 bits unstuffed, at most 29 stuff bits.
        assert_eq!(classic_frame_bits(8), 160);
        assert_eq!(classic_frame_bits(0), 67 + 13);
        let (a, d) = fd_frame_bits(64);
        assert_eq!(a, 36 + 8 + 13);
        assert_eq!(d, 517 + 129 + 25 + 7);
        let c = can_classic(16, 1_000_000);
        assert_eq!(c.frames, 3);
        assert_eq!(c.bytes, 8 + 8 + 3);
    }
}
