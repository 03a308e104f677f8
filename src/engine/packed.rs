//! [`PackedRecording`]: recorded frames kept delta-encoded in memory and played like
//! [`FileSource`](super::FileSource), for long recordings (`fapstream play`).
//!
//! A [`FapValues`] is 292 bytes; a 30-minute recording at 100 Hz held as full frames is
//! 53 MB, more than the whole streaming process may use. Consecutive frames of a recording
//! differ little, so each frame is stored as its difference from the one before: a flag
//! byte (mask, FAP 1 or FAP 2 changed), those fields when they changed, a 68-bit map of the
//! low-level values that changed and each change as a zigzag LEB128 varint (one byte for a
//! step under 64 FAPU). Every 64th frame is encoded against the default frame, so
//! decoding can start there: a jump backwards or far forwards decodes at most
//! 64 frames; playing forwards decodes one frame per frame. Decoding allocates
//! nothing and gives back exactly the frames pushed.

use fapstream_protocol::{Expression, FAP_COUNT, FapMask, FapValues, Viseme};

use super::source::{FrameRateError, FrameSource};

/// Frames between two self-contained frames.
const CHECKPOINT: usize = 64;

const MASK_CHANGED: u8 = 1;
const VISEME_CHANGED: u8 = 2;
const EXPRESSION_CHANGED: u8 = 4;

/// Recorded frames, delta-encoded, played at the file's rate: the frame shown at time `t`
/// is frame `floor(t * fps)`, as [`FileSource`](super::FileSource) does.
#[derive(Clone, Debug)]
pub struct PackedRecording {
    bytes: Vec<u8>,
    /// Byte offset of frame `k * CHECKPOINT`.
    checkpoints: Vec<usize>,
    len: usize,
    fps: f64,
    /// The last frame pushed (what the next one is encoded against).
    last_pushed: FapValues,
    /// The decoder: `state` is frame `at`, and frame `at + 1` starts at `offset`.
    state: FapValues,
    at: Option<usize>,
    offset: usize,
}

impl PackedRecording {
    /// An empty recording at `fps` frames per second (> 0).
    pub fn new(fps: f64) -> Result<Self, FrameRateError> {
        FrameRateError::check(fps)?;
        Ok(PackedRecording {
            bytes: Vec::new(),
            checkpoints: Vec::new(),
            len: 0,
            fps,
            last_pushed: FapValues::default(),
            state: FapValues::default(),
            at: None,
            offset: 0,
        })
    }

    /// A recording of `frames` at `fps`.
    pub fn from_frames<'a>(
        frames: impl IntoIterator<Item = &'a FapValues>,
        fps: f64,
    ) -> Result<Self, FrameRateError> {
        let mut r = Self::new(fps)?;
        for f in frames {
            r.push(f);
        }
        r.shrink_to_fit();
        Ok(r)
    }

    /// Appends a frame.
    pub fn push(&mut self, frame: &FapValues) {
        let base = if self.len.is_multiple_of(CHECKPOINT) {
            self.checkpoints.push(self.bytes.len());
            FapValues::default()
        } else {
            self.last_pushed
        };
        encode(&base, frame, &mut self.bytes);
        self.last_pushed = *frame;
        self.len += 1;
    }

    /// Gives back spare capacity (after the last push).
    pub fn shrink_to_fit(&mut self) {
        self.bytes.shrink_to_fit();
        self.checkpoints.shrink_to_fit();
    }

    /// Frames in the recording.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the recording is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The recording's frame rate.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The recording's length in ns.
    pub fn duration_ns(&self) -> u64 {
        (self.len as f64 / self.fps * 1e9) as u64
    }

    /// Bytes the encoded frames take (without the fixed-size fields).
    pub fn packed_bytes(&self) -> usize {
        self.bytes.len() + self.checkpoints.len() * std::mem::size_of::<usize>()
    }

    /// Frame `i` (decoded into `out`), or false when `i` is past the end.
    pub fn get(&mut self, i: usize, out: &mut FapValues) -> bool {
        if i >= self.len {
            return false;
        }
        let resume = self.at.is_some_and(|at| at <= i && i - at <= CHECKPOINT);
        if !resume {
            let k = i / CHECKPOINT;
            self.offset = self.checkpoints[k];
            self.state = FapValues::default();
            self.at = None;
        }
        while self.at != Some(i) {
            let next = self.at.map_or(i - i % CHECKPOINT, |a| a + 1);
            if next.is_multiple_of(CHECKPOINT) {
                self.state = FapValues::default();
            }
            self.offset = decode(&self.bytes, self.offset, &mut self.state);
            self.at = Some(next);
        }
        *out = self.state;
        true
    }
}

