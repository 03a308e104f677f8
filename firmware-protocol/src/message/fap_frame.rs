//! The FapFrame message body (`PROTOCOL.md` §5.3): mask, FAP 1, FAP 2, packed values.
//!
//! | bytes | field |
//! |---|---|
//! | 9 | 68-bit FAP mask, little-endian (bit n-1 = FAP n; bits 68..71 zero) |
//! | 2 | FAP 1 viseme, present iff FAP 1 is in the mask |
//! | 3 | FAP 2 expression, present iff FAP 2 is in the mask |
//! | rest | the values of the masked FAPs 3..=68, ascending, bit-packed (`PROTOCOL.md` §5.3) |

use super::bitpack::{self, BLOCK, BitReader, MAX_WIDTH, WIDTH_BITS, unzigzag};
use crate::error::Error;
use crate::fap_set::{Expression, FAP_COUNT, FapMask, FapValues, Viseme};

/// Bytes of the mask field.
pub(crate) const MASK_LEN: usize = 9;
/// Bytes of the FAP 1 (viseme) field.
pub(crate) const VISEME_LEN: usize = 2;
/// Bytes of the FAP 2 (expression) field.
pub(crate) const EXPRESSION_LEN: usize = 3;
/// Highest viseme id.
pub(crate) const MAX_VISEME: u8 = 14;
/// Highest expression id.
pub(crate) const MAX_EXPRESSION: u8 = 6;
/// Highest blend or intensity.
pub(crate) const MAX_LEVEL: u8 = 63;

/// One frame of FAPs: the validated representation of a FapFrame body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FapFrame {
    /// Key frame: the mask lists every FAP the sender drives and absent ones go to neutral.
    /// Otherwise a receiver keeps the last value of FAPs absent from the mask.
    pub key_frame: bool,
    /// The mask and the values. Values of FAPs outside the mask are not sent (decoded as 0).
    pub values: FapValues,
}

/// Writes the mask into the first [`MASK_LEN`] bytes of `out`
/// ([`Error::BufferTooSmall`] if `out` is shorter).
pub(crate) fn encode_mask(mask: FapMask, out: &mut [u8]) -> Result<(), Error> {
    let dst = out
        .first_chunk_mut::<MASK_LEN>()
        .ok_or(Error::BufferTooSmall)?;
    let bits = mask.bits().to_le_bytes();
    for (d, b) in dst.iter_mut().zip(bits) {
        *d = b;
    }
    Ok(())
}

/// Reads and validates a mask.
pub(crate) fn decode_mask(bytes: &[u8]) -> Result<FapMask, Error> {
    let src = bytes.get(..MASK_LEN).ok_or(Error::BadLength)?;
    let mut raw = [0u8; 16];
    raw[..MASK_LEN].copy_from_slice(src);
    FapMask::from_bits(u128::from_le_bytes(raw)).ok_or(Error::InvalidField("fap mask bits 68..71"))
}

fn encode_viseme(v: &Viseme) -> Result<[u8; VISEME_LEN], Error> {
    if v.select1 > MAX_VISEME {
        return Err(Error::InvalidField("viseme.select1"));
    }
    if v.select2 > MAX_VISEME {
        return Err(Error::InvalidField("viseme.select2"));
    }
    if v.blend > MAX_LEVEL {
        return Err(Error::InvalidField("viseme.blend"));
    }
    Ok([v.select1 | v.select2 << 4, v.blend | u8::from(v.def) << 7])
}

fn decode_viseme(b: &[u8]) -> Result<Viseme, Error> {
    let (s, x) = match b {
        [s, x, ..] => (*s, *x),
        _ => return Err(Error::BadLength),
    };
    let v = Viseme {
        select1: s & 0x0F,
        select2: s >> 4,
        blend: x & 0x3F,
        def: x & 0x80 != 0,
    };
    if v.select1 > MAX_VISEME {
        return Err(Error::InvalidField("viseme.select1"));
    }
    if v.select2 > MAX_VISEME {
        return Err(Error::InvalidField("viseme.select2"));
    }
    if x & 0x40 != 0 {
        return Err(Error::InvalidField("viseme reserved bit"));
    }
    Ok(v)
}

fn encode_expression(e: &Expression) -> Result<[u8; EXPRESSION_LEN], Error> {
    if e.select1 > MAX_EXPRESSION {
        return Err(Error::InvalidField("expression.select1"));
    }
    if e.select2 > MAX_EXPRESSION {
        return Err(Error::InvalidField("expression.select2"));
    }
    if e.intensity1 > MAX_LEVEL {
        return Err(Error::InvalidField("expression.intensity1"));
    }
    if e.intensity2 > MAX_LEVEL {
        return Err(Error::InvalidField("expression.intensity2"));
    }
    let b0 = e.select1 | e.select2 << 3 | u8::from(e.init_face) << 6 | u8::from(e.def) << 7;
    Ok([b0, e.intensity1, e.intensity2])
}

