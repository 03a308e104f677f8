//! Identity parameters of the built-in people: face proportions (geometry) and the
//! person's way of moving (timing, intensity, asymmetry).

use crate::face::random::{seeded, uniform};

/// Face proportions of one built-in person, in mm.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Identity {
    /// Half the face width at the cheekbones.
    pub face_half_width: f64,
    /// Half the head depth (front to back).
    pub head_half_depth: f64,
    /// Half the jaw width at the jaw angles.
    pub jaw_half_width: f64,
    /// Half the distance between the pupils.
    pub eye_half_sep: f64,
    /// Half the eye opening width (corner to corner).
    pub eye_half_width: f64,
    /// Neutral eye opening height.
    pub eye_open: f64,
    /// Height of the brow middle above the pupils.
    pub brow_height: f64,
    /// How far the brow ridge stands out.
    pub brow_ridge: f64,
    /// Pupil level to the bottom of the nose (ENS0).
    pub nose_length: f64,
    /// How far the nose tip projects.
    pub nose_projection: f64,
    /// Half the width of the nose wings.
    pub nose_half_width: f64,
    /// Bottom of the nose to the mouth line.
    pub upper_lip_length: f64,
    /// Half the mouth width (corner to corner).
    pub mouth_half_width: f64,
    /// Lip fullness factor (1 = average).
    pub lip_thickness: f64,
    /// Mouth line to the bottom of the chin.
    pub chin_length: f64,
    /// Cheek fullness factor (1 = average).
    pub cheek_fullness: f64,
}

/// How a person moves: timing, intensity and left-right asymmetry of their expressions.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct MotionStyle {
    /// Start of the expression, as a fraction of the sequence.
    pub onset: f64,
    /// Time of the peak, as a fraction of the sequence.
    pub peak: f64,
    /// How long the peak is held, as a fraction of the sequence.
    pub hold: f64,
    /// End of the return to neutral, as a fraction of the sequence (< 1).
    pub offset: f64,
    /// Shape exponent of the rise (1 = smooth symmetric, > 1 = slow start, sharp end).
    pub attack: f64,
    /// Overall intensity multiplier.
    pub intensity: f64,
    /// Left-right asymmetry: the face's left side is scaled by 1 + a, the right by 1 - a.
    pub asymmetry: f64,
    /// Delay of the mouth region behind the brows, as a fraction of the sequence
    /// (negative: the mouth leads).
    pub mouth_lag: f64,
    /// Delay of the eyelids behind the brows.
    pub lid_lag: f64,
    /// Phase of the person's (optional) head motion, in radians.
    pub head_phase: f64,
}

/// The eight hand-set people: (face, jaw, eye sep, nose len, nose proj, nose w, upper lip,
/// mouth, lip, chin, brow height, cheek).
const PRESETS: [[f64; 12]; 8] = [
    [
        70.0, 56.0, 31.5, 50.0, 20.0, 17.0, 20.0, 23.5, 1.00, 45.0, 16.0, 1.00,
    ],
    [
        74.0, 62.0, 33.0, 54.0, 23.0, 19.0, 22.0, 25.5, 0.85, 50.0, 15.0, 0.80,
    ],
    [
        66.0, 50.0, 30.0, 46.0, 17.0, 15.5, 18.0, 22.0, 1.25, 41.0, 18.0, 1.20,
    ],
    [
        72.0, 60.0, 32.5, 52.0, 25.0, 16.0, 21.0, 24.5, 0.90, 48.0, 14.0, 0.90,
    ],
    [
        68.0, 52.0, 30.5, 48.0, 19.0, 18.5, 17.0, 22.5, 1.15, 43.0, 17.5, 1.10,
    ],
    [
        76.0, 64.0, 34.0, 56.0, 21.0, 20.0, 23.0, 26.5, 1.05, 52.0, 16.5, 1.15,
    ],
    [
        65.0, 49.0, 29.5, 47.0, 18.0, 15.0, 19.5, 21.0, 0.95, 42.0, 19.0, 0.85,
    ],
    [
        71.0, 58.0, 32.0, 51.0, 22.0, 17.5, 20.5, 24.0, 1.10, 46.0, 15.5, 1.05,
    ],
];

/// The typical value of each [`PRESETS`] column (about their mean).
const TYPICAL: [f64; 12] = [
    70.0, 56.0, 31.5, 50.5, 20.5, 17.3, 20.0, 23.7, 1.03, 46.0, 16.5, 1.0,
];

/// How much further from [`TYPICAL`] than the table a person's proportions are, per column
/// (the nose's wings and the mouth's width less, or they leave the face's proportions).
const SPREAD: [f64; 12] = [1.8, 1.8, 1.5, 1.6, 1.6, 1.0, 1.2, 1.15, 1.8, 1.8, 1.6, 1.8];

impl Identity {
    /// The proportions of built-in person `person`: eight hand-set faces, then faces drawn
    /// deterministically from the person index.
    pub(crate) fn of(person: usize) -> Identity {
        let p = if person < PRESETS.len() {
            PRESETS[person]
        } else {
            let mut r = seeded(0xFACE_0000 + person as u64, 1);
            let lo = [
                64.0, 48.0, 29.0, 45.0, 16.0, 15.0, 17.0, 20.5, 0.8, 40.0, 14.0, 0.8,
            ];
            let hi = [
                77.0, 65.0, 34.5, 57.0, 25.0, 20.0, 23.5, 27.0, 1.3, 53.0, 19.0, 1.2,
            ];
            let mut v = [0.0; 12];
            for i in 0..12 {
                v[i] = uniform(&mut r, lo[i], hi[i]);
            }
            v
        };
        // People differ as faces do, clearly enough that the mean face and a caricature
        // (Fig. 1) are told apart at a glance.
        let p: [f64; 12] = std::array::from_fn(|i| TYPICAL[i] + SPREAD[i] * (p[i] - TYPICAL[i]));
        Identity {
            face_half_width: p[0],
            head_half_depth: 92.0 + (p[0] - 70.0) * 0.6,
            jaw_half_width: p[1],
            eye_half_sep: p[2],
            eye_half_width: 14.0 + (p[2] - 31.5) * 0.3,
            eye_open: 10.0 + (p[11] - 1.0) * -2.0,
            brow_height: p[10],
            brow_ridge: 5.0 + (p[0] - 70.0) * 0.2,
            nose_length: p[3],
            nose_projection: p[4],
            nose_half_width: p[5],
            upper_lip_length: p[6],
            mouth_half_width: p[7],
            lip_thickness: p[8],
            chin_length: p[9],
            cheek_fullness: p[11],
        }
    }
}

impl MotionStyle {
    /// The movement style of built-in person `person` (deterministic per person).
    pub(crate) fn of(person: usize) -> MotionStyle {
        let mut r = seeded(0x5EED_0000 + person as u64, 2);
        let onset = uniform(&mut r, 0.03, 0.12);
        let peak = uniform(&mut r, 0.38, 0.55);
        MotionStyle {
            onset,
            peak,
            hold: uniform(&mut r, 0.0, 0.12),
            offset: uniform(&mut r, 0.86, 0.96),
            attack: uniform(&mut r, 0.8, 1.8),
            intensity: uniform(&mut r, 0.8, 1.15),
            asymmetry: uniform(&mut r, -0.18, 0.18),
            mouth_lag: uniform(&mut r, -0.06, 0.1),
            lid_lag: uniform(&mut r, -0.04, 0.06),
            head_phase: uniform(&mut r, 0.0, std::f64::consts::TAU),
        }
    }
}
