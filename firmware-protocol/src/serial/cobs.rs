//! Consistent Overhead Byte Stuffing (Cheshire & Baker) with a `0x00` frame delimiter.
//!
//! [`encode`] turns any bytes into bytes without `0x00` (overhead: 1 byte per started 254
//! bytes); the serial link then sends one `0x00` after each frame. [`StreamDecoder`] takes
//! the received byte stream one byte or one slice at a time, decodes on the fly into a fixed
//! buffer, and after garbage, a lost byte or an overlong frame starts over at the next
//! delimiter, counting what it threw away.

use crate::error::Error;

/// Worst-case encoded length of `n` bytes (without the delimiter).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// COBS-encodes `src` into `dst` (no delimiter); returns the bytes written. `dst` must hold
/// [`max_encoded_len`]`(src.len())` bytes ([`Error::BufferTooSmall`] otherwise).
///
/// Canonical form (as the reference encoder of Cheshire & Baker): a run of 254 non-zero
/// bytes ends its block with code `0xFF`, and no empty block follows at the very end.
pub fn encode(src: &[u8], dst: &mut [u8]) -> Result<usize, Error> {
    if dst.len() < max_encoded_len(src.len()) {
        return Err(Error::BufferTooSmall);
    }
    let mut out = 0usize;
    let mut rest = src;
    loop {
        let run_max = rest.len().min(254);
        let (run, after_run) = rest.split_at(run_max);
        match find_zero(run) {
            Some(k) => {
                let (block, after) = rest.split_at_checked(k).unwrap_or((rest, &[]));
                out = put_block(dst, out, block)?;
                rest = after.get(1..).unwrap_or(&[]);
                if rest.is_empty() {
                    out = put_block(dst, out, &[])?;
                    break;
                }
            }
            None => {
                out = put_block(dst, out, run)?;
                rest = after_run;
                if run_max < 254 || rest.is_empty() {
                    break;
                }
            }
        }
    }
    Ok(out)
}

/// Writes one COBS block (its code byte, then `block`, at most 254 bytes) at `dst[out..]`;
/// returns the end. The length check up front in [`encode`] means this never fails there.
#[inline]
fn put_block(dst: &mut [u8], out: usize, block: &[u8]) -> Result<usize, Error> {
    let (code, body) = dst
        .get_mut(out..)
        .and_then(|d| d.split_first_mut())
        .ok_or(Error::BufferTooSmall)?;
    let body = body.get_mut(..block.len()).ok_or(Error::BufferTooSmall)?;
    *code = block.len() as u8 + 1;
    for (d, s) in body.iter_mut().zip(block) {
        *d = *s;
    }
    Ok(out + 1 + block.len())
}

/// Index of the first zero byte, scanning eight bytes at a time.
#[inline]
fn find_zero(bytes: &[u8]) -> Option<usize> {
    const LO: u64 = 0x0101_0101_0101_0101;
    const HI: u64 = 0x8080_8080_8080_8080;
    let mut chunks = bytes.chunks_exact(8);
    let mut base = 0usize;
    for c in &mut chunks {
        let mut w = [0u8; 8];
        w.copy_from_slice(c);
        let x = u64::from_le_bytes(w);
        let z = x.wrapping_sub(LO) & !x & HI;
        if z != 0 {
            return Some(base + (z.trailing_zeros() / 8) as usize);
        }
        base += 8;
    }
    chunks
        .remainder()
        .iter()
        .position(|&b| b == 0)
        .map(|i| base + i)
}

/// Decodes one whole COBS frame (without its delimiter) into `dst`; returns the length.
pub fn decode(src: &[u8], dst: &mut [u8]) -> Result<usize, Error> {
    let mut d = StreamDecoder::<0>::new();
    let mut out = 0usize;
    d.reset();
    for &b in src {
        if b == 0 {
            return Err(Error::Cobs);
        }
        match d.step(b) {
            Step::Data(v) => {
                *dst.get_mut(out).ok_or(Error::BufferTooSmall)? = v;
                out += 1;
            }
            Step::ZeroThenCode => {
                *dst.get_mut(out).ok_or(Error::BufferTooSmall)? = 0;
                out += 1;
            }
            Step::Code => {}
        }
    }
    if d.remaining != 0 {
        return Err(Error::Cobs);
    }
    Ok(out)
}

/// Counters of a [`StreamDecoder`] (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StreamStats {
    /// Frames decoded and handed out.
    pub frames: u32,
    /// Frames thrown away (malformed COBS or too long).
    pub frames_discarded: u32,
    /// Bytes of the thrown-away frames, delimiters not counted.
    pub bytes_discarded: u32,
}

enum Step {
    Data(u8),
    Code,
    ZeroThenCode,
}

