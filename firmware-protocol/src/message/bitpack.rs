//! Zigzag coding and the LSB-first bit packing of FAP values (`PROTOCOL.md` §5.3).
//!
//! Values travel in blocks of up to [`BLOCK`] values. A block is a 6-bit width `w`
//! (0..=32) followed by each value's zigzag code in `w` bits. Bits fill each byte from its
//! least significant bit up; the last byte is padded with zero bits.

use crate::error::Error;

/// Values per block (the last block of a frame may hold fewer).
pub(crate) const BLOCK: usize = 8;
/// Bits of a block's width field.
pub(crate) const WIDTH_BITS: u32 = 6;
/// Largest valid width.
pub(crate) const MAX_WIDTH: u32 = 32;

/// Zigzag code of `v`: 0, -1, 1, -2, 2 ... map to 0, 1, 2, 3, 4 ...
pub(crate) const fn zigzag(v: i32) -> u32 {
    ((v << 1) ^ (v >> 31)) as u32
}

/// Inverse of [`zigzag`].
pub(crate) const fn unzigzag(u: u32) -> i32 {
    ((u >> 1) as i32) ^ -((u & 1) as i32)
}

/// Bits needed for `u` (0 for 0).
pub(crate) const fn bit_width(u: u32) -> u32 {
    32 - u.leading_zeros()
}

/// The bytes that `values` take once packed in blocks.
pub(crate) fn packed_len(values: &[i32]) -> usize {
    let mut bits = 0usize;
    for block in values.chunks(BLOCK) {
        let w = block_width(block);
        bits += WIDTH_BITS as usize + w as usize * block.len();
    }
    bits.div_ceil(8)
}

/// The smallest width that holds every value of `block`.
fn block_width(block: &[i32]) -> u32 {
    let all = block.iter().fold(0u32, |acc, &v| acc | zigzag(v));
    bit_width(all)
}

/// Most values one call packs (every FAP).
const MAX_VALUES: usize = 68;
/// Bytes of the scratch buffers: the longest packing (9 widths, 68 values of 32 bits) plus
/// room for whole-word loads and stores past its end.
const SCRATCH: usize = (9 * 6 + MAX_VALUES * 32) / 8 + 16;

/// Packs `values` (at most 68) into `out`; returns the bytes written.
pub(crate) fn pack(values: &[i32], out: &mut [u8]) -> Result<usize, Error> {
    if values.len() > MAX_VALUES {
        return Err(Error::InvalidField("fap value count"));
    }
    let mut buf = [0u8; SCRATCH];
    let mut pos = 0usize;
    let mut acc = 0u64;
    let mut bits = 0u32;
    for block in values.chunks(BLOCK) {
        let mut codes = [0u32; BLOCK];
        let mut all = 0u32;
        for (c, &v) in codes.iter_mut().zip(block) {
            *c = zigzag(v);
            all |= *c;
        }
        let width = bit_width(all);
        acc |= u64::from(width) << bits;
        bits += WIDTH_BITS;
        for &c in codes.iter().take(block.len()) {
            if bits >= 32 {
                put_word(&mut buf, pos, acc as u32)?;
                pos += 4;
                acc >>= 32;
                bits -= 32;
            }
            acc |= u64::from(c) << bits;
            bits += width;
        }
        if bits >= 32 {
            put_word(&mut buf, pos, acc as u32)?;
            pos += 4;
            acc >>= 32;
            bits -= 32;
        }
    }
    put_word(&mut buf, pos, acc as u32)?;
    put_word(&mut buf, pos + 4, (acc >> 32) as u32)?;
    let n = pos + bits.div_ceil(8) as usize;
    let packed = buf.get(..n).ok_or(Error::InvalidField("fap value count"))?;
    out.get_mut(..n)
        .ok_or(Error::BufferTooSmall)?
        .copy_from_slice(packed);
    Ok(n)
}

/// Stores a little-endian word at `buf[pos..pos + 4]` (the scratch is sized for the longest
/// packing, so this never fails in [`pack`]).
#[inline]
fn put_word(buf: &mut [u8], pos: usize, word: u32) -> Result<(), Error> {
    let dst = buf
        .get_mut(pos..)
        .and_then(|b| b.first_chunk_mut::<4>())
        .ok_or(Error::InvalidField("fap value count"))?;
    *dst = word.to_le_bytes();
    Ok(())
}

/// Reads bit fields LSB-first from a byte slice, at any bit position.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BitReader<'a> {
    bytes: &'a [u8],
    bit: usize,
}

impl<'a> BitReader<'a> {
    /// A reader at bit 0 of `bytes`.
    pub(crate) const fn new(bytes: &'a [u8]) -> Self {
        BitReader { bytes, bit: 0 }
    }

    /// Reads `width` (<= 32) bits; `None` past the end of the bytes.
    #[inline]
    pub(crate) fn read(&mut self, width: u32) -> Option<u32> {
        let end = self.bit + width as usize;
        if end > self.bytes.len() * 8 {
            return None;
        }
        if width == 0 {
            return Some(0);
        }
        let byte = self.bit / 8;
        let shift = self.bit % 8;
        let mut word = [0u8; 8];
        match self.bytes.get(byte..byte + 8) {
            Some(eight) => word.copy_from_slice(eight),
            None => {
                let tail = self.bytes.get(byte..).unwrap_or(&[]);
                word[..tail.len()].copy_from_slice(tail);
            }
        }
        let v = (u64::from_le_bytes(word) >> shift) & ((1u64 << width) - 1);
        self.bit = end;
        Some(v as u32)
    }

