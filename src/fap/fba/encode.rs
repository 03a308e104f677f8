//! The FBA encoder (FAPs only, predictive coding).

use fapstream_protocol::{Expression, FAP_COUNT, FapMask, FapValues, Viseme};

use super::arith::{ArEncoder, FreqTable};
use super::bits::BitWriter;
use super::state::CodecState;
use super::{
    END_CODE, MASK_INDEX, PLANE_START_CODE, START_CODE, bound, default_m, dequant, qstep, quant,
    ve_bounds,
};
use crate::fap::text::FapFile;

/// Encoder settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FbaOptions {
    /// Global FAP quantiser 1..=31 (1 = each FAP's own step only).
    pub fap_quant: u8,
    /// An intra frame at least every this many frames (0 = only when needed).
    pub intra_period: u32,
}

impl Default for FbaOptions {
    fn default() -> Self {
        FbaOptions {
            fap_quant: 1,
            intra_period: 25,
        }
    }
}

/// What the encoder did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FbaReport {
    /// Frames coded.
    pub frames: usize,
    /// Of which intra frames.
    pub intra_frames: usize,
    /// Values clamped to the largest codable range (±1860 quantised steps).
    pub clamped: usize,
    /// Size of the stream in bytes.
    pub bytes: usize,
}

/// Encodes FAP frames into an FBA bitstream, one frame at a time.
#[derive(Debug)]
pub struct FbaEncoder {
    w: BitWriter,
    ar: ArEncoder,
    st: CodecState,
    intra_period: u32,
    since_intra: u32,
    report: FbaReport,
    /// Bytes already handed out by [`FbaEncoder::take_bytes`].
    drained: usize,
    /// Whether the bits so far end with `next_start_code()` stuffing.
    stuffed: bool,
}

fn ve_fields(v: &FapValues) -> [i64; 7] {
    let (s, e) = (&v.viseme, &v.expression);
    [
        s.select1,
        s.select2,
        s.blend,
        e.select1,
        e.intensity1,
        e.select2,
        e.intensity2,
    ]
    .map(i64::from)
}

/// A reconstructed frame back from the codec's integer state.
pub(crate) fn frame_from_state(
    mask: FapMask,
    prev: &[i64; FAP_COUNT],
    ve: &[i64; 7],
    bits: [bool; 3],
) -> FapValues {
    let b = |v: i64, hi: i64| v.clamp(0, hi) as u8;
    let mut out = FapValues {
        mask,
        ..FapValues::default()
    };
    if mask.contains(1) {
        out.viseme = Viseme {
            select1: b(ve[0], 14),
            select2: b(ve[1], 14),
            blend: b(ve[2], 63),
            def: bits[0],
        };
    }
    if mask.contains(2) {
        out.expression = Expression {
            select1: b(ve[3], 6),
            intensity1: b(ve[4], 63),
            select2: b(ve[5], 6),
            intensity2: b(ve[6], 63),
            init_face: bits[1],
            def: bits[2],
        };
    }
    for n in mask.iter().filter(|&n| n >= 3) {
        out.values[n - 1] = prev[n - 1].clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32;
    }
    out
}

impl FbaEncoder {
    /// A stream at `fps` frames per second (written into every intra frame).
    pub fn new(fps: f64, opts: &FbaOptions) -> Self {
        let mut w = BitWriter::default();
        w.put(32, START_CODE);
        FbaEncoder {
            w,
            ar: ArEncoder::default(),
            st: CodecState::new(u32::from(opts.fap_quant.clamp(1, 31)), fps),
            intra_period: opts.intra_period,
            since_intra: 0,
            report: FbaReport::default(),
            drained: 0,
            stuffed: false,
        }
    }

    /// Codes one frame; `skip_after` frames are left out before the next one (the decoder
    /// advances its clock by `skip_after + 1` frames). Returns the frame as a decoder will
    /// reconstruct it.
    pub fn encode_frame(&mut self, v: &FapValues, skip_after: u32) -> FapValues {
        self.stuffed = false;
        let mut intra = self.st.mask != Some(v.mask)
            || (self.intra_period > 0 && self.since_intra >= self.intra_period);
        if !intra {
            // Inter differences beyond the inter range force an intra frame with wider ranges.
            for n in v.mask.iter().filter(|&n| n >= 3) {
                let i = n - 1;
                let q = quant(
                    i64::from(v.values[i]) - self.st.prev[i],
                    qstep(i, self.st.fq),
                );
                if q.abs() > bound(self.st.m_p[i], self.st.fq) {
                    intra = true;
                    self.st.m_p[i] = self.needed_m(q.abs(), self.st.m_p[i]);
                }
            }
        }
        self.header(intra, skip_after);
        if intra {
            self.intra_frame(v);
            self.since_intra = 1;
            self.report.intra_frames += 1;
        } else {
            self.inter_frame(v);
            self.since_intra += 1;
        }
        self.report.frames += 1;
        frame_from_state(
            v.mask,
            &self.st.prev,
            &self.st.prev_ve,
            [v.viseme.def, v.expression.init_face, v.expression.def],
        )
    }

