//! Protocol 2.0 packets as the servo side sees them, written from ROBOTIS' Protocol 2.0
//! e-manual (not from the driver's crate): header `FF FF FD 00`, id, length (instruction,
//! parameters and CRC, after stuffing), instruction, parameters, CRC-16 (polynomial 0x8005,
//! MSB first, initial value 0) low byte first; inside the instruction and parameters, every
//! `FF FF FD` is followed by an extra `FD`.

/// CRC-16 of the e-manual's `update_crc`, bit by bit.
pub fn crc16(data: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    for &b in data {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// Adds the stuffing byte after each `FF FF FD`.
pub fn stuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 4);
    for &b in body {
        out.push(b);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] {
            out.push(0xFD);
        }
    }
    out
}

/// Removes the stuffing byte after each `FF FF FD`.
pub fn unstuff(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len());
    let mut i = 0;
    while i < body.len() {
        out.push(body[i]);
        let n = out.len();
        if n >= 3 && out[n - 3..] == [0xFF, 0xFF, 0xFD] && body.get(i + 1) == Some(&0xFD) {
            i += 1;
        }
        i += 1;
    }
    out
}

/// A whole packet: `id`, then `instruction` and `params` (unstuffed).
pub fn encode(id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut body = vec![instruction];
    body.extend_from_slice(params);
    let body = stuff(&body);
    let len = (body.len() + 2) as u16;
    let mut p = vec![0xFF, 0xFF, 0xFD, 0x00, id];
    p.extend_from_slice(&len.to_le_bytes());
    p.extend_from_slice(&body);
    let crc = crc16(&p);
    p.extend_from_slice(&crc.to_le_bytes());
    p
}

/// A status packet from `id` with `error` and `params`.
pub fn status(id: u8, error: u8, params: &[u8]) -> Vec<u8> {
    let mut p = vec![error];
    p.extend_from_slice(params);
    encode(id, 0x55, &p)
}

/// One decoded packet.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Packet {
    /// Its id.
    pub id: u8,
    /// Its instruction.
    pub instruction: u8,
    /// Its parameters, unstuffed.
    pub params: Vec<u8>,
}

/// What [`take`] found at the front of a buffer.
#[derive(Debug, PartialEq, Eq)]
pub enum Taken {
    /// Not a whole packet yet.
    Incomplete,
    /// A packet, and how many bytes it used.
    Packet(Packet, usize),
    /// A packet with a bad CRC, and how many bytes it used.
    BadCrc(usize),
    /// Bytes before a header to skip.
    Garbage(usize),
}

/// Takes the first packet off `buf`.
pub fn take(buf: &[u8]) -> Taken {
    let header = [0xFF, 0xFF, 0xFD, 0x00];
    match buf.windows(4).position(|w| w == header) {
        None => {
            // Keep a possible header start.
            let keep = buf.len().min(3);
            if buf.len() > 3 {
                Taken::Garbage(buf.len() - keep)
            } else {
                Taken::Incomplete
            }
        }
        Some(0) => {
            if buf.len() < 7 {
                return Taken::Incomplete;
            }
            let len = usize::from(u16::from_le_bytes([buf[5], buf[6]]));
            let total = 7 + len;
            if len < 3 {
                return Taken::Garbage(1);
            }
            if buf.len() < total {
                return Taken::Incomplete;
            }
            let crc = u16::from_le_bytes([buf[total - 2], buf[total - 1]]);
            if crc16(&buf[..total - 2]) != crc {
                return Taken::BadCrc(total);
            }
            let body = unstuff(&buf[7..total - 2]);
            Taken::Packet(
                Packet {
                    id: buf[4],
                    instruction: body[0],
                    params: body[1..].to_vec(),
                },
                total,
            )
        }
        Some(n) => Taken::Garbage(n),
    }
}
