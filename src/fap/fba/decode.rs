//! The FBA decoder (FAPs, predictive coding). It never panics: bad input ends decoding with
//! an [`FbaError`] naming the bit position.

use std::fmt;

use fapstream_protocol::{FAP_COUNT, FapMask, FapValues};

use super::arith::{ArDecoder, ArError, FreqTable};
use super::bits::{BitReader, Eof};
use super::encode::frame_from_state;
use super::state::CodecState;
use super::{
    END_CODE, MASK_INDEX, PLANE_START_CODE, PLANE_START_CODE_OLD, START_CODE, START_CODE_OLD,
    bound, dequant, qstep, ve_bounds,
};

/// Why an FBA stream could not be decoded (further).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("bit {bit} (byte {}): {reason}", .bit / 8)]
pub struct FbaError {
    /// Bit position where the problem was found.
    pub bit: usize,
    /// What is wrong.
    pub reason: String,
}

/// One decoded frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FbaFrame {
    /// Frame index on the stream's clock (skipped frames counted).
    pub number: u64,
    /// Whether it was an intra frame.
    pub intra: bool,
    /// The reconstructed values.
    pub values: FapValues,
}

/// A decoded stream.
#[derive(Clone, Debug, PartialEq)]
pub struct FbaStream {
    /// Frame rate from the last intra frame (30 when none says).
    pub fps: f64,
    /// The frames decoded.
    pub frames: Vec<FbaFrame>,
    /// Whether the end code was reached.
    pub complete: bool,
    /// Why decoding stopped early, if it did.
    pub error: Option<FbaError>,
}

impl fmt::Display for FbaStream {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} frames at {} fps", self.frames.len(), self.fps)
    }
}

struct Decoder<'a> {
    r: BitReader<'a>,
    st: CodecState,
    bits: [bool; 3],
    next_number: u64,
}

