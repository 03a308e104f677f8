//! MSB-first bit writer and reader for the FBA bitstream.

/// Appends bits, most significant first.
#[derive(Clone, Debug, Default)]
pub(crate) struct BitWriter {
    bytes: Vec<u8>,
    /// Bits used in the last byte (0 = aligned).
    used: u8,
}

impl BitWriter {
    /// Appends the low `n` bits of `value` (n <= 32).
    pub(crate) fn put(&mut self, n: u32, value: u32) {
        for i in (0..n).rev() {
            self.bit((value >> i) & 1 == 1);
        }
    }

    /// Appends one bit.
    pub(crate) fn bit(&mut self, b: bool) {
        if self.used == 0 {
            self.bytes.push(0);
        }
        if b && let Some(last) = self.bytes.last_mut() {
            *last |= 0x80 >> self.used;
        }
        self.used = (self.used + 1) % 8;
    }

    /// MPEG-4 `next_start_code()` stuffing: a 0 then 1s up to the byte boundary; a whole
    /// `0111 1111` byte when already aligned.
    pub(crate) fn stuff_to_byte(&mut self) {
        self.bit(false);
        while self.used != 0 {
            self.bit(true);
        }
    }

    /// Removes and returns the complete bytes written so far; a partial last byte stays.
    pub(crate) fn take_complete(&mut self) -> Vec<u8> {
        let keep = usize::from(self.used != 0);
        let n = self.bytes.len().saturating_sub(keep);
        self.bytes.drain(..n).collect()
    }

    /// The partial last byte (zero-padded), if the bits written do not end on a boundary.
    pub(crate) fn partial_byte(&self) -> Option<u8> {
        if self.used == 0 {
            None
        } else {
            self.bytes.last().copied()
        }
    }

    /// The bytes written (a partial last byte is zero-padded).
    pub(crate) fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
}

/// Reads bits, most significant first, with position control.
#[derive(Clone, Debug)]
pub(crate) struct BitReader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

/// The input ended inside a field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Eof;

impl<'a> BitReader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        BitReader { bytes, pos: 0 }
    }

    /// Current position in bits.
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }

    /// Moves to bit position `pos`.
    pub(crate) fn seek(&mut self, pos: usize) {
        self.pos = pos;
    }

    /// Total bits available.
    pub(crate) fn len_bits(&self) -> usize {
        self.bytes.len() * 8
    }

    /// The bit at `pos`, `None` past the end.
    pub(crate) fn bit_at(&self, pos: usize) -> Option<bool> {
        let byte = *self.bytes.get(pos / 8)?;
        Some(byte & (0x80 >> (pos % 8)) != 0)
    }

    /// Reads one bit.
    pub(crate) fn bit(&mut self) -> Result<bool, Eof> {
        let b = self.bit_at(self.pos).ok_or(Eof)?;
        self.pos += 1;
        Ok(b)
    }

    /// Reads `n` bits (n <= 32) as an unsigned number.
    pub(crate) fn get(&mut self, n: u32) -> Result<u32, Eof> {
        let mut v = 0u32;
        for _ in 0..n {
            v = (v << 1) | u32::from(self.bit()?);
        }
        Ok(v)
    }

    /// `nextbits_bytealigned()`: the 32 bits after the stuffing that would follow the
    /// current position (a partial byte, or a whole 0x7F byte when aligned), without moving;
    /// also returns the position after the stuffing.
    pub(crate) fn peek_aligned32(&self) -> Option<(u32, usize)> {
        let mut p = self.pos;
        if p.is_multiple_of(8) {
            if self.bytes.get(p / 8) == Some(&0x7F) {
                p += 8;
            }
        } else {
            p = p.div_ceil(8) * 8;
        }
        let b = self.bytes.get(p / 8..p / 8 + 4)?;
        Some((u32::from_be_bytes([b[0], b[1], b[2], b[3]]), p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_read_and_stuffing() {
        let mut w = BitWriter::default();
        w.put(3, 0b101);
        w.put(32, 0x1BA);
        w.stuff_to_byte();
        let bytes = w.into_bytes();
        let mut r = BitReader::new(&bytes);
        assert_eq!(r.get(3), Ok(0b101));
        assert_eq!(r.get(32), Ok(0x1BA));
        assert_eq!(r.get(5), Ok(0b01111));
        assert_eq!(r.bit(), Err(Eof));
        let mut w = BitWriter::default();
        w.put(8, 0xAB);
        w.stuff_to_byte();
        w.put(32, 0x1B1);
        let bytes = w.into_bytes();
        assert_eq!(bytes[1], 0x7F);
        let mut r = BitReader::new(&bytes);
        r.get(8).unwrap();
        assert_eq!(r.peek_aligned32(), Some((0x1B1, 16)));
    }
}
