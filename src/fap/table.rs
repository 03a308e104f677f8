//! The 68 MPEG-4 FAPs as data: unit, direction of positive motion, group, feature point,
//! the FBA codec's quantiser step and default ranges, and the left/right twin.
//!
//! Axes follow MPEG-4: +x towards the face's own left, +y up, +z forward (out of the face).
//! For translations, a positive value moves the feature point towards `sign` × `axis`. For
//! rotations (the AU FAPs), `axis` is the rotation axis and a positive value is a rotation by
//! `sign` × value × 1e-5 rad, right-handed about `+axis`: with the gaze along +z, a positive
//! rotation about +x turns it down, about +y turns it to the face's left, and about +z tilts the
//! top of the head to the face's right. Facts: `../shared/reference/mpeg4-fap.md` §2.

use crate::face::FeaturePoint;

/// The FAP unit a FAP's value counts in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FapuKind {
    /// Iris diameter (upper to lower eyelid distance) / 1024.
    Irisd,
    /// Eye separation (pupil to pupil) / 1024.
    Es,
    /// Eye-nose separation / 1024.
    Ens,
    /// Mouth-nose separation / 1024.
    Mns,
    /// Mouth width / 1024.
    Mw,
    /// Angle unit, 1e-5 rad.
    Au,
    /// FAPs 1 and 2: structured fields (viseme/expression ids, blend, intensities), no length
    /// or angle unit.
    HighLevel,
}

impl FapuKind {
    /// The upper-case name used in the MPEG-4 tables (`MNS`, `AU`, ...).
    pub fn name(self) -> &'static str {
        match self {
            FapuKind::Irisd => "IRISD",
            FapuKind::Es => "ES",
            FapuKind::Ens => "ENS",
            FapuKind::Mns => "MNS",
            FapuKind::Mw => "MW",
            FapuKind::Au => "AU",
            FapuKind::HighLevel => "-",
        }
    }

    /// The unit named by [`FapuKind::name`] (`"MNS"`, `"AU"`, ...); None for any other name.
    pub fn from_name(name: &str) -> Option<FapuKind> {
        FapuKind::UNITS.into_iter().find(|k| k.name() == name)
    }

    /// The units that have a name of their own (every kind but [`FapuKind::HighLevel`]).
    pub const UNITS: [FapuKind; 6] = [
        FapuKind::Irisd,
        FapuKind::Es,
        FapuKind::Ens,
        FapuKind::Mns,
        FapuKind::Mw,
        FapuKind::Au,
    ];
}

/// A coordinate axis (for rotations: the rotation axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Towards the face's own left.
    X,
    /// Up.
    Y,
    /// Forward, out of the face.
    Z,
}

impl Axis {
    /// 0, 1 or 2: the coordinate index.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// How a FAP moves its feature point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MotionKind {
    /// Displacement along the axis (FAPU are lengths). FAPs 29/30 (pupil dilation) are listed
    /// as translations along x: they change the pupil radius, not the position of 3.5/3.6.
    Translation,
    /// Rotation about the axis (AU FAPs: eyeballs 23-26, tongue roll 47, head 48-50).
    Rotation,
}

/// One row of the FAP table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FapInfo {
    /// FAP number, 1..=68.
    pub number: u8,
    /// Name as in the MPEG-4 table (`open_jaw`).
    pub name: &'static str,
    /// What moves, in a few words.
    pub description: &'static str,
    /// The unit of the value.
    pub unit: FapuKind,
    /// Whether negative values are meaningful (false: unidirectional, 0 = neutral limit).
    pub bidirectional: bool,
    /// Axis of motion (rotation axis for rotations). Unused for FAPs 1 and 2.
    pub axis: Axis,
    /// +1 or -1: a positive value moves towards +axis or -axis (rotations: right-handed sense).
    pub sign: f64,
    /// Translation or rotation.
    pub motion: MotionKind,
    /// FAP group 1..=10 (1 = viseme/expression, 2 = jaw/inner lips, ... 10 = ears).
    pub group: u8,
    /// The feature point the FAP moves (`None` for FAPs 1 and 2). FAP 47 (tongue roll) moves
    /// both tongue borders 6.3 and 6.4; the table names 6.3.
    pub feature_point: Option<FeaturePoint>,
    /// Quantiser step of the FBA codec (value units per quantised step at `fap_quant` = 1).
    pub quant_step: u16,
    /// Default intra-frame coding range, in quantised units (symmetric: ±).
    pub i_range: u16,
    /// Default inter-frame (difference) coding range, in quantised units (±).
    pub p_range: u16,
    /// The mirror FAP on the other side of the face, if any.
    pub twin: Option<u8>,
}

