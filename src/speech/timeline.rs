//! [`Utterance`]: what is said, as timed phones (each with its viseme), word onsets and,
//! when there is one, the audio it goes with. Every input (espeak-ng, `.pho`, Rhubarb
//! cues) becomes one of these; the mouth ([`super::mouth`]) reads nothing else.

use super::viseme::{PhonemeSet, SILENCE, VisemeId, split_diphthong, viseme_of};
use super::wav::Audio;

/// One phone in time (a diphthong is two, each half of its time).
#[derive(Clone, Debug, PartialEq)]
pub struct Phone {
    /// Start, ms from the utterance's start (the audio's sample 0).
    pub start_ms: f64,
    /// End, ms (> start).
    pub end_ms: f64,
    /// Its viseme, 0..=14.
    pub viseme: VisemeId,
    /// The phoneme's name in its own set (for reports and tests).
    pub symbol: String,
}

impl Phone {
    /// Its length in ms.
    pub fn duration_ms(&self) -> f64 {
        self.end_ms - self.start_ms
    }
}

/// A timed utterance.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Utterance {
    /// Phones in time order, not overlapping.
    pub phones: Vec<Phone>,
    /// Word onsets, ms (from espeak-ng's word events; empty for `.pho` and cues).
    pub words: Vec<f64>,
    /// The audio the times refer to, when known.
    pub audio: Option<Audio>,
}

impl Utterance {
    /// Its length in ms: the end of its last phone, or of its audio if that is longer.
    pub fn duration_ms(&self) -> f64 {
        let phones = self.phones.last().map_or(0.0, |p| p.end_ms);
        let audio = self.audio.as_ref().map_or(0.0, Audio::duration_ms);
        phones.max(audio)
    }

    /// The visemes in order, silences and repeats of the same viseme merged.
    pub fn viseme_sequence(&self) -> Vec<VisemeId> {
        let mut out: Vec<VisemeId> = Vec::new();
        for p in &self.phones {
            if p.viseme != SILENCE && out.last() != Some(&p.viseme) {
                out.push(p.viseme);
            }
        }
        out
    }

    /// Appends phone `symbol` of `set` over `[start, end)` ms; a diphthong becomes two
    /// halves; a phone of no length is known but not appended. Returns false (and appends
    /// nothing) when the table does not know it, whatever its length.
    pub fn push_phoneme(&mut self, set: PhonemeSet, symbol: &str, start: f64, end: f64) -> bool {
        if let Some((a, b)) = split_diphthong(set, symbol) {
            if end > start {
                let mid = 0.5 * (start + end);
                self.push(a, symbol, start, mid);
                self.push(b, symbol, mid, end);
            }
            return true;
        }
        let Some(v) = viseme_of(set, symbol) else {
            return false;
        };
        if end > start {
            self.push(v, symbol, start, end);
        }
        true
    }

    /// Appends a phone of viseme `viseme` over `[start, end)` ms.
    pub fn push(&mut self, viseme: VisemeId, symbol: &str, start: f64, end: f64) {
        self.phones.push(Phone {
            start_ms: start,
            end_ms: end,
            viseme,
            symbol: symbol.to_string(),
        });
    }
}