impl FrameSource for PackedRecording {
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool {
        // The same index as FileSource: exact for integer rates, an epsilon keeps t = k / fps
        // on frame k.
        let i = (now_ns as f64 * self.fps / 1e9 + 1e-6) as usize;
        self.get(i, out)
    }
}

fn put_varint(mut v: u128, out: &mut Vec<u8>) {
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(byte);
            return;
        }
        out.push(byte | 0x80);
    }
}

/// Reads a varint at `*at`. The bytes were written by [`put_varint`], so they are well formed.
fn get_varint(bytes: &[u8], at: &mut usize) -> u128 {
    let mut v = 0u128;
    let mut shift = 0;
    loop {
        let byte = bytes[*at];
        *at += 1;
        v |= u128::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return v;
        }
        shift += 7;
    }
}

fn zigzag(d: i64) -> u128 {
    ((d << 1) ^ (d >> 63)) as u64 as u128
}

fn unzigzag(z: u128) -> i64 {
    let z = z as u64;
    ((z >> 1) as i64) ^ -((z & 1) as i64)
}

fn encode(base: &FapValues, f: &FapValues, out: &mut Vec<u8>) {
    let mut flags = 0;
    if f.mask != base.mask {
        flags |= MASK_CHANGED;
    }
    if f.viseme != base.viseme {
        flags |= VISEME_CHANGED;
    }
    if f.expression != base.expression {
        flags |= EXPRESSION_CHANGED;
    }
    out.push(flags);
    if flags & MASK_CHANGED != 0 {
        put_varint(f.mask.bits(), out);
    }
    if flags & VISEME_CHANGED != 0 {
        let v = f.viseme;
        out.extend_from_slice(&[v.select1, v.select2, v.blend, u8::from(v.def)]);
    }
    if flags & EXPRESSION_CHANGED != 0 {
        let e = f.expression;
        out.extend_from_slice(&[
            e.select1,
            e.intensity1,
            e.select2,
            e.intensity2,
            u8::from(e.init_face),
            u8::from(e.def),
        ]);
    }
    let mut changed = 0u128;
    for n in 0..FAP_COUNT {
        if f.values[n] != base.values[n] {
            changed |= 1 << n;
        }
    }
    put_varint(changed, out);
    for n in 0..FAP_COUNT {
        if changed & (1 << n) != 0 {
            put_varint(
                zigzag(i64::from(f.values[n]) - i64::from(base.values[n])),
                out,
            );
        }
    }
}

