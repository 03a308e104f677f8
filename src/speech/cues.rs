//! Rhubarb Lip Sync mouth cues for recorded audio: TSV lines `START_SECONDS<TAB>SHAPE` (each
//! cue lasts until the next one starts) or JSON `{"mouthCues": [{"start": s, "end": s,
//! "value": "A"}, ...]}`. Shapes A–H and X go through the one viseme table
//! ([`super::viseme`]).

use super::timeline::Utterance;
use super::viseme::viseme_of_rhubarb;

/// Why a cue file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CuesError {
    /// A TSV line is not `START<TAB>SHAPE` (line is 1-based).
    #[error("line {line}: expected START_SECONDS<TAB>SHAPE, got {text:?}")]
    Line {
        /// The line.
        line: usize,
        /// The line as written.
        text: String,
    },
    /// A cue's time is not a finite number of seconds at or after the previous cue's.
    #[error("cue {index}: start {start} s is not after the previous cue")]
    Order {
        /// The cue's index (0-based).
        index: usize,
        /// Its start, seconds.
        start: f64,
    },
    /// A shape that is not A–H or X.
    #[error("cue {index}: mouth shape {shape:?} is not one of A-H, X")]
    Shape {
        /// The cue's index (0-based).
        index: usize,
        /// The shape as written.
        shape: String,
    },
    /// The JSON does not have Rhubarb's `mouthCues` array.
    #[error("JSON cues: {0}")]
    Json(#[from] serde_json::Error),
}

#[derive(serde::Deserialize)]
#[serde(rename_all = "camelCase")]
struct JsonCues {
    mouth_cues: Vec<JsonCue>,
}

#[derive(serde::Deserialize)]
struct JsonCue {
    start: f64,
    end: f64,
    value: String,
}

/// How long the last TSV cue lasts when nothing ends it (Rhubarb ends with X anyway).
const LAST_CUE_MS: f64 = 100.0;

/// Reads cues, JSON when the text starts with `{`, TSV otherwise.
pub fn parse_cues(text: &str) -> Result<Utterance, CuesError> {
    let cues = if text.trim_start().starts_with('{') {
        let j: JsonCues = serde_json::from_str(text)?;
        j.mouth_cues
            .into_iter()
            .map(|c| (c.start, Some(c.end), c.value))
            .collect()
    } else {
        let mut v = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let t = raw.trim();
            if t.is_empty() {
                continue;
            }
            let bad = || CuesError::Line {
                line: i + 1,
                text: raw.to_string(),
            };
            let (s, shape) = t.split_once('\t').ok_or_else(bad)?;
            let s: f64 = s.trim().parse().map_err(|_| bad())?;
            v.push((s, None, shape.trim().to_string()));
        }
        v
    };
    build(&cues)
}

fn build(cues: &[(f64, Option<f64>, String)]) -> Result<Utterance, CuesError> {
    let mut u = Utterance::default();
    let mut last = 0.0;
    for (index, (start, end, shape)) in cues.iter().enumerate() {
        if !start.is_finite() || *start < last || *start > 36_000.0 {
            return Err(CuesError::Order {
                index,
                start: *start,
            });
        }
        last = *start;
        let mut chars = shape.chars();
        let viseme = match (chars.next(), chars.next()) {
            (Some(c), None) => viseme_of_rhubarb(c),
            _ => None,
        }
        .ok_or_else(|| CuesError::Shape {
            index,
            shape: shape.clone(),
        })?;
        let next = cues.get(index + 1).map(|c| c.0);
        let end_s = match (end, next) {
            (Some(e), _) if e.is_finite() && *e > *start => *e,
            (_, Some(n)) => n,
            _ => start + LAST_CUE_MS / 1000.0,
        };
        u.push(viseme, shape, start * 1000.0, end_s * 1000.0);
    }
    Ok(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tsv_and_json_agree() {
        let tsv = parse_cues("0.00\tX\n0.20\tA\n0.30\tD\n0.55\tX\n").unwrap();
        let json = parse_cues(
            r#"{"metadata":{"soundFile":"a.wav","duration":0.65},"mouthCues":[
            {"start":0.00,"end":0.20,"value":"X"},{"start":0.20,"end":0.30,"value":"A"},
            {"start":0.30,"end":0.55,"value":"D"},{"start":0.55,"end":0.65,"value":"X"}]}"#,
        )
        .unwrap();
        assert_eq!(tsv.phones, json.phones);
        assert_eq!(tsv.viseme_sequence(), vec![1, 10]);
        assert!(matches!(
            parse_cues("0.1\tA\n0.05\tB\n"),
            Err(CuesError::Order { index: 1, .. })
        ));
        assert!(matches!(
            parse_cues("0.1\tQ\n"),
            Err(CuesError::Shape { index: 0, .. })
        ));
        assert!(matches!(
            parse_cues("0.1 A\n"),
            Err(CuesError::Line { line: 1, .. })
        ));
    }

    proptest::proptest! {
        #[test]
        fn never_panics(text in "\\PC{0,300}") {
            let _ = parse_cues(&text);
        }

        #[test]
        fn never_panics_on_near_valid_lines(lines in proptest::collection::vec(
            (-10.0f64..1e4, "[A-HXQ]"), 0..20)) {
            let text: String = lines.iter().map(|(d, shape)| format!("{}\t{shape}\n", d / 1000.0)).collect();
            let _ = parse_cues(&text);
        }
    }
}
