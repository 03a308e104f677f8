//! MBROLA `.pho` files (what Xface reads beside its audio): one phoneme a line,
//! `NAME DURATION_MS [POSITION_% PITCH_HZ]...`; `_` is silence; `;` starts a comment. Names
//! are SAMPA and go through the one viseme table ([`super::viseme`]).

use super::timeline::Utterance;
use super::viseme::PhonemeSet;

/// Why a `.pho` text could not be read; names the line (1-based).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PhoError {
    /// The duration field is missing or not a positive number of ms.
    #[error("line {line}: duration {text:?}: expected a number of ms above 0")]
    Duration {
        /// The line.
        line: usize,
        /// The field as written.
        text: String,
    },
    /// A pitch point is not `POSITION_% PITCH_HZ` with the position in 0..=100.
    #[error("line {line}: pitch point {text:?}: expected a position 0..=100 % and a pitch in Hz")]
    Pitch {
        /// The line.
        line: usize,
        /// The field as written.
        text: String,
    },
    /// The phoneme is not in the viseme table's SAMPA column.
    #[error("line {line}: phoneme {name:?} is not in the SAMPA viseme table")]
    Phoneme {
        /// The line.
        line: usize,
        /// The name.
        name: String,
    },
}

/// Longest `.pho` file read (one hour of speech, whatever the line count).
const MAX_MS: f64 = 3_600_000.0;

/// Reads a `.pho` text into an utterance starting at 0 ms.
pub fn parse_pho(text: &str) -> Result<Utterance, PhoError> {
    let mut u = Utterance::default();
    let mut t = 0.0;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split(';').next().unwrap_or("").trim();
        let mut fields = content.split_whitespace();
        let Some(name) = fields.next() else { continue };
        let dur_text = fields.next().unwrap_or("");
        let dur: f64 = dur_text
            .parse()
            .ok()
            .filter(|d: &f64| d.is_finite() && *d > 0.0 && t + *d <= MAX_MS)
            .ok_or_else(|| PhoError::Duration {
                line,
                text: dur_text.to_string(),
            })?;
        let rest: Vec<&str> = fields.collect();
        for pair in rest.chunks(2) {
            let bad = || PhoError::Pitch {
                line,
                text: pair.join(" "),
            };
            let [pos, hz] = pair else { return Err(bad()) };
            let pos: f64 = pos.parse().map_err(|_| bad())?;
            let hz: f64 = hz.parse().map_err(|_| bad())?;
            if !(0.0..=100.0).contains(&pos) || !hz.is_finite() || hz < 0.0 {
                return Err(bad());
            }
        }
        if !u.push_phoneme(PhonemeSet::Sampa, name, t, t + dur) {
            return Err(PhoError::Phoneme {
                line,
                name: name.to_string(),
            });
        }
        t += dur;
    }
    Ok(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_and_names_bad_lines() {
        let u = parse_pho("; hello\n_ 50\nh 60 50 120\n@ 70\nl 80\n@U 200 0 110 100 95\n_ 50\n")
            .unwrap();
        assert_eq!(u.phones.len(), 7);
        assert_eq!(u.phones[1].start_ms, 50.0);
        assert_eq!(u.duration_ms(), 510.0);
        assert_eq!(u.viseme_sequence(), vec![5, 11, 8, 11, 14]);
        assert!(matches!(
            parse_pho("_ 50\nh x\n"),
            Err(PhoError::Duration { line: 2, .. })
        ));
        assert!(matches!(
            parse_pho("h 50 120\n"),
            Err(PhoError::Pitch { line: 1, .. })
        ));
        assert!(matches!(
            parse_pho("\n\nQQ 50\n"),
            Err(PhoError::Phoneme { line: 3, .. })
        ));
    }

    proptest::proptest! {
        #[test]
        fn never_panics(text in "\\PC{0,300}") {
            let _ = parse_pho(&text);
        }

        #[test]
        fn never_panics_on_near_valid_lines(lines in proptest::collection::vec(
            ("[_a-zA-Z@{}]{1,3}", -10.0f64..1e4), 0..20)) {
            let text: String = lines.iter().map(|(n, d)| format!("{n} {d} 50 {d}\n")).collect();
            let _ = parse_pho(&text);
        }
    }
}