fn decode_expression(b: &[u8]) -> Result<Expression, Error> {
    let (b0, i1, i2) = match b {
        [b0, i1, i2, ..] => (*b0, *i1, *i2),
        _ => return Err(Error::BadLength),
    };
    let e = Expression {
        select1: b0 & 0x07,
        intensity1: i1,
        select2: (b0 >> 3) & 0x07,
        intensity2: i2,
        init_face: b0 & 0x40 != 0,
        def: b0 & 0x80 != 0,
    };
    if e.select1 > MAX_EXPRESSION {
        return Err(Error::InvalidField("expression.select1"));
    }
    if e.select2 > MAX_EXPRESSION {
        return Err(Error::InvalidField("expression.select2"));
    }
    if i1 > MAX_LEVEL {
        return Err(Error::InvalidField("expression.intensity1"));
    }
    if i2 > MAX_LEVEL {
        return Err(Error::InvalidField("expression.intensity2"));
    }
    Ok(e)
}

/// The masked low-level values in ascending FAP order, and how many there are.
fn masked_values(v: &FapValues) -> ([i32; FAP_COUNT], usize) {
    let mut out = [0i32; FAP_COUNT];
    let mut n = 0;
    let mut bits = v.mask.bits() >> 2;
    while bits != 0 {
        let idx = bits.trailing_zeros() as usize + 2;
        if let (Some(o), Some(&x)) = (out.get_mut(n), v.values.get(idx)) {
            *o = x;
            n += 1;
        }
        bits &= bits - 1;
    }
    (out, n)
}

impl FapFrame {
    /// Body bytes this frame encodes to.
    pub fn body_len(&self) -> usize {
        let (vals, n) = masked_values(&self.values);
        self.fixed_len() + bitpack::packed_len(vals.get(..n).unwrap_or(&[]))
    }

    fn fixed_len(&self) -> usize {
        let m = self.values.mask;
        MASK_LEN
            + if m.contains(1) { VISEME_LEN } else { 0 }
            + if m.contains(2) { EXPRESSION_LEN } else { 0 }
    }

    /// Encodes the body into `out`; returns its length.
    pub fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        let m = self.values.mask;
        encode_mask(m, out)?;
        let mut pos = MASK_LEN;
        if m.contains(1) {
            let b = encode_viseme(&self.values.viseme)?;
            out.get_mut(pos..pos + VISEME_LEN)
                .ok_or(Error::BufferTooSmall)?
                .copy_from_slice(&b);
            pos += VISEME_LEN;
        }
        if m.contains(2) {
            let b = encode_expression(&self.values.expression)?;
            out.get_mut(pos..pos + EXPRESSION_LEN)
                .ok_or(Error::BufferTooSmall)?
                .copy_from_slice(&b);
            pos += EXPRESSION_LEN;
        }
        let dst = out.get_mut(pos..).ok_or(Error::BufferTooSmall)?;
        let low = FapMask::low_level().bits();
        let packed = if m.bits() & low == low {
            bitpack::pack(&self.values.values[2..], dst)?
        } else {
            let (vals, n) = masked_values(&self.values);
            bitpack::pack(vals.get(..n).unwrap_or(&[]), dst)?
        };
        Ok(pos + packed)
    }

    /// Decodes and validates a body.
    pub fn decode_body(body: &[u8], key_frame: bool) -> Result<FapFrame, Error> {
        let (mask, viseme, expression, packed) = split_body(body)?;
        let mut values = FapValues {
            mask,
            viseme: viseme.unwrap_or_default(),
            expression: expression.unwrap_or_default(),
            values: [0; FAP_COUNT],
        };
        let low = FapMask::low_level().bits();
        if mask.bits() & low == low {
            // Every low-level FAP: the values are already in FAP order.
            bitpack::unpack(packed, &mut values.values[2..])?;
            return Ok(FapFrame { key_frame, values });
        }
        let (mut all, n) = ([0i32; FAP_COUNT], (mask.bits() >> 2).count_ones() as usize);
        let vals = all.get_mut(..n).ok_or(Error::InvalidField("fap mask"))?;
        bitpack::unpack(packed, vals)?;
        let mut bits = mask.bits() >> 2;
        for &v in vals.iter() {
            if let Some(slot) = values.values.get_mut(bits.trailing_zeros() as usize + 2) {
                *slot = v;
            }
            bits &= bits - 1;
        }
        Ok(FapFrame { key_frame, values })
    }
}

type Split<'a> = (FapMask, Option<Viseme>, Option<Expression>, &'a [u8]);

fn split_body(body: &[u8]) -> Result<Split<'_>, Error> {
    let mask = decode_mask(body)?;
    let mut pos = MASK_LEN;
    let viseme = if mask.contains(1) {
        let v = decode_viseme(body.get(pos..).ok_or(Error::BadLength)?)?;
        pos += VISEME_LEN;
        Some(v)
    } else {
        None
    };
    let expression = if mask.contains(2) {
        let e = decode_expression(body.get(pos..).ok_or(Error::BadLength)?)?;
        pos += EXPRESSION_LEN;
        Some(e)
    } else {
        None
    };
    Ok((
        mask,
        viseme,
        expression,
        body.get(pos..).ok_or(Error::BadLength)?,
    ))
}

