//! A proptest strategy for any valid [`FapValues`]: a random mask, low-level values drawn
//! from a given strategy where the mask sets them, and FAP 1 and 2 with their fields in
//! range. Shared by the wire's property tests and the host crate's FAP file tests, each
//! including it with `#[path]`.

use fapstream_protocol::{Expression, FapMask, FapValues, Viseme};
use proptest::prelude::*;

/// Any valid frame, its low-level FAPs (3..=68) drawn from `value`.
pub fn fap_values(value: impl Strategy<Value = i32>) -> impl Strategy<Value = FapValues> {
    (
        any::<u128>(),
        proptest::collection::vec(value, 68),
        (0u8..=14, 0u8..=14, 0u8..=63, any::<bool>()),
        (
            0u8..=6,
            0u8..=63,
            0u8..=6,
            0u8..=63,
            any::<bool>(),
            any::<bool>(),
        ),
    )
        .prop_map(|(bits, vals, vis, ex)| {
            let mask = FapMask::from_bits(bits & FapMask::all().bits()).unwrap_or_default();
            let mut v = FapValues {
                mask,
                ..FapValues::default()
            };
            for fap in mask.iter().filter(|&f| f >= 3) {
                v.values[fap - 1] = vals[fap - 1];
            }
            if mask.contains(1) {
                v.viseme = Viseme {
                    select1: vis.0,
                    select2: vis.1,
                    blend: vis.2,
                    def: vis.3,
                };
            }
            if mask.contains(2) {
                v.expression = Expression {
                    select1: ex.0,
                    intensity1: ex.1,
                    select2: ex.2,
                    intensity2: ex.3,
                    init_face: ex.4,
                    def: ex.5,
                };
            }
            v
        })
}