/// A streaming COBS decoder with an `N`-byte frame buffer.
#[derive(Clone, Debug)]
pub struct StreamDecoder<const N: usize> {
    buf: [u8; N],
    len: usize,
    /// Data bytes left in the current block.
    remaining: u8,
    /// The current block was a full 254-byte block (no implied zero after it).
    full_block: bool,
    /// A code byte has been seen in this frame.
    started: bool,
    /// Overflowed: skipping to the next delimiter.
    skipping: bool,
    /// Raw bytes of the current frame so far.
    raw: u32,
    /// Raw bytes (delimiter not counted) of the frame the last delimiter ended.
    last_raw: u32,
    /// Decoded bytes of the last frame handed out (still in `buf` until the next byte).
    last_len: usize,
    stats: StreamStats,
}

impl<const N: usize> Default for StreamDecoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> StreamDecoder<N> {
    /// An empty decoder.
    pub const fn new() -> Self {
        StreamDecoder {
            buf: [0; N],
            len: 0,
            remaining: 0,
            full_block: true,
            started: false,
            skipping: false,
            raw: 0,
            last_raw: 0,
            last_len: 0,
            stats: StreamStats {
                frames: 0,
                frames_discarded: 0,
                bytes_discarded: 0,
            },
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> StreamStats {
        self.stats
    }

    /// Raw bytes on the wire (delimiter not counted) of the frame that the last delimiter
    /// ended, so a caller that rejects a decoded frame can count what it threw away.
    pub fn last_frame_raw_len(&self) -> u32 {
        self.last_raw
    }

    /// The decoded bytes of the last frame handed out as `Ok`, until the next byte is pushed.
    pub fn last_frame(&self) -> &[u8] {
        self.buf.get(..self.last_len).unwrap_or(&[])
    }

    /// Forgets the current partial frame (not counted).
    pub fn reset(&mut self) {
        self.len = 0;
        self.remaining = 0;
        self.full_block = true;
        self.started = false;
        self.skipping = false;
        self.raw = 0;
    }

    /// One non-zero byte through the COBS state machine.
    #[inline]
    fn step(&mut self, b: u8) -> Step {
        if self.remaining == 0 {
            let implied_zero = self.started && !self.full_block;
            self.started = true;
            self.remaining = b - 1;
            self.full_block = b == 0xFF;
            if implied_zero {
                Step::ZeroThenCode
            } else {
                Step::Code
            }
        } else {
            self.remaining -= 1;
            Step::Data(b)
        }
    }

    fn discard(&mut self) {
        self.stats.frames_discarded = self.stats.frames_discarded.wrapping_add(1);
        self.stats.bytes_discarded = self.stats.bytes_discarded.wrapping_add(self.raw);
    }

    fn store(&mut self, b: u8) {
        if let Some(slot) = self.buf.get_mut(self.len) {
            *slot = b;
            self.len += 1;
        } else {
            self.skipping = true;
        }
    }

    /// Feeds one received byte. Returns `Some(Ok(frame))` when a delimiter ends a valid
    /// frame (the slice is valid until the next call), `Some(Err(..))` when it ends a frame
    /// that was thrown away ([`Error::Cobs`] or [`Error::FrameTooLong`]), `None` otherwise.
    /// Empty frames (repeated delimiters) are skipped silently.
    pub fn push(&mut self, byte: u8) -> Option<Result<&[u8], Error>> {
        if byte != 0 {
            self.raw = self.raw.wrapping_add(1);
            if !self.skipping {
                match self.step(byte) {
                    Step::Data(v) => self.store(v),
                    Step::ZeroThenCode => self.store(0),
                    Step::Code => {}
                }
            }
            return None;
        }
        self.end_of_frame()
    }

    fn end_of_frame(&mut self) -> Option<Result<&[u8], Error>> {
        let result = if self.raw == 0 {
            None
        } else if self.skipping {
            self.discard();
            Some(Err(Error::FrameTooLong))
        } else if self.remaining != 0 {
            self.discard();
            Some(Err(Error::Cobs))
        } else {
            self.stats.frames = self.stats.frames.wrapping_add(1);
            Some(Ok(()))
        };
        let len = self.len;
        self.last_raw = self.raw;
        self.last_len = if matches!(result, Some(Ok(()))) {
            len
        } else {
            0
        };
        self.reset();
        match result {
            Some(Ok(())) => Some(Ok(self.buf.get(..len).unwrap_or(&[]))),
            Some(Err(e)) => Some(Err(e)),
            None => None,
        }
    }

    /// Feeds bytes until a frame ends or `data` runs out. Returns how many bytes of `data`
    /// were consumed and, if a frame ended, its result as in [`StreamDecoder::push`].
    /// Call again with the rest of `data` to continue.
    pub fn feed<'s>(&'s mut self, data: &[u8]) -> (usize, Option<Result<&'s [u8], Error>>) {
        let mut i = 0usize;
        while let Some(&b) = data.get(i) {
            if b == 0 {
                return (i + 1, self.end_of_frame());
            }
            if self.skipping || self.remaining == 0 {
                self.raw = self.raw.wrapping_add(1);
                if !self.skipping && matches!(self.step(b), Step::ZeroThenCode) {
                    self.store(0);
                }
                i += 1;
                continue;
            }
            // Fast path: copy the rest of the current block, up to a delimiter.
            let rest = data.get(i..).unwrap_or(&[]);
            let want = usize::from(self.remaining).min(rest.len());
            let run = rest.get(..want).unwrap_or(&[]);
            let n = find_zero(run).unwrap_or(want).min(run.len());
            let room = self.buf.get_mut(self.len..).unwrap_or(&mut []);
            let copy = n.min(room.len());
            for (d, s) in room.iter_mut().zip(&run[..copy]) {
                *d = *s;
            }
            self.len += copy;
            if copy < n {
                self.skipping = true;
            }
            self.remaining -= n as u8;
            self.raw = self.raw.wrapping_add(n as u32);
            i += n;
        }
        (i, None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(src: &[u8]) {
        let mut enc = [0u8; 700];
        let n = encode(src, &mut enc).unwrap();
        assert!(n <= max_encoded_len(src.len()));
        assert!(!enc[..n].contains(&0));
        let mut dec = [0u8; 700];
        let m = decode(&enc[..n], &mut dec).unwrap();
        assert_eq!(&dec[..m], src);
        let mut s = StreamDecoder::<700>::new();
        let mut framed = [0u8; 701];
        framed[..n].copy_from_slice(&enc[..n]);
        let (used, got) = s.feed(&framed[..n + 1]);
        assert_eq!(used, n + 1);
        assert_eq!(got.unwrap().unwrap(), src);
    }

    #[test]
    fn classic_examples() {
        let mut enc = [0u8; 16];
        assert_eq!(encode(&[], &mut enc).unwrap(), 1);
        assert_eq!(enc[0], 1);
        let n = encode(&[0x11, 0x22, 0x00, 0x33], &mut enc).unwrap();
        assert_eq!(&enc[..n], &[0x03, 0x11, 0x22, 0x02, 0x33]);
        let n = encode(&[0x00, 0x00], &mut enc).unwrap();
        assert_eq!(&enc[..n], &[0x01, 0x01, 0x01]);
        let long: [u8; 600] = core::array::from_fn(|i| (i % 251) as u8 + 1);
        round_trip(&long);
        round_trip(&long[..254]);
        round_trip(&long[..253]);
        round_trip(&long[..255]);
        let mut z = long;
        z[254] = 0;
        z[100] = 0;
        round_trip(&z);
        round_trip(&[0]);
    }

    #[test]
    fn resync_after_garbage_and_overflow() {
        let mut s = StreamDecoder::<8>::new();
        // Frame that runs out mid-block, then a good frame.
        let stream = [0x05, 0x11, 0x00, 0x03, 0x11, 0x22, 0x00];
        let mut rest = &stream[..];
        let mut results = [None, None];
        let mut k = 0;
        while !rest.is_empty() {
            let (used, r) = s.feed(rest);
            if let Some(r) = r {
                results[k] = Some(r.map(|f| f.len()));
                k += 1;
            }
            rest = &rest[used..];
        }
        assert_eq!(results[0], Some(Err(Error::Cobs)));
        assert_eq!(results[1], Some(Ok(2)));
        assert_eq!(s.stats().bytes_discarded, 2);
        // Too long for 8 bytes.
        for b in [0x0B, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10] {
            assert!(s.push(b).is_none());
        }
        assert_eq!(s.push(0), Some(Err(Error::FrameTooLong)));
        assert_eq!(s.stats().frames_discarded, 2);
        assert_eq!(s.stats().frames, 1);
        assert!(s.push(0).is_none());
    }

    /// PROTOCOL.md §6.1: the receiver does not check canonicity. An empty block after a
    /// final 0xFF block (the one non-canonical form) decodes to the same bytes; an overflow
    /// is FrameTooLong whatever the blocks.
    #[test]
    fn non_canonical_final_block_and_overflow_precedence() {
        let data = [0x11u8; 254];
        let mut canonical = [0u8; 300];
        let n = encode(&data, &mut canonical).unwrap();
        assert_eq!(&canonical[..2], &[0xFF, 0x11]);
        let mut padded = canonical[..n].to_vec();
        padded.push(0x01);
        let mut out = [0u8; 300];
        assert_eq!(decode(&padded, &mut out), Ok(254));
        assert_eq!(&out[..254], &data[..]);
        // A frame that overflows with an incomplete block: FrameTooLong, not Cobs.
        let mut s = StreamDecoder::<4>::new();
        for b in [0x09, 1, 2, 3, 4, 5] {
            assert!(s.push(b).is_none());
        }
        assert_eq!(s.push(0), Some(Err(Error::FrameTooLong)));
    }
}
