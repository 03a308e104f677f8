//! The masked-FAP policy: what an output writes for a FAP a frame does not send, chosen
//! explicitly per output instead of left to each player's default (reference
//! `fap-players.md` §1-§3, `mpeg4-fap.md` §3):
//!
//! | player | what it does with a masked-off FAP |
//! |---|---|
//! | Xface | 0 (neutral) in that frame; then copies between paired inner and outer lip FAPs when one of a pair is 0 |
//! | Greta | holds the last value it was sent (only masked values move a bone) |
//! | visage decoder | holds; then copies the sent side of each left/right pair to the other |
//! | VREng | leaves it unchanged (holds) |
//!
//! A [`MaskedPolicy`] is a list of fills tried in order, then a rest rule:
//! `mirror` (the left/right twin's value when the twin is sent, [`crate::fap::table::FapInfo::twin`]),
//! `lip` (the paired inner/outer lip FAP's value, FAP n ↔ n + 47 for 4..=13 ↔ 51..=60, both
//! ways), then `hold` (the last value written for it) or `zero` (0). Written as an address
//! parameter or a flag: `masked=hold`, `masked=zero`, `masked=mirror`, `masked=lip`,
//! `masked=mirror,lip,hold`; `none` (the default) writes frames as given. `hold` and `zero`
//! apply only to FAPs the stream has sent at least once (a FAP never animated stays off).
//! A filled FAP is written masked on, so every player sees the same value. FAP 1 and 2 are
//! never filled.

use std::fmt;
use std::str::FromStr;

use fapstream_protocol::{FAP_COUNT, FapMask, FapValues};

use crate::fap::table::FAPS;

/// What is written for FAPs that are sent in none of the fills' sources.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Rest {
    /// Left masked off (the player decides).
    #[default]
    Leave,
    /// The last value written for it.
    Hold,
    /// 0 (neutral).
    Zero,
}

/// The policy of one output (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MaskedPolicy {
    /// Copy the left/right twin's value.
    pub mirror: bool,
    /// Copy the paired inner/outer lip FAP's value.
    pub lip: bool,
    /// What the rest gets.
    pub rest: Rest,
}

/// A policy that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "masked-FAP policy {given:?}: {reason} (expected none, or a comma list of mirror, lip and one of hold or zero)"
)]
pub struct MaskedPolicyError {
    /// The text given.
    pub given: String,
    /// What is wrong.
    pub reason: String,
}

impl FromStr for MaskedPolicy {
    type Err = MaskedPolicyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: String| MaskedPolicyError {
            given: s.to_string(),
            reason,
        };
        let mut p = MaskedPolicy::default();
        if s.trim() == "none" {
            return Ok(p);
        }
        for word in s.split(',').map(str::trim) {
            match word {
                "mirror" if !p.mirror => p.mirror = true,
                "lip" if !p.lip => p.lip = true,
                "hold" | "zero" if p.rest == Rest::Leave => {
                    p.rest = if word == "hold" {
                        Rest::Hold
                    } else {
                        Rest::Zero
                    }
                }
                "mirror" | "lip" | "hold" | "zero" => {
                    return Err(err(format!("{word:?} repeated or conflicting")));
                }
                "" => return Err(err("empty item".to_string())),
                other => return Err(err(format!("unknown item {other:?}"))),
            }
        }
        Ok(p)
    }
}

impl fmt::Display for MaskedPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if self.mirror {
            parts.push("mirror");
        }
        if self.lip {
            parts.push("lip");
        }
        match self.rest {
            Rest::Hold => parts.push("hold"),
            Rest::Zero => parts.push("zero"),
            Rest::Leave => {}
        }
        if parts.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&parts.join(","))
        }
    }
}

impl MaskedPolicy {
    /// Whether the policy changes nothing.
    pub fn is_none(&self) -> bool {
        *self == MaskedPolicy::default()
    }
}

/// The inner/outer lip partner of FAP `n`, if it has one (4..=13 ↔ 51..=60).
pub fn lip_partner(n: usize) -> Option<usize> {
    match n {
        4..=13 => Some(n + 47),
        51..=60 => Some(n - 47),
        _ => None,
    }
}

