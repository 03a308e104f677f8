//! The value of one MPEG-4 FAP frame: which FAPs are set and to what.
//!
//! FAPs are numbered 1..=68 as in MPEG-4. FAP 1 (viseme) and FAP 2 (expression) are
//! structured values ([`Viseme`], [`Expression`]); FAPs 3..=68 are signed integers in their
//! FAPU (or 1e-5 rad for the angular ones).

/// Number of FAPs defined by MPEG-4 (1..=68).
pub const FAP_COUNT: usize = 68;

/// A 68-bit set of FAP numbers. Bit `n - 1` stands for FAP `n`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FapMask(u128);

impl FapMask {
    /// Bits above FAP 68 that must always be clear.
    const VALID: u128 = (1u128 << FAP_COUNT) - 1;

    /// The empty mask.
    pub const fn empty() -> Self {
        FapMask(0)
    }

    /// Every FAP 1..=68.
    pub const fn all() -> Self {
        FapMask(Self::VALID)
    }

    /// The low-level FAPs 3..=68.
    pub const fn low_level() -> Self {
        FapMask(Self::VALID & !0b11)
    }

    /// A mask from raw bits; `None` if a bit above FAP 68 is set.
    pub const fn from_bits(bits: u128) -> Option<Self> {
        if bits & !Self::VALID != 0 {
            None
        } else {
            Some(FapMask(bits))
        }
    }

    /// The raw bits (bit `n - 1` = FAP `n`).
    pub const fn bits(self) -> u128 {
        self.0
    }

    /// Whether FAP `fap` (1..=68) is in the mask; false for numbers out of range.
    pub const fn contains(self, fap: usize) -> bool {
        fap >= 1 && fap <= FAP_COUNT && self.0 & (1u128 << (fap - 1)) != 0
    }

    /// Adds or removes FAP `fap` (1..=68); numbers out of range are ignored.
    pub fn set(&mut self, fap: usize, on: bool) {
        if (1..=FAP_COUNT).contains(&fap) {
            let bit = 1u128 << (fap - 1);
            if on {
                self.0 |= bit;
            } else {
                self.0 &= !bit;
            }
        }
    }

    /// How many FAPs are in the mask.
    pub const fn count(self) -> u32 {
        self.0.count_ones()
    }

    /// The FAP numbers in the mask, ascending.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (1..=FAP_COUNT).filter(move |&n| self.contains(n))
    }
}

/// FAP 1: a blend of two visemes (ids 0..=14, blend 0..=63: 63 = pure `select1`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Viseme {
    /// First viseme id, 0..=14 (0 = none).
    pub select1: u8,
    /// Second viseme id, 0..=14.
    pub select2: u8,
    /// 0..=63: 63 = pure `select1`, 0 = pure `select2`.
    pub blend: u8,
    /// The "define" bit (write false unless a player needs it).
    pub def: bool,
}

/// FAP 2: a blend of two of the six basic expressions (ids 0..=6: neutral, joy, sadness,
/// anger, fear, disgust, surprise), each with an intensity 0..=63.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Expression {
    /// First expression id, 0..=6.
    pub select1: u8,
    /// Its intensity, 0..=63.
    pub intensity1: u8,
    /// Second expression id, 0..=6.
    pub select2: u8,
    /// Its intensity, 0..=63.
    pub intensity2: u8,
    /// The `init_face` bit.
    pub init_face: bool,
    /// The "define" bit.
    pub def: bool,
}

/// One frame of FAPs: the mask, FAP 1 and 2, and the low-level values.
///
/// `values[n - 1]` holds FAP `n` for n in 3..=68; `values[0]` and `values[1]` are unused
/// (always 0): FAP 1 and 2 live in [`FapValues::viseme`] and [`FapValues::expression`].
/// A value whose FAP is not in the mask means nothing and should be 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FapValues {
    /// Which FAPs this frame sets.
    pub mask: FapMask,
    /// FAP 1, meaningful when `mask.contains(1)`.
    pub viseme: Viseme,
    /// FAP 2, meaningful when `mask.contains(2)`.
    pub expression: Expression,
    /// Low-level FAP values in FAPU, indexed by FAP number - 1.
    pub values: [i32; FAP_COUNT],
}

impl Default for FapValues {
    fn default() -> Self {
        FapValues {
            mask: FapMask::empty(),
            viseme: Viseme::default(),
            expression: Expression::default(),
            values: [0; FAP_COUNT],
        }
    }
}

impl FapValues {
    /// The value of low-level FAP `fap` (3..=68) if it is in the mask.
    pub fn get(&self, fap: usize) -> Option<i32> {
        if (3..=FAP_COUNT).contains(&fap) && self.mask.contains(fap) {
            Some(self.values[fap - 1])
        } else {
            None
        }
    }

    /// Sets low-level FAP `fap` (3..=68) and adds it to the mask; other numbers are ignored.
    pub fn set(&mut self, fap: usize, value: i32) {
        if (3..=FAP_COUNT).contains(&fap) {
            self.values[fap - 1] = value;
            self.mask.set(fap, true);
        }
    }

    /// Takes over the FAPs `frame` carries (its mask: FAP 1, FAP 2 and the low-level values)
    /// and keeps every other one at its last value, as a receiver holds a frame without
    /// `KEY_FRAME` (`PROTOCOL.md` §5.3); the mask becomes the union of both.
    pub fn hold(&mut self, frame: &FapValues) {
        for n in frame.mask.iter() {
            match n {
                1 => self.viseme = frame.viseme,
                2 => self.expression = frame.expression,
                _ => {
                    if let (Some(to), Some(from)) =
                        (self.values.get_mut(n - 1), frame.values.get(n - 1))
                    {
                        *to = *from;
                    }
                }
            }
            self.mask.set(n, true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_takes_the_frames_faps_and_keeps_the_rest() {
        let mut state = FapValues::default();
        state.set(3, 10);
        state.set(4, 20);
        let mut frame = FapValues::default();
        frame.set(4, -5);
        frame.set(68, 7);
        state.hold(&frame);
        assert_eq!(
            (state.get(3), state.get(4), state.get(68)),
            (Some(10), Some(-5), Some(7))
        );
        assert_eq!(state.mask.count(), 3);
    }

    #[test]
    fn mask_bounds() {
        assert_eq!(FapMask::all().count(), 68);
        assert_eq!(FapMask::low_level().count(), 66);
        assert!(FapMask::from_bits(1 << 68).is_none());
        assert!(!FapMask::all().contains(0));
        assert!(!FapMask::all().contains(69));
        let mut v = FapValues::default();
        v.set(3, 120);
        v.set(1, 5);
        assert_eq!(v.get(3), Some(120));
        assert_eq!(v.mask.count(), 1);
    }
}