impl FapInfo {
    /// Whether this is FAP 1 (viseme) or FAP 2 (expression).
    pub fn is_high_level(&self) -> bool {
        self.number <= 2
    }

    /// The unit vector (x, y, z) of positive motion (rotations: of the rotation axis).
    pub fn direction(&self) -> [f64; 3] {
        let mut d = [0.0; 3];
        d[self.axis.index()] = self.sign;
        d
    }
}

use Axis::{X, Y, Z};
use FapuKind::{Au, Ens, Es, HighLevel, Irisd, Mns, Mw};
use MotionKind::{Rotation as R, Translation as T};

const fn p(group: u8, index: u8) -> Option<FeaturePoint> {
    Some(FeaturePoint::new(group, index))
}

const fn twin(n: u8) -> Option<u8> {
    if n == 0 { None } else { Some(n) }
}

/// Builds one row; arguments in table-column order, `twin_of` 0 = none.
#[allow(clippy::too_many_arguments)]
const fn row(
    number: u8,
    name: &'static str,
    description: &'static str,
    unit: FapuKind,
    bidirectional: bool,
    (axis, sign, motion): (Axis, f64, MotionKind),
    group: u8,
    feature_point: Option<FeaturePoint>,
    (quant_step, i_range, p_range): (u16, u16, u16),
    twin_of: u8,
) -> FapInfo {
    FapInfo {
        number,
        name,
        description,
        unit,
        bidirectional,
        axis,
        sign,
        motion,
        group,
        feature_point,
        quant_step,
        i_range,
        p_range,
        twin: twin(twin_of),
    }
}

const B: bool = true;
const U: bool = false;
const UP: (Axis, f64, MotionKind) = (Y, 1.0, T);
const DOWN: (Axis, f64, MotionKind) = (Y, -1.0, T);
const LEFT: (Axis, f64, MotionKind) = (X, 1.0, T);
const RIGHT: (Axis, f64, MotionKind) = (X, -1.0, T);
const FWD: (Axis, f64, MotionKind) = (Z, 1.0, T);
const NONE: (Axis, f64, MotionKind) = (X, 1.0, T);
const YAW: (Axis, f64, MotionKind) = (Y, 1.0, R);
const PITCH: (Axis, f64, MotionKind) = (X, 1.0, R);
const ROLL: (Axis, f64, MotionKind) = (Z, 1.0, R);