/// A policy applied frame by frame (it keeps the last values for `hold`).
#[derive(Clone, Debug, Default)]
pub struct MaskedFill {
    policy: MaskedPolicy,
    last: FapValues,
    seen: FapMask,
    filled: u64,
}

impl MaskedFill {
    /// A fill for `policy`, with nothing seen yet.
    pub fn new(policy: MaskedPolicy) -> Self {
        MaskedFill {
            policy,
            ..MaskedFill::default()
        }
    }

    /// The policy.
    pub fn policy(&self) -> MaskedPolicy {
        self.policy
    }

    /// FAP values filled so far.
    pub fn filled(&self) -> u64 {
        self.filled
    }

    /// `frame` with its masked-off FAPs filled by the policy.
    pub fn apply(&mut self, frame: &FapValues) -> FapValues {
        let mut out = *frame;
        if self.policy.is_none() {
            return out;
        }
        for n in 3..=FAP_COUNT {
            if frame.mask.contains(n) {
                continue;
            }
            let sent = |m: usize| frame.mask.contains(m).then(|| frame.values[m - 1]);
            let mirrored = self
                .policy
                .mirror
                .then(|| FAPS[n - 1].twin.and_then(|t| sent(usize::from(t))))
                .flatten();
            let lipped = || {
                self.policy
                    .lip
                    .then(|| lip_partner(n).and_then(sent))
                    .flatten()
            };
            let rest = || match self.policy.rest {
                Rest::Hold if self.seen.contains(n) => Some(self.last.values[n - 1]),
                Rest::Zero if self.seen.contains(n) => Some(0),
                _ => None,
            };
            if let Some(v) = mirrored.or_else(lipped).or_else(rest) {
                out.set(n, v);
                self.filled += 1;
            }
        }
        for n in out.mask.iter().filter(|&n| n >= 3) {
            self.seen.set(n, true);
            self.last.values[n - 1] = out.values[n - 1];
        }
        out
    }
}

/// Fills every frame of `file` by `policy`, in order; returns how many values were filled.
pub fn fill_file(policy: MaskedPolicy, file: &mut crate::fap::text::FapFile) -> u64 {
    let mut fill = MaskedFill::new(policy);
    for f in &mut file.frames {
        f.values = fill.apply(&f.values);
    }
    fill.filled()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(pairs: &[(usize, i32)]) -> FapValues {
        let mut v = FapValues::default();
        for &(n, x) in pairs {
            v.set(n, x);
        }
        v
    }

    #[test]
    fn policies_parse_and_print_back() {
        for text in ["none", "hold", "zero", "mirror", "lip", "mirror,lip,hold"] {
            let p: MaskedPolicy = text.parse().unwrap();
            assert_eq!(p.to_string(), text);
        }
        for bad in ["hold,zero", "mirror,mirror", "", "left", "hold,"] {
            assert!(bad.parse::<MaskedPolicy>().is_err(), "{bad}");
        }
    }

    #[test]
    fn each_fill_does_what_its_player_would() {
        // FAP 31 (left inner brow) has twin 32; FAP 4 (inner upper lip) pairs with 51.
        let a = frame(&[(31, 100), (4, 50), (19, 7)]);
        let b = frame(&[(3, 9)]);
        let mut mirror = MaskedFill::new("mirror".parse().unwrap());
        let m = mirror.apply(&a);
        assert_eq!(
            (m.get(32), m.get(20), m.get(51)),
            (Some(100), Some(7), None)
        );
        let mut lip = MaskedFill::new("lip".parse().unwrap());
        assert_eq!(lip.apply(&a).get(51), Some(50));
        let mut hold = MaskedFill::new("hold".parse().unwrap());
        hold.apply(&a);
        let h = hold.apply(&b);
        assert_eq!((h.get(31), h.get(3), h.get(32)), (Some(100), Some(9), None));
        let mut zero = MaskedFill::new("zero".parse().unwrap());
        zero.apply(&a);
        let z = zero.apply(&b);
        assert_eq!((z.get(31), z.get(4), z.get(5)), (Some(0), Some(0), None));
        assert_eq!(zero.filled(), 3);
        let mut none = MaskedFill::new(MaskedPolicy::default());
        assert_eq!(none.apply(&b), b);
    }
}
