//! The demo's spoken sentence: espeak-ng through the `fapstream-espeak` helper when it and
//! Debian's libespeak-ng are there (as `fapstream say` does), else the built-in phoneme
//! timeline of the default sentence, an MBROLA `.pho` text read by
//! [`crate::speech::pho::parse_pho`]; the report says which and why.

use super::DemoError;
use crate::speech::espeak;
use crate::speech::pho::parse_pho;
use crate::speech::timeline::Utterance;

/// The sentence the demo speaks.
pub const DEFAULT_SENTENCE: &str = "Hello, I am a talking head.";

/// espeak-ng's voice.
pub const VOICE: &str = "en";

/// [`DEFAULT_SENTENCE`] as SAMPA phonemes with durations in ms (`.pho`), used when espeak-ng
/// cannot be run: "hello, I am a talking head".
pub const BUILTIN_PHO: &str = "\
; Hello, I am a talking head. (SAMPA, durations in ms)
_ 120
h 60
@ 55
l 70
O 90
U 110
_ 150
a 90
I 80
{ 90
m 80
@ 50
t 60
O 110
k 65
I 60
N 70
h 60
E 110
d 80
_ 150
";

/// The utterance to speak and where its timing came from.
pub struct Spoken {
    /// The sentence said.
    pub sentence: String,
    /// Its phones, timed.
    pub utterance: Utterance,
    /// `espeak-ng (voice en)`, or the built-in timeline and why espeak-ng was not used.
    pub how: String,
}

/// `sentence` through espeak-ng; when espeak-ng cannot be run, [`DEFAULT_SENTENCE`] from
/// [`BUILTIN_PHO`] (saying why).
pub fn speak(sentence: &str) -> Result<Spoken, DemoError> {
    match espeak::synthesise(sentence, VOICE) {
        Ok(utterance) => Ok(Spoken {
            sentence: sentence.to_string(),
            utterance,
            how: format!("espeak-ng (voice {VOICE}) through fapstream-espeak"),
        }),
        Err(why) => Ok(Spoken {
            sentence: DEFAULT_SENTENCE.to_string(),
            utterance: parse_pho(BUILTIN_PHO)?,
            how: format!(
                "the built-in phoneme timeline (.pho), since espeak-ng could not be used: {why} \
                 (`cargo build --release` builds fapstream-espeak; Debian's libespeak-ng1 provides the library)"
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_timeline_parses_into_the_sentences_visemes() {
        let u = parse_pho(BUILTIN_PHO).unwrap();
        assert_eq!(u.phones.len(), 21);
        let total: f64 = u.phones.iter().map(|p| p.duration_ms()).sum();
        assert!((total - 1810.0).abs() < 1e-6, "{total}");
        // "m" of "am" closes the lips (viseme 1, PP); "t" is DD (4).
        let v = u.viseme_sequence();
        assert!(v.contains(&1) && v.contains(&4), "{v:?}");
    }
}