/// The 68 FAPs; index = FAP number - 1.
#[rustfmt::skip]
pub static FAPS: [FapInfo; 68] = [
    row(1, "viseme", "mouth shape from a blend of two visemes", HighLevel, U, NONE, 1, None, (1, 0, 0), 0),
    row(2, "expression", "whole-face blend of two expressions", HighLevel, U, NONE, 1, None, (1, 0, 0), 0),
    row(3, "open_jaw", "jaw drop", Mns, U, DOWN, 2, p(2, 1), (4, 1080, 360), 0),
    row(4, "lower_t_midlip", "inner upper-lip middle, vertical", Mns, B, DOWN, 2, p(2, 2), (2, 600, 180), 0),
    row(5, "raise_b_midlip", "inner lower-lip middle, vertical", Mns, B, UP, 2, p(2, 3), (2, 1860, 600), 0),
    row(6, "stretch_l_cornerlip", "inner left lip corner, horizontal", Mw, B, LEFT, 2, p(2, 4), (2, 600, 180), 7),
    row(7, "stretch_r_cornerlip", "inner right lip corner, horizontal", Mw, B, RIGHT, 2, p(2, 5), (2, 600, 180), 6),
    row(8, "lower_t_lip_lm", "inner upper lip, left half-way point, vertical", Mns, B, DOWN, 2, p(2, 6), (2, 600, 180), 9),
    row(9, "lower_t_lip_rm", "inner upper lip, right half-way point, vertical", Mns, B, DOWN, 2, p(2, 7), (2, 600, 180), 8),
    row(10, "raise_b_lip_lm", "inner lower lip, left half-way point, vertical", Mns, B, UP, 2, p(2, 8), (2, 1860, 600), 11),
    row(11, "raise_b_lip_rm", "inner lower lip, right half-way point, vertical", Mns, B, UP, 2, p(2, 9), (2, 1860, 600), 10),
    row(12, "raise_l_cornerlip", "inner left lip corner, vertical", Mns, B, UP, 2, p(2, 4), (2, 600, 180), 13),
    row(13, "raise_r_cornerlip", "inner right lip corner, vertical", Mns, B, UP, 2, p(2, 5), (2, 600, 180), 12),
    row(14, "thrust_jaw", "jaw forward", Mns, U, FWD, 2, p(2, 1), (1, 600, 180), 0),
    row(15, "shift_jaw", "jaw sideways", Mw, B, RIGHT, 2, p(2, 1), (1, 1080, 360), 0),
    row(16, "push_b_lip", "lower-lip middle, forward", Mns, B, FWD, 2, p(2, 3), (1, 1080, 360), 0),
    row(17, "push_t_lip", "upper-lip middle, forward", Mns, B, FWD, 2, p(2, 2), (1, 1080, 360), 0),
    row(18, "depress_chin", "chin pushed up and compressed", Mns, B, UP, 2, p(2, 10), (1, 420, 180), 0),
    row(19, "close_t_l_eyelid", "upper left eyelid, vertical", Irisd, B, DOWN, 3, p(3, 1), (1, 1080, 600), 20),
    row(20, "close_t_r_eyelid", "upper right eyelid, vertical", Irisd, B, DOWN, 3, p(3, 2), (1, 1080, 600), 19),
    row(21, "close_b_l_eyelid", "lower left eyelid, vertical", Irisd, B, UP, 3, p(3, 3), (1, 600, 240), 22),
    row(22, "close_b_r_eyelid", "lower right eyelid, vertical", Irisd, B, UP, 3, p(3, 4), (1, 600, 240), 21),
    row(23, "yaw_l_eyeball", "left eyeball, horizontal rotation", Au, B, YAW, 3, p(3, 5), (128, 1200, 420), 24),
    row(24, "yaw_r_eyeball", "right eyeball, horizontal rotation", Au, B, YAW, 3, p(3, 6), (128, 1200, 420), 23),
    row(25, "pitch_l_eyeball", "left eyeball, vertical rotation", Au, B, PITCH, 3, p(3, 5), (128, 900, 300), 26),
    row(26, "pitch_r_eyeball", "right eyeball, vertical rotation", Au, B, PITCH, 3, p(3, 6), (128, 900, 300), 25),
    row(27, "thrust_l_eyeball", "left eyeball, depth", Es, B, FWD, 3, p(3, 5), (1, 600, 180), 28),
    row(28, "thrust_r_eyeball", "right eyeball, depth", Es, B, FWD, 3, p(3, 6), (1, 600, 180), 27),
    row(29, "dilate_l_pupil", "left pupil size", Irisd, B, LEFT, 3, p(3, 5), (1, 420, 120), 30),
    row(30, "dilate_r_pupil", "right pupil size", Irisd, B, LEFT, 3, p(3, 6), (1, 420, 120), 29),
    row(31, "raise_l_i_eyebrow", "left eyebrow inner end, vertical", Ens, B, UP, 4, p(4, 1), (2, 900, 360), 32),
    row(32, "raise_r_i_eyebrow", "right eyebrow inner end, vertical", Ens, B, UP, 4, p(4, 2), (2, 900, 360), 31),
    row(33, "raise_l_m_eyebrow", "left eyebrow middle, vertical", Ens, B, UP, 4, p(4, 3), (2, 900, 360), 34),
    row(34, "raise_r_m_eyebrow", "right eyebrow middle, vertical", Ens, B, UP, 4, p(4, 4), (2, 900, 360), 33),
    row(35, "raise_l_o_eyebrow", "left eyebrow outer end, vertical", Ens, B, UP, 4, p(4, 5), (2, 900, 360), 36),
    row(36, "raise_r_o_eyebrow", "right eyebrow outer end, vertical", Ens, B, UP, 4, p(4, 6), (2, 900, 360), 35),
    row(37, "squeeze_l_eyebrow", "left eyebrow, horizontal", Es, B, RIGHT, 4, p(4, 1), (1, 900, 300), 38),
    row(38, "squeeze_r_eyebrow", "right eyebrow, horizontal", Es, B, LEFT, 4, p(4, 2), (1, 900, 300), 37),
    row(39, "puff_l_cheek", "left cheek, horizontal", Es, B, LEFT, 5, p(5, 1), (2, 900, 300), 40),
    row(40, "puff_r_cheek", "right cheek, horizontal", Es, B, RIGHT, 5, p(5, 2), (2, 900, 300), 39),
    row(41, "lift_l_cheek", "left cheek, vertical", Ens, U, UP, 5, p(5, 3), (2, 600, 180), 42),
    row(42, "lift_r_cheek", "right cheek, vertical", Ens, U, UP, 5, p(5, 4), (2, 600, 180), 41),
    row(43, "shift_tongue_tip", "tongue tip sideways", Mw, B, RIGHT, 6, p(6, 1), (1, 1080, 420), 0),
    row(44, "raise_tongue_tip", "tongue tip vertical", Mns, B, UP, 6, p(6, 1), (1, 1080, 420), 0),
    row(45, "thrust_tongue_tip", "tongue tip forward", Mw, B, FWD, 6, p(6, 1), (1, 1080, 420), 0),
    row(46, "raise_tongue", "tongue body vertical", Mns, B, UP, 6, p(6, 2), (1, 1080, 420), 0),
    row(47, "tongue_roll", "tongue sides curled up", Au, U, ROLL, 6, p(6, 3), (512, 1080, 420), 0),
    row(48, "head_pitch", "head nod, down", Au, B, PITCH, 7, p(7, 1), (170, 1860, 600), 0),
    row(49, "head_yaw", "head turn, to the left", Au, B, YAW, 7, p(7, 1), (170, 1860, 600), 0),
    row(50, "head_roll", "head tilt, to the right", Au, B, ROLL, 7, p(7, 1), (170, 1860, 600), 0),
    row(51, "lower_t_midlip_o", "outer upper-lip middle, vertical", Mns, B, DOWN, 8, p(8, 1), (2, 600, 180), 0),
    row(52, "raise_b_midlip_o", "outer lower-lip middle, vertical", Mns, B, UP, 8, p(8, 2), (2, 1860, 600), 0),
    row(53, "stretch_l_cornerlip_o", "outer left lip corner, horizontal", Mw, B, LEFT, 8, p(8, 3), (2, 600, 180), 54),
    row(54, "stretch_r_cornerlip_o", "outer right lip corner, horizontal", Mw, B, RIGHT, 8, p(8, 4), (2, 600, 180), 53),
    row(55, "lower_t_lip_lm_o", "outer upper lip, left half-way point, vertical", Mns, B, DOWN, 8, p(8, 5), (2, 600, 180), 56),
    row(56, "lower_t_lip_rm_o", "outer upper lip, right half-way point, vertical", Mns, B, DOWN, 8, p(8, 6), (2, 600, 180), 55),
    row(57, "raise_b_lip_lm_o", "outer lower lip, left half-way point, vertical", Mns, B, UP, 8, p(8, 7), (2, 1860, 600), 58),
    row(58, "raise_b_lip_rm_o", "outer lower lip, right half-way point, vertical", Mns, B, UP, 8, p(8, 8), (2, 1860, 600), 57),
    row(59, "raise_l_cornerlip_o", "outer left lip corner, vertical", Mns, B, UP, 8, p(8, 3), (2, 600, 180), 60),
    row(60, "raise_r_cornerlip_o", "outer right lip corner, vertical", Mns, B, UP, 8, p(8, 4), (2, 600, 180), 59),
    row(61, "stretch_l_nose", "left side of the nose, horizontal", Ens, B, LEFT, 9, p(9, 1), (1, 540, 120), 62),
    row(62, "stretch_r_nose", "right side of the nose, horizontal", Ens, B, RIGHT, 9, p(9, 2), (1, 540, 120), 61),
    row(63, "raise_nose", "nose tip, vertical", Ens, B, UP, 9, p(9, 3), (1, 680, 180), 0),
    row(64, "bend_nose", "nose tip, sideways", Ens, B, RIGHT, 9, p(9, 3), (1, 900, 180), 0),
    row(65, "raise_l_ear", "left ear, vertical", Ens, B, UP, 10, p(10, 1), (1, 900, 240), 66),
    row(66, "raise_r_ear", "right ear, vertical", Ens, B, UP, 10, p(10, 2), (1, 900, 240), 65),
    row(67, "pull_l_ear", "left ear, horizontal", Ens, B, LEFT, 10, p(10, 3), (1, 900, 300), 68),
    row(68, "pull_r_ear", "right ear, horizontal", Ens, B, RIGHT, 10, p(10, 4), (1, 900, 300), 67),
];

