//! The FBA arithmetic coder: a 16-bit integer coder (top 65535, quarter points 16384 /
//! 32768 / 49152) with adaptive cumulative-frequency tables (counts start at 1, +1 per
//! symbol, halved when the total reaches 16383) and start-code emulation prevention (a 1 is
//! stuffed after 22 consecutive 0 bits). Each coded segment ends with a two-bit flush; the
//! decoder primes 16 bits and, at the end of a segment, returns to the exact bit after the
//! segment, as the visage decoder does by stepping back 14 bits.

use super::bits::{BitReader, BitWriter};

const TOP: i64 = 65535;
const Q1: i64 = 16384;
const HALF: i64 = 32768;
const Q3: i64 = 49152;
const MAX_FREQUENCY: u32 = 16383;
const MAX_ZERO_RUN: u32 = 22;

/// Narrows the interval `[low, high]` to symbol `s` of `table` (encoder and decoder alike).
fn narrow(low: &mut i64, high: &mut i64, table: &FreqTable, s: usize) {
    let total = i64::from(table.cum[0]);
    let length = *high - *low + 1;
    *high = *low - 1 + length * i64::from(table.cum[s]) / total;
    *low += length * i64::from(table.cum[s + 1]) / total;
}

/// The interval's next rescaling: below the half, above it, or within the middle half, the
/// offset (0, `HALF` or `Q1`) is taken off and the interval doubled; `None` when it needs none.
fn rescale(low: &mut i64, high: &mut i64) -> Option<i64> {
    let offset = if *high < HALF {
        0
    } else if *low >= HALF {
        HALF
    } else if *low >= Q1 && *high < Q3 {
        Q1
    } else {
        return None;
    };
    *low = 2 * (*low - offset);
    *high = 2 * (*high - offset) + 1;
    Some(offset)
}

/// An adaptive frequency table over symbols `0..n`.
#[derive(Clone, Debug)]
pub(crate) struct FreqTable {
    freq: Vec<u32>,
    /// cum[k] = sum of freq[k..]; cum[n] = 0 (descending, as in the codec).
    cum: Vec<u32>,
}

impl FreqTable {
    /// A table of `n` (>= 1) symbols, each with count 1.
    pub(crate) fn new(n: usize) -> Self {
        let n = n.max(1);
        FreqTable {
            freq: vec![1; n],
            cum: (0..=n).map(|j| (n - j) as u32).collect(),
        }
    }

    /// Number of symbols.
    pub(crate) fn len(&self) -> usize {
        self.freq.len()
    }

    /// Counts one more `symbol` (the inter-frame adaptation).
    pub(crate) fn update(&mut self, symbol: usize) {
        let n = self.freq.len();
        if symbol >= n {
            return;
        }
        if self.cum[0] == MAX_FREQUENCY {
            let mut c = 0;
            for i in (0..n).rev() {
                self.freq[i] = self.freq[i].div_ceil(2);
                c += self.freq[i];
                self.cum[i] = c;
            }
            self.cum[n] = 0;
        }
        self.freq[symbol] += 1;
        for c in &mut self.cum[..=symbol] {
            *c += 1;
        }
    }
}

/// The encoder side.
#[derive(Clone, Debug)]
pub(crate) struct ArEncoder {
    low: i64,
    high: i64,
    opposite: u32,
    zero_run: u32,
}

impl Default for ArEncoder {
    fn default() -> Self {
        ArEncoder {
            low: 0,
            high: TOP,
            opposite: 0,
            zero_run: 0,
        }
    }
}

impl ArEncoder {
    fn emit(&mut self, w: &mut BitWriter, bit: bool) {
        if self.zero_run == MAX_ZERO_RUN {
            w.bit(true);
            self.zero_run = 0;
        }
        w.bit(bit);
        if bit {
            self.zero_run = 0;
        } else {
            self.zero_run += 1;
        }
    }

    fn emit_with_opposites(&mut self, w: &mut BitWriter, bit: bool) {
        self.emit(w, bit);
        while self.opposite > 0 {
            self.emit(w, !bit);
            self.opposite -= 1;
        }
    }

    /// Codes `symbol` (< table.len()) with `table` (the caller adapts the table).
    pub(crate) fn encode(&mut self, w: &mut BitWriter, symbol: usize, table: &FreqTable) {
        let s = symbol.min(table.len() - 1);
        narrow(&mut self.low, &mut self.high, table, s);
        while let Some(offset) = rescale(&mut self.low, &mut self.high) {
            match offset {
                0 => self.emit_with_opposites(w, false),
                HALF => self.emit_with_opposites(w, true),
                _ => self.opposite += 1,
            }
        }
    }

    /// Ends the segment (two or more bits) and resets the coder for the next one.
    pub(crate) fn flush(&mut self, w: &mut BitWriter) {
        self.opposite += 1;
        let bit = self.low >= Q1;
        self.emit_with_opposites(w, bit);
        *self = ArEncoder::default();
    }
}

/// Why a segment could not be decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ArError {
    /// The code value left the coding interval (corrupt data).
    Corrupt,
    /// A stuffing bit after 22 zeros was 0.
    Stuffing,
    /// The segment runs past the end of the input.
    Eof,
}