impl Decoder<'_> {
    fn err(&self, reason: impl Into<String>) -> FbaError {
        FbaError {
            bit: self.r.pos(),
            reason: reason.into(),
        }
    }

    fn get(&mut self, n: u32) -> Result<u32, FbaError> {
        self.r
            .get(n)
            .map_err(|Eof| self.err("stream ends inside a frame"))
    }

    fn ar(&self, e: ArError) -> FbaError {
        self.err(match e {
            ArError::Corrupt => "arithmetic-coded data is corrupt",
            ArError::Stuffing => "stuffing bit after 22 zeros is 0",
            ArError::Eof => "arithmetic-coded segment runs past the end",
        })
    }

    fn frame(&mut self) -> Result<Option<FbaFrame>, FbaError> {
        let intra = self.get(1)? == 1;
        let paramset = self.get(2)?;
        if paramset & 2 != 0 {
            return Err(self.err("BAP data is not supported"));
        }
        if paramset & 1 == 0 {
            return Ok(None);
        }
        if intra {
            if self.get(1)? == 1 {
                let rate = self.get(8)?;
                let sixteenths = self.get(4)?;
                let offset = self.get(1)? == 1;
                let mut fps = f64::from(rate) + f64::from(sixteenths) / 16.0;
                if offset {
                    fps *= 1000.0 / 1001.0;
                }
                if fps > 0.0 {
                    self.st.fps = fps;
                }
            }
            if self.get(1)? == 1 {
                self.get(18)?; // time code: hours 5, minutes 6, marker 1, seconds 6
            }
        }
        let mut skip: u64 = 0;
        if self.get(1)? == 1 {
            loop {
                let v = self.get(4)?;
                skip += u64::from(v);
                if v != 15 {
                    break;
                }
            }
        }
        if intra {
            self.intra_data()?;
        } else {
            self.inter_data()?;
        }
        let Some(mask) = self.st.mask else {
            return Err(self.err("inter frame before any intra frame"));
        };
        let number = self.next_number;
        self.next_number = number.saturating_add(skip).saturating_add(1);
        Ok(Some(FbaFrame {
            number,
            intra,
            values: frame_from_state(mask, &self.st.prev, &self.st.prev_ve, self.bits),
        }))
    }

    fn intra_data(&mut self) -> Result<(), FbaError> {
        let fq = self.get(5)?;
        self.st.fq = fq;
        let mut bits: u128 = 0;
        for g in 0..10 {
            if self.get(1)? != 1 {
                return Err(self.err(format!("marker bit of FAP group {} is 0", g + 1)));
            }
            let members = MASK_INDEX[g]..MASK_INDEX[g + 1];
            match self.get(2)? {
                0 => {}
                3 => members.for_each(|i| bits |= 1 << i),
                _ => {
                    for i in members {
                        if self.get(1)? == 1 {
                            bits |= 1 << i;
                        }
                    }
                }
            }
        }
        let mask = FapMask::from_bits(bits).ok_or_else(|| self.err("bad mask"))?;
        self.get(1)?; // suggested_gender
        if self.get(1)? != 0 {
            return Err(self.err("DCT (segment) coding is not supported"));
        }
        let flags = self.get(4)?;
        for list in 0..4 {
            if flags & (8 >> list) == 0 {
                continue;
            }
            let mut j = 0;
            for i in 2..FAP_COUNT {
                if MASK_INDEX[2..10].contains(&i) {
                    j = 0;
                }
                if j % 4 == 0 {
                    self.get(1)?; // marker
                }
                if mask.contains(i + 1) {
                    let m = self.get(5)? as u8;
                    if list < 2 {
                        self.st.m_i[i] = m;
                    } else {
                        self.st.m_p[i] = m;
                    }
                }
                j += 1;
            }
        }
        self.st.reset_tables(mask, fq);
        self.st.mask = Some(mask);
        self.segments(mask, true)
    }

    fn inter_data(&mut self) -> Result<(), FbaError> {
        let Some(mask) = self.st.mask else {
            return Err(self.err("inter frame before any intra frame"));
        };
        self.segments(mask, false)
    }

    fn segments(&mut self, mask: FapMask, intra: bool) -> Result<(), FbaError> {
        if mask.contains(1) {
            self.ve_segment(0..3, intra)?;
            self.bits[0] = self.get(1)? == 1;
        }
        if mask.contains(2) {
            self.ve_segment(3..7, intra)?;
            self.bits[1] = self.get(1)? == 1;
            self.bits[2] = self.get(1)? == 1;
        }
        let mut d = ArDecoder::start(&self.r);
        for n in mask.iter().filter(|&n| n >= 3) {
            let i = n - 1;
            let step = qstep(i, self.st.fq);
            if intra {
                let b = bound(self.st.m_i[i], self.st.fq);
                let t = FreqTable::new((2 * b + 1) as usize);
                let s = d.decode(&self.r, &t).map_err(|e| self.ar(e))?;
                self.st.prev[i] = dequant(s as i64 - b, step);
            } else {
                let b = bound(self.st.m_p[i], self.st.fq);
                let s = d
                    .decode(&self.r, &self.st.p_tab[i])
                    .map_err(|e| self.ar(e))?;
                self.st.p_tab[i].update(s);
                self.st.prev[i] = self.st.prev[i].saturating_add(dequant(s as i64 - b, step));
            }
        }
        d.finish(&mut self.r).map_err(|e| self.ar(e))
    }

    fn ve_segment(&mut self, fields: std::ops::Range<usize>, intra: bool) -> Result<(), FbaError> {
        let fq = i64::from(self.st.fq);
        let mut d = ArDecoder::start(&self.r);
        for k in fields {
            let (imax, pmax) = ve_bounds(k, self.st.fq);
            let blendlike = matches!(k, 2 | 4 | 6);
            if intra {
                let t = FreqTable::new((imax + 1) as usize);
                let s = d.decode(&self.r, &t).map_err(|e| self.ar(e))? as i64;
                self.st.prev_ve[k] = if blendlike { dequant(s, fq) } else { s };
            } else {
                let s = d
                    .decode(&self.r, &self.st.ve_tab[k])
                    .map_err(|e| self.ar(e))?;
                self.st.ve_tab[k].update(s);
                let q = s as i64 - pmax;
                self.st.prev_ve[k] += if blendlike { dequant(q, fq) } else { q };
            }
        }
        d.finish(&mut self.r).map_err(|e| self.ar(e))
    }
}

/// Decodes an FBA stream. Errors only when the input does not start with an FBA start
/// code; later problems end decoding, keeping the frames decoded so far and the error.
pub fn decode_fba(bytes: &[u8]) -> Result<FbaStream, FbaError> {
    let mut r = BitReader::new(bytes);
    let start = r.get(32).map_err(|Eof| FbaError {
        bit: 0,
        reason: "shorter than a start code".to_string(),
    })?;
    if start != START_CODE && start != START_CODE_OLD {
        return Err(FbaError {
            bit: 0,
            reason: format!("starts with {start:#010x}, not the FBA start code 0x000001ba"),
        });
    }
    let mut d = Decoder {
        r,
        st: CodecState::new(1, 30.0),
        bits: [false; 3],
        next_number: 0,
    };
    let mut frames = Vec::new();
    let (complete, error) = loop {
        match d.r.peek_aligned32() {
            Some((END_CODE, _)) => break (true, None),
            Some((PLANE_START_CODE | PLANE_START_CODE_OLD, p)) => d.r.seek(p + 32),
            _ => {}
        }
        if d.r.pos() >= d.r.len_bits() {
            break (false, Some(d.err("stream ends without the end code")));
        }
        let before = d.r.pos();
        match d.frame() {
            Ok(Some(f)) => frames.push(f),
            Ok(None) => {}
            Err(e) => break (false, Some(e)),
        }
        if d.r.pos() <= before {
            break (false, Some(d.err("no progress")));
        }
    };
    Ok(FbaStream {
        fps: d.st.fps,
        frames,
        complete,
        error,
    })
}
