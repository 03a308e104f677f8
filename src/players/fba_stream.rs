//! The `.fba` bitstream cut frame by frame for a live stream: [`FbaChunker`] (the FAP
//! layer's [`FbaEncoder`], one chunk per frame) and [`FbaReader`] (chunks back to frames
//! through the FAP layer's [`decode_fba`]). The sinks ([`super::fba_sink`]) and sources
//! ([`super::fba_source`]) carry these chunks over TCP and UDP.
//!
//! **Layout.** A stream is the FBA start code and the `next_start_code()` stuffing that
//! must precede the first plane start code, `00 00 01 BA 7F` (the header a decoder needs),
//! then frames. Every frame's chunk is a plane start code `00 00 01 BB`, the frame, and
//! `next_start_code()` stuffing to the byte boundary: byte-aligned at both ends, so a stream
//! can be cut before any frame and a frame is complete (decodable) as soon as its chunk has
//! arrived. The stream ends with the end code `00 00 01 B1` right after the last chunk's
//! stuffing. From the start, this is one ordinary `.fba` bitstream (the FAP layer's
//! [`decode_fba`] reads it whole, as any FBA decoder does, each plane start code in the
//! place the syntax has it: after stuffing, before a frame). An intra frame resets every
//! decoder state (mask, ranges, frequency tables), so a decoder that starts at an intra
//! frame, behind a header, decodes everything from there.
//!
//! The chunker writes an intra frame every `intra_every` frames, whenever asked
//! ([`FbaChunker::force_intra`], for a receiver that joins), and when a change is too large
//! for an inter frame.

use fapstream_protocol::FapValues;

use crate::fap::fba::{FbaEncoder, FbaError, FbaOptions, decode_fba};

/// The stream header: the FBA object start code and the stuffing before a start code.
pub const FBA_HEADER: [u8; 5] = [0x00, 0x00, 0x01, 0xBA, 0x7F];
/// The start code that begins every chunk.
const PLANE: u8 = 0xBB;
/// The end code's last byte (`00 00 01 B1`).
const END: u8 = 0xB1;
/// The end of a stream (the last chunk ended with its stuffing).
pub const FBA_END: [u8; 4] = [0x00, 0x00, 0x01, END];

/// One frame's bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Chunk {
    /// The plane start code, the frame's bits and stuffing; byte-aligned at both ends.
    pub bytes: Vec<u8>,
    /// Whether it is an intra frame (a decoder may start here, behind a header).
    pub intra: bool,
}

/// The FAP layer's encoder, cut into one [`Chunk`] per frame.
#[derive(Debug)]
pub struct FbaChunker {
    enc: FbaEncoder,
}

impl FbaChunker {
    /// An encoder at `fps` with `opts` (its `intra_period` is the regular intra interval).
    pub fn new(fps: f64, opts: &FbaOptions) -> Self {
        let mut enc = FbaEncoder::new(fps, opts);
        // The encoder's own start code and stuffing: each receiver gets FBA_HEADER instead.
        enc.align();
        let _ = enc.take_bytes();
        FbaChunker { enc }
    }

    /// The next frame will be an intra frame.
    pub fn force_intra(&mut self) {
        self.enc.force_intra();
    }

    /// Encodes `values` as the next frame.
    pub fn frame(&mut self, values: &FapValues) -> Chunk {
        self.enc.plane_start();
        self.enc.encode_frame(values, 0);
        self.enc.align();
        let (bytes, partial) = self.enc.take_bytes();
        debug_assert!(partial.is_none(), "stuffing ends on a byte boundary");
        // A frame's first bit (after the plane start code) is its intra flag.
        let intra = bytes.get(4).is_some_and(|b| b & 0x80 != 0);
        Chunk { bytes, intra }
    }
}

/// Chunks (a TCP byte stream or UDP datagrams, in order) back to frames: a header starts a
/// stream, a frame is decoded as soon as its chunk is in, a decoder restarts at every intra
/// frame (so its work stays bounded) and frames before the first header are skipped.
#[derive(Debug, Default)]
pub struct FbaReader {
    /// Bytes from the chunk in progress (or the unknown) on.
    pending: Vec<u8>,
    /// The stream being decoded: a header, then whole chunks from its intra frame on.
    segment: Vec<u8>,
    /// Frames of `segment` already returned.
    delivered: usize,
    /// Whether the frame of the chunk in progress (`pending`) was already returned.
    open_delivered: bool,
    /// Chunks in `segment`.
    chunks: usize,
    /// Chunks skipped: before any header, or after a decoding error until the next header.
    pub skipped: u64,
    /// Whether the end code was read.
    pub ended: bool,
}

