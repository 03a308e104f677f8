//! `features.toml`: MPEG-4 feature point -> vertex index.
//!
//! ```toml
//! "8.3" = 812                                 # placed from a landmark or by hand
//! "3.5" = { vertex = 1234, estimated = true } # placed geometrically (an estimate)
//! ```
//! Keys are feature points `GROUP.INDEX` (quote them: a bare `8.3` is a TOML dotted key,
//! which is accepted too). A value is a 0-based vertex index, or an inline table with
//! `vertex` and `estimated` (default false).

use std::fmt::Write as _;

use crate::face::features::{FeatureMap, FeaturePoint};

/// A features.toml problem: 1-based line (0 when unknown) and message.
pub(crate) type FeatureProblem = (usize, String);

/// 1-based line of byte offset `pos` in `text`.
pub(crate) fn line_of(text: &str, pos: usize) -> usize {
    text[..pos.min(text.len())].matches('\n').count() + 1
}

/// Best-effort line of the entry whose key is `key` (quoted or bare).
fn line_of_key(text: &str, key: &str) -> usize {
    let quoted = format!("\"{key}\"");
    let single = format!("'{key}'");
    for (i, l) in text.lines().enumerate() {
        let t = l.trim_start();
        for k in [quoted.as_str(), single.as_str(), key] {
            if let Some(rest) = t.strip_prefix(k)
                && rest.trim_start().starts_with('=')
            {
                return i + 1;
            }
        }
    }
    0
}

fn entry(
    text: &str,
    key: &str,
    value: &toml::Value,
    n_vertices: usize,
) -> Result<(usize, bool), FeatureProblem> {
    let line = || line_of_key(text, key);
    let index = |v: &toml::Value| -> Result<usize, FeatureProblem> {
        match v.as_integer() {
            Some(i) if i >= 0 && (i as u64) < n_vertices as u64 => Ok(i as usize),
            Some(i) => Err((
                line(),
                format!("{key:?}: vertex {i} out of range (mesh has {n_vertices} vertices)"),
            )),
            None => Err((
                line(),
                format!("{key:?}: vertex must be an integer index, found {v}"),
            )),
        }
    };
    match value {
        toml::Value::Integer(_) => Ok((index(value)?, false)),
        toml::Value::Table(t) => {
            let mut vertex = None;
            let mut estimated = false;
            for (k, v) in t {
                match k.as_str() {
                    "vertex" => vertex = Some(index(v)?),
                    "estimated" => {
                        estimated = v.as_bool().ok_or_else(|| {
                            (
                                line(),
                                format!("{key:?}: `estimated` must be true or false"),
                            )
                        })?
                    }
                    other => {
                        return Err((
                            line(),
                            format!(
                                "{key:?}: unknown key `{other}` (expected `vertex`, `estimated`)"
                            ),
                        ));
                    }
                }
            }
            let v = vertex.ok_or_else(|| (line(), format!("{key:?}: missing `vertex`")))?;
            Ok((v, estimated))
        }
        other => Err((
            line(),
            format!(
                "{key:?}: expected a vertex index or {{ vertex = N, estimated = true }}, found {other}"
            ),
        )),
    }
}

/// Parses features.toml text for a mesh of `n_vertices` vertices.
pub(crate) fn parse(text: &str, n_vertices: usize) -> Result<FeatureMap, FeatureProblem> {
    let table: toml::Table = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(0);
        (line, e.message().trim().to_string())
    })?;
    let mut map = FeatureMap::new();
    let mut put = |name: String, value: &toml::Value| -> Result<(), FeatureProblem> {
        let point: FeaturePoint = name.parse().map_err(|_| {
            (
                line_of_key(text, &name),
                format!("{name:?} is not a feature point (expected GROUP.INDEX such as \"8.3\")"),
            )
        })?;
        if map.get(point).is_some() {
            return Err((line_of_key(text, &name), format!("{name:?} given twice")));
        }
        let (v, est) = entry(text, &name, value, n_vertices)?;
        map.insert(point, v, est);
        Ok(())
    };
    for (key, value) in &table {
        // A bare `8.3 = 5` arrives as table "8" holding "3"; an inline-table entry holds
        // `vertex`.
        match value {
            toml::Value::Table(t) if !t.contains_key("vertex") && !key.contains('.') => {
                for (sub, v) in t {
                    put(format!("{key}.{sub}"), v)?;
                }
            }
            _ => put(key.clone(), value)?,
        }
    }
    Ok(map)
}

/// features.toml text for `map`: estimated points as inline tables.
pub(crate) fn write(map: &FeatureMap) -> String {
    let mut s = String::from(
        "# MPEG-4 feature point -> 0-based vertex index.\n\
         # { vertex = N, estimated = true } marks a point placed geometrically (no landmark).\n",
    );
    for (p, v) in map.iter() {
        if v.estimated {
            let _ = writeln!(s, "\"{p}\" = {{ vertex = {}, estimated = true }}", v.vertex);
        } else {
            let _ = writeln!(s, "\"{p}\" = {}", v.vertex);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_bare_keys() {
        let mut m = FeatureMap::new();
        m.insert(FeaturePoint::new(8, 3), 5, false);
        m.insert(FeaturePoint::new(3, 5), 7, true);
        assert_eq!(parse(&write(&m), 10).unwrap(), m);
        let bare = parse("8.3 = 5\n3.5 = { vertex = 7, estimated = true }\n", 10).unwrap();
        assert_eq!(bare, m);
    }

    #[test]
    fn problems_have_lines() {
        let (l, msg) = parse("\"8.3\" = 1\n\"8.4\" = 99\n", 10).unwrap_err();
        assert_eq!(l, 2);
        assert!(msg.contains("out of range"), "{msg}");
        let (l, msg) = parse("\"8.3\" = 1\n\"mouth\" = 2\n", 10).unwrap_err();
        assert_eq!(l, 2, "{msg}");
        let (_, msg) = parse("\"8.3\" = { vertex = 1, sure = true }\n", 10).unwrap_err();
        assert!(msg.contains("unknown key `sure`"), "{msg}");
        let (_, msg) = parse("\"8.3\" = \"x\"\n", 10).unwrap_err();
        assert!(msg.contains("expected a vertex index"), "{msg}");
    }
}