    /// Moves on by `bits` bits; `None` (and no move) past the end.
    pub(crate) fn skip(&mut self, bits: usize) -> Option<()> {
        let end = self.bit.checked_add(bits)?;
        if end > self.bytes.len() * 8 {
            return None;
        }
        self.bit = end;
        Some(())
    }

    /// Checks that only zero padding bits, less than one byte of them, remain.
    pub(crate) fn check_end(&self) -> Result<(), Error> {
        let total = self.bytes.len() * 8;
        if total - self.bit >= 8 {
            return Err(Error::BadLength);
        }
        let mut rest = *self;
        match rest.read((total - self.bit) as u32) {
            Some(0) => Ok(()),
            _ => Err(Error::InvalidField("padding bits")),
        }
    }
}

/// Walks the block structure of `count` packed values without decoding them; returns the
/// reader positioned after the last value, or an error if the bytes are too short or a width
/// is above 32.
pub(crate) fn skip_values<'a>(bytes: &'a [u8], count: usize) -> Result<BitReader<'a>, Error> {
    let mut r = BitReader::new(bytes);
    let mut left = count;
    while left > 0 {
        let n = left.min(BLOCK);
        let w = r.read(WIDTH_BITS).ok_or(Error::BadLength)?;
        if w > MAX_WIDTH {
            return Err(Error::InvalidField("fap value block width"));
        }
        r.skip(w as usize * n).ok_or(Error::BadLength)?;
        left -= n;
    }
    Ok(r)
}

/// Sequential LSB-first reader with a 64-bit refill buffer (the fast path of [`unpack`]).
struct Stream<'a> {
    bytes: &'a [u8],
    pos: usize,
    acc: u64,
    bits: u32,
}

impl Stream<'_> {
    #[inline(always)]
    fn read(&mut self, width: u32) -> Option<u32> {
        if self.bits < width {
            match self.bytes.get(self.pos..self.pos + 4) {
                Some(four) => {
                    let mut w = [0u8; 4];
                    w.copy_from_slice(four);
                    self.acc |= u64::from(u32::from_le_bytes(w)) << self.bits;
                    self.pos += 4;
                    self.bits += 32;
                }
                None => {
                    while self.bits < width {
                        let b = *self.bytes.get(self.pos)?;
                        self.acc |= u64::from(b) << self.bits;
                        self.pos += 1;
                        self.bits += 8;
                    }
                }
            }
        }
        let v = (self.acc & ((1u64 << width) - 1)) as u32;
        self.acc >>= width;
        self.bits -= width;
        Some(v)
    }

    /// Only zero padding, less than a byte of it, may remain.
    fn check_end(&self) -> Result<(), Error> {
        let unread_bytes = self.bytes.len() - self.pos;
        let left_bits = self.bits as usize + 8 * unread_bytes;
        if left_bits >= 8 {
            return Err(Error::BadLength);
        }
        if self.acc != 0 {
            return Err(Error::InvalidField("padding bits"));
        }
        Ok(())
    }
}

/// Decodes `out.len()` packed values from `bytes` and checks that nothing but zero padding,
/// less than one byte, follows.
pub(crate) fn unpack(bytes: &[u8], out: &mut [i32]) -> Result<(), Error> {
    let mut r = Stream {
        bytes,
        pos: 0,
        acc: 0,
        bits: 0,
    };
    for block in out.chunks_mut(BLOCK) {
        let w = r.read(WIDTH_BITS).ok_or(Error::BadLength)?;
        if w > MAX_WIDTH {
            return Err(Error::InvalidField("fap value block width"));
        }
        for slot in block.iter_mut() {
            *slot = unzigzag(r.read(w).ok_or(Error::BadLength)?);
        }
    }
    r.check_end()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zigzag_round_trip() {
        for v in [0, 1, -1, 2, -2, 1000, -1000, 60000, i32::MAX, i32::MIN] {
            assert_eq!(unzigzag(zigzag(v)), v);
        }
        assert_eq!(zigzag(-1), 1);
        assert_eq!(zigzag(1), 2);
        assert_eq!(bit_width(zigzag(i32::MIN)), 32);
    }

    #[test]
    fn pack_unpack() {
        let vals = [0, 5, -3, 1000, -60000, i32::MIN, i32::MAX, 7, 8, 0, 0];
        let mut buf = [0u8; 64];
        let n = pack(&vals, &mut buf).unwrap();
        assert_eq!(n, packed_len(&vals));
        let mut back = [0i32; 11];
        unpack(&buf[..n], &mut back).unwrap();
        assert_eq!(back, vals);
        assert!(skip_values(&buf[..n], 11).unwrap().check_end().is_ok());
        assert_eq!(unpack(&buf[..n - 1], &mut back), Err(Error::BadLength));
        let mut longer = [0u8; 65];
        longer[..n].copy_from_slice(&buf[..n]);
        assert_eq!(unpack(&longer[..n + 1], &mut back), Err(Error::BadLength));
        assert_eq!(pack(&vals, &mut buf[..3]), Err(Error::BufferTooSmall));
    }

    #[test]
    fn protocol_md_example() {
        let mut buf = [0u8; 4];
        assert_eq!(pack(&[5, -3], &mut buf).unwrap(), 2);
        assert_eq!(buf[..2], [0x84, 0x16]);
    }

    #[test]
    fn zero_block_is_six_bits() {
        let mut buf = [0u8; 4];
        assert_eq!(pack(&[0; 8], &mut buf).unwrap(), 1);
        assert_eq!(buf[0], 0);
    }
}
