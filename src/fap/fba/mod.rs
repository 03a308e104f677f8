//! The binary MPEG-4 FBA bitstream (`.fba`) for FAPs, as the visage|SDK codec writes and
//! reads it (reference §8): predictive coding, 16-bit adaptive arithmetic coder.
//!
//! Stream: `00 00 01 BA`, frames bit-packed back to back, stuffing to the byte boundary,
//! `00 00 01 B1`. The encoder writes an intra frame first, whenever the mask changes, every
//! [`FbaOptions::intra_period`] frames, and when a difference exceeds the inter range; each
//! intra frame carries the frame rate and explicit intra/inter ranges for every FAP it
//! sends, so a decoder never depends on its built-in default ranges. Values are quantised
//! with the FAP's step × `fap_quant` (reconstruction error at most half a step); FAP 1 and 2
//! selects are exact, blend and intensities are quantised by `fap_quant`. BAPs, time codes
//! and DCT coding are not produced; the decoder rejects streams that use BAPs or DCT coding.
//!
//! Compatibility notes (visage sources read): the visage decoder computes the
//! 1000/1001 frame-rate offset with integer division (it becomes 0), so the encoder never
//! sets `frequency_offset`; its encoder API swaps FAP 2's second select and first intensity,
//! while its decoder and `.fap` reader use the order select1, intensity1, select2,
//! intensity2 — this codec uses the decoder's order.

mod arith;
mod bits;
mod decode;
mod encode;
mod state;

pub use decode::{FbaError, FbaFrame, FbaStream, decode_fba};
pub use encode::{FbaEncoder, FbaOptions, FbaReport, encode_fba};

use crate::fap::table::FAPS;

/// `fba_object_start_code`.
pub(crate) const START_CODE: u32 = 0x0000_01BA;
/// Legacy start code the visage decoder also accepts.
pub(crate) const START_CODE_OLD: u32 = 0x0000_0101;
/// `fba_object_plane_start_code` (optional before a frame).
pub(crate) const PLANE_START_CODE: u32 = 0x0000_01BB;
/// Legacy plane start code.
pub(crate) const PLANE_START_CODE_OLD: u32 = 0x0000_0103;
/// `visual_object_sequence_end_code`, used as the FBA end code.
pub(crate) const END_CODE: u32 = 0x0000_01B1;
/// Range unit of the new-min/max fields.
pub(crate) const RANGE_DELTA: i64 = 60;
/// FAP number ranges of the 10 groups, 0-based FAP indices.
pub(crate) const MASK_INDEX: [usize; 11] = [0, 2, 18, 30, 38, 42, 47, 50, 60, 64, 68];

/// The quantiser step of FAP index `i` (0-based) times `fap_quant` (0 = no quantisation).
pub(crate) fn qstep(i: usize, fap_quant: u32) -> i64 {
    i64::from(FAPS[i].quant_step) * i64::from(fap_quant)
}

/// The default intra and inter range of FAP index `i`, in units of 60 (rounded up).
pub(crate) fn default_m(i: usize) -> (u8, u8) {
    let f = &FAPS[i];
    (f.i_range.div_ceil(60) as u8, f.p_range.div_ceil(60) as u8)
}

/// Fresh inter-frame frequency tables, shared by encoder and decoder: one per FAP (a
/// masked low-level FAP gets `2 * bound + 1` symbols, every other FAP one) and one per FAP 1/2
/// field.
pub(crate) fn inter_tables(
    mask: fapstream_protocol::FapMask,
    m_p: &[u8; fapstream_protocol::FAP_COUNT],
    fap_quant: u32,
) -> (Vec<arith::FreqTable>, Vec<arith::FreqTable>) {
    let p_tab = (0..fapstream_protocol::FAP_COUNT)
        .map(|i| {
            let n = if i >= 2 && mask.contains(i + 1) {
                2 * bound(m_p[i], fap_quant) + 1
            } else {
                1
            };
            arith::FreqTable::new(n as usize)
        })
        .collect();
    let ve_tab = (0..7)
        .map(|k| arith::FreqTable::new((2 * ve_bounds(k, fap_quant).1 + 1) as usize))
        .collect();
    (p_tab, ve_tab)
}

/// A range field `m` (units of 60) as the symmetric bound in quantised units.
pub(crate) fn bound(m: u8, fap_quant: u32) -> i64 {
    let v = i64::from(m) * RANGE_DELTA;
    if fap_quant == 0 {
        v
    } else {
        v / i64::from(fap_quant)
    }
}

/// Symmetric bounds of the 7 viseme/expression fields: (intra max, inter max); intra
/// minimum is 0.
pub(crate) fn ve_bounds(k: usize, fap_quant: u32) -> (i64, i64) {
    let q = i64::from(fap_quant.max(1));
    let h = i64::from(fap_quant / 2);
    match k {
        0 | 1 => (14, 14),
        3 | 5 => (6, 6),
        _ => ((63 + h) / q, (63 + h) / q),
    }
}

/// The codec's quantiser: |v| <= step/2 -> 0, else (|v| + step/2) / step with the sign.
pub(crate) fn quant(v: i64, step: i64) -> i64 {
    if step == 0 {
        return v;
    }
    let a = v.abs();
    let level = if a <= step / 2 {
        0
    } else {
        (a + step / 2) / step
    };
    level * v.signum()
}

/// Inverse of [`quant`].
pub(crate) fn dequant(q: i64, step: i64) -> i64 {
    if step == 0 { q } else { q * step }
}
