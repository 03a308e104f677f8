//! Bit errors on the wire. Each bit is flipped independently with the bit error rate; the
//! positions are drawn by geometric skipping (exact, and cheap at low rates).
//!
//! Where a flipped bit lands decides what the receiver sees:
//! - **serial (8N1)**: bit 0 of each 10-bit character is the start bit, 1..=8 the data bits
//!   (LSB first), 9 the stop bit. A flipped data bit flips that bit of the byte; a flipped
//!   start or stop bit is a framing error, which a Linux serial port in raw mode (no `IGNPAR`,
//!   no `PARMRK`) delivers as a `0x00` byte, i.e. a COBS delimiter in the middle of a frame.
//! - **datagram**: bits of the payload only (the IP and UDP headers are not modelled; the UDP
//!   checksum is not relied upon, as `PROTOCOL.md` §6.2 says).
//! - **CAN**: the first 29 bits of a frame are its identifier, the next `8 n` its data; a flip
//!   there reaches the receiver (the controller's own CRC-15 is not modelled, so the
//!   protocol's checks meet every such error: the pessimistic case). A flip anywhere else in
//!   the frame (control field, CRC, delimiters) destroys the frame: it is lost.

use fapstream_protocol::can::CanFrame;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::framing::Payload;

/// Bits of a CAN identifier.
const CAN_ID_BITS: u64 = 29;

/// What the bit errors did to one unit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Damage {
    /// Bits flipped in the bytes (or identifier) the receiver gets.
    pub flipped: u32,
    /// The unit did not survive (a CAN frame with a destroyed control field or CRC).
    pub destroyed: bool,
}

/// Gap to the next flipped bit: the number of good bits before it.
fn next_gap(rng: &mut ChaCha8Rng, ber: f64) -> u64 {
    if ber >= 1.0 {
        return 0;
    }
    let u: f64 = rng.random::<f64>();
    // 1 - u is in (0, 1], so the logarithm is finite.
    let gap = ((1.0 - u).ln() / (1.0 - ber).ln()).floor();
    if gap.is_finite() && gap < 1e18 {
        gap as u64
    } else {
        u64::MAX
    }
}

/// Positions of the flipped bits among `bits`, in increasing order.
fn flip_positions(rng: &mut ChaCha8Rng, ber: f64, bits: u64, out: &mut Vec<u64>) {
    out.clear();
    if ber <= 0.0 {
        return;
    }
    let mut pos = next_gap(rng, ber);
    while pos < bits {
        out.push(pos);
        pos = pos.saturating_add(1).saturating_add(next_gap(rng, ber));
    }
}

/// Applies bit errors at rate `ber` to a unit of `wire_bits` bits (`serial`: bytes are 8N1
/// characters).
pub(super) fn damage(
    rng: &mut ChaCha8Rng,
    ber: f64,
    serial: bool,
    payload: &mut Payload,
    wire_bits: u64,
) -> Damage {
    let mut positions = Vec::new();
    let mut d = Damage::default();
    match payload {
        Payload::Bytes(bytes) if serial => {
            flip_positions(rng, ber, 10 * bytes.len() as u64, &mut positions);
            for &p in &positions {
                let (byte, bit) = ((p / 10) as usize, p % 10);
                if let Some(b) = bytes.get_mut(byte) {
                    if bit == 0 || bit == 9 {
                        *b = 0;
                    } else {
                        *b ^= 1 << (bit - 1);
                    }
                    d.flipped += 1;
                }
            }
        }
        Payload::Bytes(bytes) => {
            flip_positions(rng, ber, 8 * bytes.len() as u64, &mut positions);
            for &p in &positions {
                if let Some(b) = bytes.get_mut((p / 8) as usize) {
                    *b ^= 1 << (p % 8);
                    d.flipped += 1;
                }
            }
        }
        Payload::Can(frame) => {
            flip_positions(rng, ber, wire_bits, &mut positions);
            let data_bits = 8 * frame.data().len() as u64;
            for &p in &positions {
                if p < CAN_ID_BITS {
                    flip_id(frame, p);
                    d.flipped += 1;
                } else if p < CAN_ID_BITS + data_bits {
                    let q = p - CAN_ID_BITS;
                    if let Some(b) = frame.data_mut().get_mut((q / 8) as usize) {
                        *b ^= 1 << (7 - q % 8);
                        d.flipped += 1;
                    }
                } else {
                    d.destroyed = true;
                }
            }
        }
    }
    d
}

/// Flips identifier bit `p` (0 = most significant of the 29, as sent first on the bus).
fn flip_id(frame: &mut CanFrame, p: u64) {
    frame.id ^= 1 << (CAN_ID_BITS - 1 - p);
}
