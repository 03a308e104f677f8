//! Source dialects: what a `.fap` file's values mean to the program that wrote it, turned
//! into the 2.1 semantics the writer emits (`fap convert --source`).
//!
//! - `standard`: the values are FAPU as written (2.1 and 2.2 files everywhere).
//! - `vreng`: VREng's reader divides the values of a version **2.0** file by 20 before use
//!   (`Bap::parse`, reference `mpeg4-fap.md` §6.1); 2.1 values are used as they are. A 2.0
//!   file made for VREng therefore means value / 20, and a converter that writes it as 2.1
//!   unchanged makes VREng play it 20 times stronger (`eyes.fap`, frame 5, FAP 19: 1080 plays
//!   as 54 from the source and as 1080 after a plain conversion). Converting divides FAP
//!   3..=68 by 20 (rounded half away from zero); FAP 1/2 are not touched.
//! - `auto` ([`SourceDialect::detect`]): a 2.0 file is taken as VREng's — the only reader
//!   known to give 2.0 a meaning of its own is VREng's, and the only 2.0 files known are
//!   VREng's (`eyes.fap`, `jag.fap`); anything else is `standard`. The conversion says
//!   which it chose, so `--source standard` can overrule it.

use super::text::FapFile;

/// Who wrote a file, as far as its values' meaning goes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum SourceDialect {
    /// Decided from the file: version 2.0 is VREng's, the rest standard.
    #[default]
    Auto,
    /// Values are FAPU as written.
    Standard,
    /// VREng: a 2.0 file's values are 20 times what VREng plays.
    Vreng,
}

/// VREng's divisor for version 2.0 values.
pub const VRENG_V20_DIVISOR: i32 = 20;

impl SourceDialect {
    /// The dialect `auto` resolves to for `file`.
    pub fn detect(file: &FapFile) -> SourceDialect {
        if is_v20(file) {
            SourceDialect::Vreng
        } else {
            SourceDialect::Standard
        }
    }

    /// Rewrites `file` into 2.1 semantics (values and version) as this dialect means it;
    /// returns a note saying what was done, if anything was.
    pub fn to_standard(self, file: &mut FapFile) -> Option<String> {
        let resolved = match self {
            SourceDialect::Auto => SourceDialect::detect(file),
            d => d,
        };
        if resolved != SourceDialect::Vreng || !is_v20(file) {
            return (resolved == SourceDialect::Vreng).then(|| {
                format!(
                    "source vreng: version {} values are used as written by VREng; nothing to convert",
                    file.header.version
                )
            });
        }
        let mut changed = 0u64;
        for f in &mut file.frames {
            let v = &mut f.values;
            for n in v.mask.iter().filter(|&n| n >= 3) {
                let x = v.values[n - 1];
                let y = div_round(x, VRENG_V20_DIVISOR);
                if y != x {
                    changed += 1;
                }
                v.values[n - 1] = y;
            }
        }
        file.header.version = "2.1".to_string();
        Some(format!(
            "source vreng{}: version 2.0 values divided by {VRENG_V20_DIVISOR} as VREng plays them ({changed} values changed), written as 2.1",
            if self == SourceDialect::Auto {
                " (detected: a 2.0 file; --source standard keeps the values)"
            } else {
                ""
            }
        ))
    }
}

fn is_v20(file: &FapFile) -> bool {
    file.header
        .version
        .parse::<f64>()
        .is_ok_and(|v| (v - 2.0).abs() < 1e-9)
}

/// `x / d` rounded half away from zero.
fn div_round(x: i32, d: i32) -> i32 {
    let (x, d) = (i64::from(x), i64::from(d));
    let q = (x.abs() + d / 2) / d;
    (if x < 0 { -q } else { q }) as i32
}

#[cfg(test)]
mod tests {
    use super::*;
    use fapstream_protocol::FapValues;

    fn file(version: &str, v19: i32) -> FapFile {
        let mut v = FapValues::default();
        v.set(19, v19);
        let mut f = FapFile::from_values("eyes", 25.0, [v]);
        f.header.version = version.to_string();
        f
    }

    #[test]
    fn a_vreng_2_0_file_is_divided_by_20_and_a_2_1_file_is_left() {
        let mut f = file("2.0", 1080);
        assert_eq!(SourceDialect::detect(&f), SourceDialect::Vreng);
        assert!(SourceDialect::Auto.to_standard(&mut f).is_some());
        assert_eq!(
            (f.frames[0].values.get(19), f.header.version.as_str()),
            (Some(54), "2.1")
        );
        let mut g = file("2.1", 1080);
        assert_eq!(SourceDialect::Auto.to_standard(&mut g), None);
        assert_eq!(g.frames[0].values.get(19), Some(1080));
        let mut h = file("2.0", -1090);
        assert!(SourceDialect::Standard.to_standard(&mut h).is_none());
        SourceDialect::Vreng.to_standard(&mut h);
        assert_eq!(h.frames[0].values.get(19), Some(-55));
    }
}
