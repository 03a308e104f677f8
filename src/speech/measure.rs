//! The viseme table measured on the built-in face: each viseme is a static pose of the
//! built-in face's muscle rig ([`VISEME_POSES`]: jaw, lip press, chin raise, corner
//! narrowing and stretching, upper lip raise), and its FAPs are what the FAP layer's
//! extraction ([`FapExtractor`]) measures on that pose against the neutral face. The
//! built-in face has no tongue, so the tongue tip (FAPs 44, 45) keeps the values of
//! [`MouthTable::default`].
//!
//! | id | viseme | pose (action × gain) |
//! |---|---|---|
//! | 0 | none | neutral |
//! | 1 | PP | jaw 0.08, lip_press 1, chin_raise 0.4 |
//! | 2 | FF | jaw 0.2, chin_raise 0.8, upper_lip_raise 0.3 |
//! | 3 | TH | jaw 0.3 |
//! | 4 | DD | jaw 0.3, corner_stretch 0.1 |
//! | 5 | kk | jaw 0.45 |
//! | 6 | CH | jaw 0.3, corner_narrow 0.8 |
//! | 7 | SS | jaw 0.18, corner_stretch 0.3 |
//! | 8 | nn | jaw 0.35 |
//! | 9 | RR | jaw 0.3, corner_narrow 0.6 |
//! | 10 | AA | jaw 1, corner_stretch 0.1 |
//! | 11 | E | jaw 0.6, corner_stretch 0.4 |
//! | 12 | ih | jaw 0.4, corner_stretch 0.6 |
//! | 13 | oh | jaw 0.75, corner_narrow 0.7 |
//! | 14 | ou | jaw 0.35, corner_narrow 1 |

use crate::face::builtin;
use crate::fap::{ExtractError, ExtractOptions, FapExtractor, FapValues};

use super::mouth::{MouthShape, MouthTable};

/// Each viseme's pose of the built-in face's rig (see the module's table).
pub const VISEME_POSES: [&[(&str, f64)]; 15] = [
    &[],
    &[("jaw", 0.08), ("lip_press", 1.0), ("chin_raise", 0.4)],
    &[("jaw", 0.2), ("chin_raise", 0.8), ("upper_lip_raise", 0.3)],
    &[("jaw", 0.3)],
    &[("jaw", 0.3), ("corner_stretch", 0.1)],
    &[("jaw", 0.45)],
    &[("jaw", 0.3), ("corner_narrow", 0.8)],
    &[("jaw", 0.18), ("corner_stretch", 0.3)],
    &[("jaw", 0.35)],
    &[("jaw", 0.3), ("corner_narrow", 0.6)],
    &[("jaw", 1.0), ("corner_stretch", 0.1)],
    &[("jaw", 0.6), ("corner_stretch", 0.4)],
    &[("jaw", 0.4), ("corner_stretch", 0.6)],
    &[("jaw", 0.75), ("corner_narrow", 0.7)],
    &[("jaw", 0.35), ("corner_narrow", 1.0)],
];

/// Why the built-in face's viseme table could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// A pose names an action the rig lacks.
    #[error("viseme pose: {0}")]
    Pose(#[from] builtin::BuiltinError),
    /// The FAP layer could not measure the pose.
    #[error("extracting a viseme's FAPs: {0}")]
    Extract(#[from] ExtractError),
}

/// The mouth shape of the FAPs `v` (jaw 3, inner lips 4/5, corners 6/7, protrusion 16/17).
pub fn shape_of(v: &FapValues) -> MouthShape {
    let f = |n: usize| f64::from(v.values[n - 1]);
    MouthShape {
        jaw: f(3),
        upper: f(4),
        lower: f(5),
        stretch: 0.5 * (f(6) + f(7)),
        push: 0.5 * (f(16) + f(17)),
        tongue_raise: 0.0,
        tongue_thrust: 0.0,
    }
}

/// Measures the table on built-in person `person` (see the module documentation).
pub fn builtin_table(person: usize) -> Result<MouthTable, MeasureError> {
    let neutral = builtin::neutral(person).to_flat();
    let features = builtin::features();
    let ex = FapExtractor::new(&neutral, &features, ExtractOptions::default())?;
    let tongue = MouthTable::default();
    let mut table = MouthTable::default();
    for (id, actions) in VISEME_POSES.iter().enumerate() {
        let mesh = builtin::pose(person, actions)?;
        let v = ex.extract(&mesh.to_flat())?;
        let mut s = shape_of(&v);
        s.tongue_raise = tongue.shapes[id].tongue_raise;
        s.tongue_thrust = tongue.shapes[id].tongue_thrust;
        table.shapes[id] = s;
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measured_shapes_order_as_speech_does() {
        let t = builtin_table(0).unwrap();
        let s = &t.shapes;
        assert_eq!(s[0].jaw, 0.0);
        // The open vowel opens the jaw widest; rounded visemes narrow the corners.
        for (i, v) in s.iter().enumerate() {
            assert!(s[10].jaw >= v.jaw, "viseme {i} opens wider than AA: {s:?}");
        }
        assert!(s[10].jaw > 150.0, "{:?}", s[10]);
        assert!(s[14].stretch < 0.0 && s[12].stretch > 0.0, "{s:?}");
        assert!(s[1].aperture() < s[10].aperture());
    }
}
