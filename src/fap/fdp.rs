//! The MPEG-4 facial definition points (FDP feature points) of groups 2..=11, with short
//! descriptions. Left and right are the face's own. Facts: `../shared/reference/mpeg4-fap.md`
//! §5 (points marked there as unverified are recalled from the standard).

use crate::face::FeaturePoint;

/// One feature point and where it sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FdpPoint {
    /// The point `group.index`.
    pub point: FeaturePoint,
    /// Where it is on the face.
    pub description: &'static str,
}

const fn d(group: u8, index: u8, description: &'static str) -> FdpPoint {
    FdpPoint {
        point: FeaturePoint::new(group, index),
        description,
    }
}

/// Number of points in groups 2..=11 (index 0 = group 2).
pub const GROUP_SIZES: [usize; 10] = [14, 14, 6, 4, 4, 1, 10, 15, 10, 6];

/// All 84 feature points of groups 2..=11, in group/index order.
#[rustfmt::skip]
pub static FDP_POINTS: [FdpPoint; 84] = [
    d(2, 1, "bottom of the chin"),
    d(2, 2, "middle of the inner upper lip contour"),
    d(2, 3, "middle of the inner lower lip contour"),
    d(2, 4, "left corner of the inner lip contour"),
    d(2, 5, "right corner of the inner lip contour"),
    d(2, 6, "inner upper lip, halfway between the middle and the left corner"),
    d(2, 7, "inner upper lip, halfway between the middle and the right corner"),
    d(2, 8, "inner lower lip, halfway between the middle and the left corner"),
    d(2, 9, "inner lower lip, halfway between the middle and the right corner"),
    d(2, 10, "chin boss"),
    d(2, 11, "left corner of the chin"),
    d(2, 12, "right corner of the chin"),
    d(2, 13, "left corner of the jaw bone"),
    d(2, 14, "right corner of the jaw bone"),
    d(3, 1, "centre of the upper inner left eyelid"),
    d(3, 2, "centre of the upper inner right eyelid"),
    d(3, 3, "centre of the lower inner left eyelid"),
    d(3, 4, "centre of the lower inner right eyelid"),
    d(3, 5, "centre of the left pupil"),
    d(3, 6, "centre of the right pupil"),
    d(3, 7, "outer corner of the left eye"),
    d(3, 8, "inner corner of the right eye"),
    d(3, 9, "centre of the lower outer left eyelid"),
    d(3, 10, "centre of the lower outer right eyelid"),
    d(3, 11, "inner corner of the left eye"),
    d(3, 12, "outer corner of the right eye"),
    d(3, 13, "centre of the upper outer left eyelid"),
    d(3, 14, "centre of the upper outer right eyelid"),
    d(4, 1, "inner end of the left eyebrow"),
    d(4, 2, "inner end of the right eyebrow"),
    d(4, 3, "highest point of the left eyebrow"),
    d(4, 4, "highest point of the right eyebrow"),
    d(4, 5, "outer end of the left eyebrow"),
    d(4, 6, "outer end of the right eyebrow"),
    d(5, 1, "centre of the left cheek"),
    d(5, 2, "centre of the right cheek"),
    d(5, 3, "left cheekbone"),
    d(5, 4, "right cheekbone"),
    d(6, 1, "tip of the tongue"),
    d(6, 2, "centre of the tongue body"),
    d(6, 3, "left border of the tongue"),
    d(6, 4, "right border of the tongue"),
    d(7, 1, "top of the spine, the pivot of head rotation"),
    d(8, 1, "middle of the outer upper lip contour"),
    d(8, 2, "middle of the outer lower lip contour"),
    d(8, 3, "left corner of the outer lip contour"),
    d(8, 4, "right corner of the outer lip contour"),
    d(8, 5, "outer upper lip, halfway between the middle and the left corner"),
    d(8, 6, "outer upper lip, halfway between the middle and the right corner"),
    d(8, 7, "outer lower lip, halfway between the middle and the left corner"),
    d(8, 8, "outer lower lip, halfway between the middle and the right corner"),
    d(8, 9, "right high point of the Cupid's bow"),
    d(8, 10, "left high point of the Cupid's bow"),
    d(9, 1, "left nostril border"),
    d(9, 2, "right nostril border"),
    d(9, 3, "tip of the nose"),
    d(9, 4, "bottom right edge of the nose"),
    d(9, 5, "bottom left edge of the nose"),
    d(9, 6, "upper edge of the nose bone, right"),
    d(9, 7, "upper edge of the nose bone, left"),
    d(9, 8, "top of the upper teeth"),
    d(9, 9, "bottom of the lower teeth"),
    d(9, 10, "bottom of the upper teeth"),
    d(9, 11, "top of the lower teeth"),
    d(9, 12, "middle of the lower edge of the nose bone"),
    d(9, 13, "lower edge of the nose bone, left"),
    d(9, 14, "lower edge of the nose bone, right"),
    d(9, 15, "bottom middle of the nose"),
    d(10, 1, "top of the left ear"),
    d(10, 2, "top of the right ear"),
    d(10, 3, "back of the left ear"),
    d(10, 4, "back of the right ear"),
    d(10, 5, "bottom of the left ear lobe"),
    d(10, 6, "bottom of the right ear lobe"),
    d(10, 7, "lower contact point of the left lobe with the face"),
    d(10, 8, "lower contact point of the right lobe with the face"),
    d(10, 9, "upper contact point of the left ear with the face"),
    d(10, 10, "upper contact point of the right ear with the face"),
    d(11, 1, "middle of the hairline"),
    d(11, 2, "right end of the hairline"),
    d(11, 3, "left end of the hairline"),
    d(11, 4, "top of the skull"),
    d(11, 5, "hair thickness above the top of the skull"),
    d(11, 6, "back of the skull"),
];

/// The description of `point`, if it is one of the 84 defined points.
pub fn describe(point: FeaturePoint) -> Option<&'static str> {
    FDP_POINTS
        .iter()
        .find(|p| p.point == point)
        .map(|p| p.description)
}

/// Whether `point` is one of the defined points of groups 2..=11.
pub fn is_defined(point: FeaturePoint) -> bool {
    describe(point).is_some()
}