/// The position of the first `00 00 01 BA`, `00 00 01 BB` or `00 00 01 B1` in `b` at or
/// after `from`, and its last byte.
fn next_code(b: &[u8], from: usize) -> Option<(usize, u8)> {
    b.get(from..)?
        .windows(4)
        .position(|w| w[..3] == [0, 0, 1] && matches!(w[3], 0xBA | PLANE | END))
        .map(|p| (p + from, b[p + from + 3]))
}

impl FbaReader {
    /// A reader waiting for a header.
    pub fn new() -> Self {
        FbaReader::default()
    }

    /// Takes `bytes` and appends the frames they complete to `out`. An error is a corrupt
    /// stream: the frames before it are kept and chunks are skipped until the next header.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<FapValues>) -> Result<(), FbaError> {
        self.pending.extend_from_slice(bytes);
        let mut result = Ok(());
        loop {
            if self.pending.starts_with(&FBA_HEADER) {
                self.pending.drain(..FBA_HEADER.len());
                self.restart(&[]);
                self.ended = false;
                continue;
            }
            if self.pending.starts_with(&FBA_END) {
                self.pending.drain(..FBA_END.len());
                self.ended = true;
                self.open_delivered = false;
                continue;
            }
            // The chunk in progress ends where the next code starts.
            let Some((at, _)) = next_code(&self.pending, 1) else {
                break;
            };
            let chunk: Vec<u8> = self.pending.drain(..at).collect();
            if let Err(e) = self.complete(&chunk, out) {
                result = Err(e);
            }
        }
        if let Err(e) = self.tentative(out) {
            result = Err(e);
        }
        result
    }

    /// A whole chunk (or bytes that are none: skipped) into the segment.
    fn complete(&mut self, chunk: &[u8], out: &mut Vec<FapValues>) -> Result<(), FbaError> {
        let open_delivered = std::mem::take(&mut self.open_delivered);
        let is_chunk = chunk.len() > 4 && chunk[..4] == [0, 0, 1, PLANE];
        if self.segment.is_empty() || !is_chunk {
            self.skipped += u64::from(is_chunk);
            return Ok(());
        }
        if chunk[4] & 0x80 != 0 && self.chunks > 0 {
            self.restart(chunk);
            self.delivered = usize::from(open_delivered);
        } else {
            self.segment.extend_from_slice(chunk);
            self.chunks += 1;
        }
        self.decode(out)
    }

    /// Returns the frame of the chunk in progress when all its bits are in (its stuffing
    /// may still be on the way), so a frame is not held back until the next one starts.
    fn tentative(&mut self, out: &mut Vec<FapValues>) -> Result<(), FbaError> {
        let is_chunk = self.pending.len() > 4 && self.pending[..4] == [0, 0, 1, PLANE];
        if self.segment.is_empty() || !is_chunk || self.open_delivered {
            return Ok(());
        }
        let mut trial = self.segment.clone();
        trial.extend_from_slice(&self.pending);
        let stream = decode_fba(&trial)?;
        if stream.frames.len() > self.chunks
            && let Some(f) = stream.frames.get(self.delivered.max(self.chunks))
        {
            out.push(f.values);
            self.delivered = self.chunks + 1;
            self.open_delivered = true;
        }
        Ok(())
    }

    /// Starts a new segment: a header and `chunk` (a whole intra chunk, or nothing).
    fn restart(&mut self, chunk: &[u8]) {
        self.segment.clear();
        self.segment.extend_from_slice(&FBA_HEADER);
        self.segment.extend_from_slice(chunk);
        self.chunks = usize::from(!chunk.is_empty());
        self.delivered = 0;
    }

    /// Decodes the segment and returns the frames not returned yet.
    fn decode(&mut self, out: &mut Vec<FapValues>) -> Result<(), FbaError> {
        let stream = decode_fba(&self.segment)?;
        for f in stream.frames.iter().skip(self.delivered) {
            out.push(f.values);
        }
        self.delivered = self.delivered.max(stream.frames.len());
        if stream.frames.len() < self.chunks {
            let e = stream.error.unwrap_or(FbaError {
                bit: 0,
                reason: "a chunk decoded to no frame".into(),
            });
            self.segment.clear();
            return Err(e);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(i: i32) -> FapValues {
        let mut v = FapValues::default();
        for fap in [3usize, 4, 19, 31] {
            v.set(fap, (i * 10 + fap as i32 * 4) % 200 - 100);
        }
        v
    }

    fn opts(intra_period: u32) -> FbaOptions {
        FbaOptions {
            fap_quant: 1,
            intra_period,
        }
    }

    #[test]
    fn chunks_decode_one_by_one_and_a_late_start_waits_for_an_intra_frame() {
        let mut c = FbaChunker::new(25.0, &opts(5));
        let chunks: Vec<Chunk> = (0..12).map(|i| c.frame(&frame(i))).collect();
        let intra: Vec<bool> = chunks.iter().map(|c| c.intra).collect();
        assert_eq!(intra.iter().filter(|&&b| b).count(), 3, "{intra:?}");
        assert!(intra[0] && intra[5] && intra[10]);
        // From the start: each chunk gives its frame as soon as it is in.
        let mut r = FbaReader::new();
        let mut out = Vec::new();
        r.push(&FBA_HEADER, &mut out).unwrap();
        for (i, ch) in chunks.iter().enumerate() {
            r.push(&ch.bytes, &mut out).unwrap();
            assert_eq!(out.len(), i + 1);
        }
        r.push(&FBA_END, &mut out).unwrap();
        assert!(r.ended);
        let mut whole = FBA_HEADER.to_vec();
        chunks
            .iter()
            .for_each(|c| whole.extend_from_slice(&c.bytes));
        whole.extend_from_slice(&FBA_END);
        let decoded = decode_fba(&whole).unwrap();
        assert!(decoded.complete, "{:?}", decoded.error);
        let direct: Vec<FapValues> = decoded.frames.iter().map(|f| f.values).collect();
        assert_eq!(out, direct);
        // Joining at chunk 3 (inter): skipped until the intra frame at 5.
        let mut late = FbaReader::new();
        let mut got = Vec::new();
        for ch in &chunks[3..5] {
            late.push(&ch.bytes, &mut got).unwrap();
        }
        late.push(&FBA_HEADER, &mut got).unwrap();
        for ch in &chunks[5..] {
            late.push(&ch.bytes, &mut got).unwrap();
        }
        assert_eq!(late.skipped, 2);
        assert_eq!(got, direct[5..]);
    }

    #[test]
    fn split_anywhere_the_bytes_give_the_same_frames() {
        let mut c = FbaChunker::new(25.0, &opts(4));
        let mut whole = FBA_HEADER.to_vec();
        for i in 0..9 {
            whole.extend_from_slice(&c.frame(&frame(i)).bytes);
        }
        let mut reference = Vec::new();
        FbaReader::new().push(&whole, &mut reference).unwrap();
        assert_eq!(reference.len(), 9);
        for step in [1, 3, 7] {
            let mut r = FbaReader::new();
            let mut out = Vec::new();
            for piece in whole.chunks(step) {
                r.push(piece, &mut out).unwrap();
            }
            assert_eq!(out, reference, "pieces of {step}");
        }
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        let mut r = FbaReader::new();
        let mut out = Vec::new();
        let mut bytes = FBA_HEADER.to_vec();
        bytes.extend_from_slice(&[0x00, 0x00, 0x01, 0xBB, 0x55, 0x34, 0x00, 0x00, 0x01, 0xBB]);
        assert!(r.push(&bytes, &mut out).is_err());
        assert!(out.is_empty());
    }

    proptest::proptest! {
        #[test]
        fn any_bytes_are_read_without_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..300)) {
            let mut r = FbaReader::new();
            let mut out = Vec::new();
            let mut input = FBA_HEADER.to_vec();
            input.extend_from_slice(&bytes);
            let _ = r.push(&input, &mut out);
        }
    }
}