/// The decoder side, over one segment starting at a bit position.
#[derive(Clone, Debug)]
pub(crate) struct ArDecoder {
    start: usize,
    /// Raw position of the next bit to read (lookahead included).
    raw: usize,
    zero_run: u32,
    low: i64,
    high: i64,
    code: i64,
    /// Renormalisation shifts so far.
    shifts: usize,
}

impl ArDecoder {
    /// Starts a segment at the reader's position, priming 16 bits.
    pub(crate) fn start(r: &BitReader<'_>) -> Self {
        let mut d = ArDecoder {
            start: r.pos(),
            raw: r.pos(),
            zero_run: 0,
            low: 0,
            high: TOP,
            code: 0,
            shifts: 0,
        };
        for _ in 0..16 {
            d.code = 2 * d.code + i64::from(d.next_bit(r));
        }
        d
    }

    /// The next logical bit (stuffing skipped; zeros past the end of the input).
    fn next_bit(&mut self, r: &BitReader<'_>) -> u8 {
        if self.zero_run == MAX_ZERO_RUN {
            self.raw += 1; // the stuffed 1 (checked exactly in `finish`)
            self.zero_run = 0;
        }
        let b = r.bit_at(self.raw).unwrap_or(false);
        self.raw += 1;
        if b {
            self.zero_run = 0;
        } else {
            self.zero_run += 1;
        }
        u8::from(b)
    }

    /// Decodes one symbol of `table`.
    pub(crate) fn decode(
        &mut self,
        r: &BitReader<'_>,
        table: &FreqTable,
    ) -> Result<usize, ArError> {
        let total = i64::from(table.cum[0]);
        let length = self.high - self.low + 1;
        if self.code < self.low || self.code > self.high || length <= 0 {
            return Err(ArError::Corrupt);
        }
        let cum = ((self.code - self.low + 1) * total - 1) / length;
        if !(0..total).contains(&cum) {
            return Err(ArError::Corrupt);
        }
        let s = table.cum[1..].partition_point(|&c| i64::from(c) > cum);
        if s >= table.len() {
            return Err(ArError::Corrupt);
        }
        narrow(&mut self.low, &mut self.high, table, s);
        while let Some(offset) = rescale(&mut self.low, &mut self.high) {
            self.code = 2 * (self.code - offset) + i64::from(self.next_bit(r));
            self.shifts += 1;
            if self.shifts > r.len_bits() + 64 {
                return Err(ArError::Eof);
            }
        }
        Ok(s)
    }

    /// Ends the segment: moves the reader to the bit right after the encoder's flush
    /// (shifts + 2 coded bits, plus the stuffing among them), checking stuffing bits.
    pub(crate) fn finish(self, r: &mut BitReader<'_>) -> Result<(), ArError> {
        let mut need = self.shifts + 2;
        let mut pos = self.start;
        let mut zeros = 0;
        while need > 0 {
            if zeros == MAX_ZERO_RUN {
                if !r.bit_at(pos).ok_or(ArError::Eof)? {
                    return Err(ArError::Stuffing);
                }
                pos += 1;
                zeros = 0;
            }
            let b = r.bit_at(pos).ok_or(ArError::Eof)?;
            pos += 1;
            zeros = if b { 0 } else { zeros + 1 };
            need -= 1;
        }
        r.seek(pos);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symbols_round_trip_through_segments() {
        let symbols: Vec<usize> = (0..500).map(|i| (i * 7919 % 61) % 61).collect();
        let mut w = BitWriter::default();
        let mut enc = ArEncoder::default();
        let mut t = FreqTable::new(61);
        for &s in &symbols {
            enc.encode(&mut w, s, &t);
            t.update(s);
        }
        enc.flush(&mut w);
        w.put(7, 0b1010101);
        // A second segment of all-zero symbols (long zero runs: exercises stuffing).
        let mut t0 = FreqTable::new(3000);
        for _ in 0..300 {
            enc.encode(&mut w, 0, &t0);
            t0.update(0);
        }
        enc.flush(&mut w);
        w.put(5, 0b10011);
        let bytes = w.into_bytes();
        let mut r = BitReader::new(&bytes);
        let mut d = ArDecoder::start(&r);
        let mut t = FreqTable::new(61);
        for &s in &symbols {
            let got = d.decode(&r, &t).unwrap();
            assert_eq!(got, s);
            t.update(got);
        }
        d.finish(&mut r).unwrap();
        assert_eq!(r.get(7), Ok(0b1010101));
        let mut d = ArDecoder::start(&r);
        let mut t0 = FreqTable::new(3000);
        for _ in 0..300 {
            assert_eq!(d.decode(&r, &t0), Ok(0));
            t0.update(0);
        }
        d.finish(&mut r).unwrap();
        assert_eq!(r.get(5), Ok(0b10011));
    }

    #[test]
    fn halving_keeps_tables_in_step() {
        let mut t = FreqTable::new(5);
        for i in 0..40_000 {
            t.update(i % 3);
        }
        assert!(t.cum[0] <= MAX_FREQUENCY);
        assert!(t.cum.windows(2).all(|w| w[0] > w[1]));
    }
}
