//! A viseme table given for a head (`say --visemes FILE.toml`): a TOML table per viseme,
//! named as in [`super::viseme`] (`PP`, `AA`, ...), with the mouth's fields in FAPU
//! (`jaw`, `upper`, `lower`, `push`, `tongue_raise` in MNS; `stretch`, `tongue_thrust` in
//! MW). A viseme or field the file leaves out keeps the base table's (the one measured on the
//! built-in face):
//!
//! ```toml
//! [AA]
//! jaw = 260      # this head's jaw opens less
//! [ou]
//! stretch = -80
//! push = 40
//! ```

use std::collections::BTreeMap;

use super::mouth::MouthTable;
use super::viseme::VISEMES;

/// Why a viseme table file was refused (the TOML error names line and column).
#[derive(Debug, thiserror::Error)]
pub enum TableFileError {
    /// Not TOML, or a field that is not a number or not one of the mouth's.
    #[error("{0}")]
    Toml(#[from] toml::de::Error),
    /// A table named after no viseme.
    #[error("[{0}]: not a viseme (expected one of: {names})", names = viseme_names())]
    Viseme(String),
    /// A value that is not finite or beyond ±2000 FAPU.
    #[error("[{viseme}] {field} = {value}: expected a number of FAPU within ±2000")]
    Range {
        /// The viseme's table.
        viseme: String,
        /// The field.
        field: &'static str,
        /// The value given.
        value: f64,
    },
}

fn viseme_names() -> String {
    VISEMES
        .iter()
        .map(|r| r.name)
        .collect::<Vec<_>>()
        .join(", ")
}

#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct Fields {
    jaw: Option<f64>,
    upper: Option<f64>,
    lower: Option<f64>,
    stretch: Option<f64>,
    push: Option<f64>,
    tongue_raise: Option<f64>,
    tongue_thrust: Option<f64>,
}

/// `base` with the shapes the TOML `text` gives.
pub fn parse_table(text: &str, base: &MouthTable) -> Result<MouthTable, TableFileError> {
    let given: BTreeMap<String, Fields> = toml::from_str(text)?;
    let mut table = base.clone();
    for (name, f) in given {
        let id = VISEMES
            .iter()
            .position(|r| r.name == name)
            .ok_or_else(|| TableFileError::Viseme(name.clone()))?;
        let s = &mut table.shapes[id];
        let fields: [(&'static str, Option<f64>, &mut f64); 7] = [
            ("jaw", f.jaw, &mut s.jaw),
            ("upper", f.upper, &mut s.upper),
            ("lower", f.lower, &mut s.lower),
            ("stretch", f.stretch, &mut s.stretch),
            ("push", f.push, &mut s.push),
            ("tongue_raise", f.tongue_raise, &mut s.tongue_raise),
            ("tongue_thrust", f.tongue_thrust, &mut s.tongue_thrust),
        ];
        for (field, value, slot) in fields {
            let Some(value) = value else { continue };
            if !value.is_finite() || value.abs() > 2000.0 {
                return Err(TableFileError::Range {
                    viseme: name.clone(),
                    field,
                    value,
                });
            }
            *slot = value;
        }
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn overrides_what_it_names_and_names_what_it_refuses() {
        let base = MouthTable::default();
        let t = parse_table("[AA]\njaw = 260\n[ou]\nstretch = -80\n", &base).unwrap();
        assert_eq!(t.shapes[10].jaw, 260.0);
        assert_eq!(t.shapes[10].upper, base.shapes[10].upper);
        assert_eq!(t.shapes[14].stretch, -80.0);
        assert_eq!(t.shapes[1], base.shapes[1]);
        let e = parse_table("[AA]\njaw = 260\n\n[QQ]\njaw = 1\n", &base).unwrap_err();
        assert!(e.to_string().contains("[QQ]"), "{e}");
        let e = parse_table("[AA]\njaw = 260\nwidth = 3\n", &base).unwrap_err();
        assert!(
            e.to_string().contains("line 3") && e.to_string().contains("width"),
            "{e}"
        );
        let e = parse_table("[PP]\njaw = 1e9\n", &base).unwrap_err();
        assert!(
            matches!(e, TableFileError::Range { field: "jaw", .. }),
            "{e}"
        );
    }

    proptest! {
        #[test]
        fn never_panics(text in "\\PC{0,200}") {
            let _ = parse_table(&text, &MouthTable::default());
        }
    }
}