    /// The smallest range field >= `at_least` whose bound covers `q` (at most 31).
    fn needed_m(&self, q: i64, at_least: u8) -> u8 {
        (at_least..=31)
            .find(|&m| bound(m, self.st.fq) >= q)
            .unwrap_or(31)
    }

    fn header(&mut self, intra: bool, skip_after: u32) {
        let w = &mut self.w;
        w.bit(intra);
        w.put(2, 1); // FAPs only
        if intra {
            let (rate, sixteenths) = frame_rate_fields(self.st.fps);
            w.bit(true);
            w.put(8, rate);
            w.put(4, sixteenths);
            w.bit(false); // frequency_offset: see the module notes
            w.bit(false); // no time code
        }
        if skip_after > 0 {
            w.bit(true);
            let mut left = skip_after;
            loop {
                let chunk = left.min(15);
                w.put(4, chunk);
                if chunk < 15 {
                    break;
                }
                left -= 15;
            }
        } else {
            w.bit(false);
        }
    }

    fn intra_frame(&mut self, v: &FapValues) {
        let fq = self.st.fq;
        let mask = v.mask;
        // Intra quantised values and the ranges that cover them.
        let mut q = [0i64; FAP_COUNT];
        for n in mask.iter().filter(|&n| n >= 3) {
            let i = n - 1;
            q[i] = quant(i64::from(v.values[i]), qstep(i, fq));
            let m = self.needed_m(q[i].abs(), default_m(i).0);
            self.st.m_i[i] = m;
            let b = bound(m, fq);
            if q[i].abs() > b {
                q[i] = q[i].clamp(-b, b);
                self.report.clamped += 1;
            }
        }
        let w = &mut self.w;
        w.put(5, fq);
        for g in 0..10 {
            w.bit(true); // marker
            let members = MASK_INDEX[g]..MASK_INDEX[g + 1];
            let on = members.clone().filter(|&i| mask.contains(i + 1)).count();
            if on == 0 {
                w.put(2, 0);
            } else if on == members.len() {
                w.put(2, 3);
            } else {
                w.put(2, 1);
                for i in members {
                    w.bit(mask.contains(i + 1));
                }
            }
        }
        w.bit(false); // suggested_gender
        w.bit(false); // predictive coding
        w.put(4, 0b1111); // new intra max/min and inter max/min follow
        for list in 0..4 {
            let mut j = 0;
            for i in 2..FAP_COUNT {
                if MASK_INDEX[2..10].contains(&i) {
                    j = 0;
                }
                if j % 4 == 0 {
                    w.bit(true);
                }
                if mask.contains(i + 1) {
                    let m = if list < 2 {
                        self.st.m_i[i]
                    } else {
                        self.st.m_p[i]
                    };
                    w.put(5, u32::from(m));
                }
                j += 1;
            }
        }
        // Fresh inter tables; intra tables are used once per intra frame.
        self.st.reset_tables(mask, fq);
        let ve = ve_fields(v);
        if mask.contains(1) {
            self.intra_ve(&ve, 0..3);
            self.w.bit(v.viseme.def);
        }
        if mask.contains(2) {
            self.intra_ve(&ve, 3..7);
            self.w.bit(v.expression.init_face);
            self.w.bit(v.expression.def);
        }
        for n in mask.iter().filter(|&n| n >= 3) {
            let i = n - 1;
            let b = bound(self.st.m_i[i], fq);
            let t = FreqTable::new((2 * b + 1) as usize);
            self.ar.encode(&mut self.w, (q[i] + b) as usize, &t);
            self.st.prev[i] = dequant(q[i], qstep(i, fq));
        }
        self.ar.flush(&mut self.w);
        self.st.mask = Some(mask);
    }

    fn intra_ve(&mut self, ve: &[i64; 7], fields: std::ops::Range<usize>) {
        let fq = i64::from(self.st.fq);
        for k in fields {
            let max = ve_bounds(k, self.st.fq).0;
            let blendlike = matches!(k, 2 | 4 | 6);
            let s = if blendlike { quant(ve[k], fq) } else { ve[k] }.clamp(0, max);
            let t = FreqTable::new((max + 1) as usize);
            self.ar.encode(&mut self.w, s as usize, &t);
            self.st.prev_ve[k] = if blendlike { dequant(s, fq) } else { s };
        }
        self.ar.flush(&mut self.w);
    }