/// Other spellings found in real implementations (BIFS node fields, the visage codec).
const ALIASES: [(&str, u8); 7] = [
    ("stretch_l_corner", 6),
    ("stretch_r_corner", 7),
    ("lower_b_lip_lm", 10),
    ("lower_b_lip_rm", 11),
    ("thrust_r_eyebal", 28),
    ("stretch_l_cornerlip_outer", 53),
    ("stretch_r_cornerlip_outer", 54),
];

/// The FAP numbered `number` (1..=68).
pub fn fap(number: usize) -> Option<&'static FapInfo> {
    number.checked_sub(1).and_then(|i| FAPS.get(i))
}

/// The number of the FAP named `name` (as [`by_name`]): the resolver head profiles take
/// (`head::Profile::load`).
pub fn number_by_name(name: &str) -> Option<u8> {
    by_name(name).map(|f| f.number)
}

/// The FAP named `name` (the table's spelling, case-insensitive, or a known alias such as the
/// BIFS `stretch_l_corner` for FAP 6).
pub fn by_name(name: &str) -> Option<&'static FapInfo> {
    let name = name.trim();
    FAPS.iter()
        .find(|f| f.name.eq_ignore_ascii_case(name))
        .or_else(|| {
            ALIASES
                .iter()
                .find(|(a, _)| a.eq_ignore_ascii_case(name))
                .and_then(|(_, n)| fap(usize::from(*n)))
        })
}

/// The FAP numbers of group `group` (1..=10), ascending; empty for other groups.
pub fn group_members(group: u8) -> impl Iterator<Item = usize> {
    FAPS.iter()
        .filter(move |f| f.group == group)
        .map(|f| usize::from(f.number))
}

/// The FAP number ranges of the ten groups, as the FBA codec's group boundaries:
/// group `g` (1..=10) holds FAPs `GROUP_BOUNDS[g-1] + 1 ..= GROUP_BOUNDS[g]`.
pub const GROUP_BOUNDS: [usize; 11] = [0, 2, 18, 30, 38, 42, 47, 50, 60, 64, 68];