/// A zero-copy, validated view of a FapFrame body: the values are decoded lazily by
/// [`FapFrameView::values`], which cannot fail once [`FapFrameView::parse`] succeeded.
#[derive(Clone, Copy, Debug)]
pub struct FapFrameView<'a> {
    mask: FapMask,
    viseme: Option<Viseme>,
    expression: Option<Expression>,
    packed: &'a [u8],
}

impl<'a> FapFrameView<'a> {
    /// Checks the whole body (mask, fields, block widths, length, padding) without copying.
    pub fn parse(body: &'a [u8]) -> Result<Self, Error> {
        let (mask, viseme, expression, packed) = split_body(body)?;
        let n = (mask.bits() >> 2).count_ones() as usize;
        bitpack::skip_values(packed, n)?.check_end()?;
        Ok(FapFrameView {
            mask,
            viseme,
            expression,
            packed,
        })
    }

    /// The FAP mask.
    pub fn mask(&self) -> FapMask {
        self.mask
    }

    /// FAP 1, if in the mask.
    pub fn viseme(&self) -> Option<Viseme> {
        self.viseme
    }

    /// FAP 2, if in the mask.
    pub fn expression(&self) -> Option<Expression> {
        self.expression
    }

    /// The masked low-level FAPs as `(fap number, value)`, ascending.
    pub fn values(&self) -> ValueIter<'a> {
        ValueIter {
            reader: BitReader::new(self.packed),
            mask_bits: self.mask.bits() >> 2,
            width: 0,
            left_in_block: 0,
        }
    }
}

/// Iterator over the values of a [`FapFrameView`].
#[derive(Clone, Debug)]
pub struct ValueIter<'a> {
    reader: BitReader<'a>,
    mask_bits: u128,
    width: u32,
    left_in_block: usize,
}

impl Iterator for ValueIter<'_> {
    type Item = (usize, i32);

    fn next(&mut self) -> Option<(usize, i32)> {
        if self.mask_bits == 0 {
            return None;
        }
        if self.left_in_block == 0 {
            // Validated by `parse`: a width <= 32 exists here.
            self.width = self.reader.read(WIDTH_BITS)?.min(MAX_WIDTH);
            self.left_in_block = BLOCK;
        }
        let v = unzigzag(self.reader.read(self.width)?);
        self.left_in_block -= 1;
        let fap = self.mask_bits.trailing_zeros() as usize + 3;
        self.mask_bits &= self.mask_bits - 1;
        Some((fap, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> FapValues {
        let mut v = FapValues::default();
        v.mask.set(1, true);
        v.viseme = Viseme {
            select1: 3,
            select2: 14,
            blend: 40,
            def: true,
        };
        v.mask.set(2, true);
        v.expression = Expression {
            select1: 1,
            intensity1: 63,
            select2: 6,
            intensity2: 2,
            init_face: true,
            def: false,
        };
        for f in 3..=68 {
            v.set(f, (f as i32 - 30) * 37);
        }
        v.set(48, -60000);
        v
    }

    #[test]
    fn body_round_trip_and_view() {
        let f = FapFrame {
            key_frame: true,
            values: sample(),
        };
        let mut buf = [0u8; 400];
        let n = f.encode_body(&mut buf).unwrap();
        assert_eq!(n, f.body_len());
        assert_eq!(FapFrame::decode_body(&buf[..n], true).unwrap(), f);
        let view = FapFrameView::parse(&buf[..n]).unwrap();
        assert_eq!(view.viseme(), Some(f.values.viseme));
        let mut count = 0;
        for (fap, v) in view.values() {
            assert_eq!(f.values.get(fap), Some(v));
            count += 1;
        }
        assert_eq!(count, 66);
        assert_eq!(
            FapFrameView::parse(&buf[..n - 1]).unwrap_err(),
            Error::BadLength
        );
    }

    #[test]
    fn mask_encoder_reports_a_short_buffer() {
        let mut short = [0u8; MASK_LEN - 1];
        assert_eq!(
            encode_mask(FapMask::all(), &mut short),
            Err(Error::BufferTooSmall)
        );
        let mut exact = [0u8; MASK_LEN];
        assert_eq!(encode_mask(FapMask::all(), &mut exact), Ok(()));
        assert_eq!(decode_mask(&exact), Ok(FapMask::all()));
        let f = FapFrame {
            key_frame: false,
            values: FapValues::default(),
        };
        for len in 0..MASK_LEN {
            let mut buf = [0u8; MASK_LEN];
            assert_eq!(
                f.encode_body(&mut buf[..len]),
                Err(Error::BufferTooSmall),
                "{len}"
            );
        }
    }

    #[test]
    fn field_ranges() {
        let mut v = sample();
        v.viseme.select2 = 15;
        let f = FapFrame {
            key_frame: false,
            values: v,
        };
        let mut buf = [0u8; 400];
        assert_eq!(
            f.encode_body(&mut buf),
            Err(Error::InvalidField("viseme.select2"))
        );
        let mut bad_mask = [0u8; 10];
        bad_mask[8] = 0x10;
        assert!(matches!(
            FapFrame::decode_body(&bad_mask, false),
            Err(Error::InvalidField(_))
        ));
    }
}