    fn inter_ve(&mut self, ve: &[i64; 7], fields: std::ops::Range<usize>) {
        let fq = i64::from(self.st.fq);
        for k in fields {
            let max = ve_bounds(k, self.st.fq).1;
            let blendlike = matches!(k, 2 | 4 | 6);
            let d = ve[k] - self.st.prev_ve[k];
            let q = if blendlike { quant(d, fq) } else { d }.clamp(-max, max);
            let s = (q + max) as usize;
            self.ar.encode(&mut self.w, s, &self.st.ve_tab[k]);
            self.st.ve_tab[k].update(s);
            self.st.prev_ve[k] += if blendlike { dequant(q, fq) } else { q };
        }
        self.ar.flush(&mut self.w);
    }

    fn inter_frame(&mut self, v: &FapValues) {
        let ve = ve_fields(v);
        if v.mask.contains(1) {
            self.inter_ve(&ve, 0..3);
            self.w.bit(v.viseme.def);
        }
        if v.mask.contains(2) {
            self.inter_ve(&ve, 3..7);
            self.w.bit(v.expression.init_face);
            self.w.bit(v.expression.def);
        }
        for n in v.mask.iter().filter(|&n| n >= 3) {
            let i = n - 1;
            let step = qstep(i, self.st.fq);
            let b = bound(self.st.m_p[i], self.st.fq);
            let q = quant(i64::from(v.values[i]) - self.st.prev[i], step).clamp(-b, b);
            let s = (q + b) as usize;
            self.ar.encode(&mut self.w, s, &self.st.p_tab[i]);
            self.st.p_tab[i].update(s);
            self.st.prev[i] += dequant(q, step);
        }
        self.ar.flush(&mut self.w);
    }

    /// Ends the bits so far with MPEG-4 `next_start_code()` stuffing (a 0, then 1s to the byte
    /// boundary; a whole `0111 1111` byte when already aligned), as must come before any start
    /// code: the stream so far is then byte-aligned and may be cut there (a frame sent whole
    /// in one write or datagram). Once only: a second call before the next frame does nothing.
    pub fn align(&mut self) {
        if !self.stuffed {
            self.w.stuff_to_byte();
            self.stuffed = true;
        }
    }

    /// Starts the next frame with a plane start code (`00 00 01 BB`, where a decoder may
    /// resynchronise), after the `next_start_code()` stuffing ([`FbaEncoder::align`], written
    /// here unless it already was).
    pub fn plane_start(&mut self) {
        self.align();
        self.w.put(32, PLANE_START_CODE);
    }

    /// Makes the next frame an intra frame (for a decoder that joins the stream there).
    pub fn force_intra(&mut self) {
        self.st.mask = None;
    }

    /// Takes the stream bytes so far that are final, for a recorder that appends them to its
    /// file after every frame (crash-safe recording), and the partial last byte, zero-padded,
    /// which the next frame continues (write it after the final bytes and overwrite it next
    /// time). [`FbaEncoder::finish`] then returns only the bytes not yet taken.
    pub fn take_bytes(&mut self) -> (Vec<u8>, Option<u8>) {
        let done = self.w.take_complete();
        self.drained += done.len();
        (done, self.w.partial_byte())
    }

    /// Ends the stream (stuffing and end code) and returns its bytes (those not yet taken by
    /// [`FbaEncoder::take_bytes`]) and the report (whose `bytes` is the whole stream's size).
    pub fn finish(mut self) -> (Vec<u8>, FbaReport) {
        self.align();
        self.w.put(32, END_CODE);
        let bytes = self.w.into_bytes();
        self.report.bytes = self.drained + bytes.len();
        (bytes, self.report)
    }
}

/// The frame rate as the 8-bit integer part and 4-bit sixteenths (rounded), 1..=255.
fn frame_rate_fields(fps: f64) -> (u32, u32) {
    let fps = if fps.is_finite() {
        fps.clamp(1.0, 255.9375)
    } else {
        25.0
    };
    let sixteenths = (fps * 16.0).round() as u32;
    (sixteenths / 16, sixteenths % 16)
}

/// Encodes a whole `.fap` file; gaps in its frame numbers become skipped frames.
pub fn encode_fba(file: &FapFile, opts: &FbaOptions) -> (Vec<u8>, FbaReport) {
    let mut enc = FbaEncoder::new(file.header.fps, opts);
    for (k, f) in file.frames.iter().enumerate() {
        let skip = file
            .frames
            .get(k + 1)
            .map(|next| {
                (next.number.saturating_sub(f.number).saturating_sub(1))
                    .clamp(0, i64::from(u32::MAX)) as u32
            })
            .unwrap_or(0);
        enc.encode_frame(&f.values, skip);
    }
    enc.finish()
}