/// Applies the frame encoded at `at` to `state` (the frame it was encoded against); returns
/// where the next frame starts.
fn decode(bytes: &[u8], mut at: usize, state: &mut FapValues) -> usize {
    let flags = bytes[at];
    at += 1;
    if flags & MASK_CHANGED != 0 {
        // Written from a valid mask.
        state.mask = FapMask::from_bits(get_varint(bytes, &mut at)).unwrap_or(state.mask);
    }
    if flags & VISEME_CHANGED != 0 {
        let b = &bytes[at..at + 4];
        state.viseme = Viseme {
            select1: b[0],
            select2: b[1],
            blend: b[2],
            def: b[3] != 0,
        };
        at += 4;
    }
    if flags & EXPRESSION_CHANGED != 0 {
        let b = &bytes[at..at + 6];
        state.expression = Expression {
            select1: b[0],
            intensity1: b[1],
            select2: b[2],
            intensity2: b[3],
            init_face: b[4] != 0,
            def: b[5] != 0,
        };
        at += 6;
    }
    let changed = get_varint(bytes, &mut at);
    for n in 0..FAP_COUNT {
        if changed & (1 << n) != 0 {
            let d = unzigzag(get_varint(bytes, &mut at));
            // The difference of two i32 values: the sum is an i32 again.
            state.values[n] = (i64::from(state.values[n]) + d) as i32;
        }
    }
    at
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::FileSource;

    /// Frames with slow ramps, sign changes, the i32 extremes, FAP 1/2 and mask changes.
    fn frames(n: usize) -> Vec<FapValues> {
        (0..n)
            .map(|i| {
                let mut v = FapValues::default();
                for fap in 3..=FAP_COUNT {
                    if (i / 50 + fap).is_multiple_of(7) {
                        continue; // masked off for a while
                    }
                    v.mask.set(fap, true);
                    let x = ((i as f64 * 0.05 + fap as f64).sin() * 900.0) as i32;
                    v.values[fap - 1] = match (i + fap) % 97 {
                        0 => i32::MIN,
                        1 => i32::MAX,
                        _ => x,
                    };
                }
                if i % 30 < 10 {
                    v.mask.set(1, true);
                    v.viseme = Viseme {
                        select1: (i % 15) as u8,
                        select2: 3,
                        blend: (i % 64) as u8,
                        def: i % 2 == 0,
                    };
                }
                if i % 45 < 5 {
                    v.mask.set(2, true);
                    v.expression = Expression {
                        select1: 1,
                        intensity1: (i % 64) as u8,
                        select2: 2,
                        intensity2: 7,
                        init_face: i % 3 == 0,
                        def: true,
                    };
                }
                v
            })
            .collect()
    }

    #[test]
    fn every_frame_comes_back_bit_identical_in_any_order() {
        let src = frames(1000);
        let mut p = PackedRecording::from_frames(&src, 100.0).unwrap();
        assert_eq!(p.len(), 1000);
        let mut out = FapValues::default();
        for (i, f) in src.iter().enumerate() {
            assert!(p.get(i, &mut out));
            assert_eq!(out, *f, "frame {i} forwards");
        }
        // Backwards, by strides, and repeated.
        for &i in &[999, 0, 63, 64, 65, 500, 500, 128, 999, 1, 700, 64] {
            assert!(p.get(i, &mut out));
            assert_eq!(out, src[i], "frame {i}");
        }
        assert!(!p.get(1000, &mut out));
        assert!(PackedRecording::new(0.0).is_err());
        assert!(PackedRecording::new(f64::NAN).is_err());
    }

    #[test]
    fn plays_exactly_as_the_file_source() {
        let src = frames(300);
        let mut packed = PackedRecording::from_frames(&src, 25.0).unwrap();
        let mut file = FileSource::new(src, 25.0).unwrap();
        let (mut a, mut b) = (FapValues::default(), FapValues::default());
        // 100 Hz over a 25 fps recording, past its end.
        for k in 0..1300u64 {
            let now = k * 10_000_000;
            let more = file.frame(now, &mut a);
            assert_eq!(packed.frame(now, &mut b), more, "tick {k}");
            if !more {
                break;
            }
            assert_eq!(a, b, "tick {k}");
        }
        assert_eq!(packed.duration_ns(), 12_000_000_000);
    }

    #[test]
    fn a_recording_takes_a_fraction_of_its_full_frames() {
        let src = frames(6000);
        let p = PackedRecording::from_frames(&src, 100.0).unwrap();
        let full = src.len() * std::mem::size_of::<FapValues>();
        assert!(
            p.packed_bytes() * 3 < full,
            "{} packed bytes for {full} bytes of frames",
            p.packed_bytes()
        );
    }
}
