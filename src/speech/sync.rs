//! The lip-sync offset, measured from outputs: for each word, its audio onset (from the
//! WAV's samples: where the loudness envelope first crosses half-way between its lowest and
//! highest level in the word) against the mouth's opening in the FAP stream (where FAP 3,
//! as sent, first crosses half-way between its lowest and highest value in the same word).
//! Words are delimited by espeak-ng's word events, or, without them, by pauses; a pause
//! after a word is not part of it.
//! A positive offset means the mouth opens after the sound.

use super::talking::MouthSample;
use super::timeline::Utterance;
use super::viseme::SILENCE;
use super::wav::Audio;

/// Loudness envelope window, ms.
pub const ENVELOPE_MS: f64 = 5.0;

/// Per-word offsets and their summary.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SyncReport {
    /// Mouth opening minus audio onset, ms, one per word measured.
    pub offsets_ms: Vec<f64>,
    /// Median of the absolute offsets, ms.
    pub p50_ms: f64,
    /// Largest absolute offset, ms.
    pub max_ms: f64,
    /// Words that could not be measured (no sound or no mouth motion in them).
    pub unmeasured: usize,
}

/// The word windows `[start, end)` ms of `u`.
pub fn word_windows(u: &Utterance) -> Vec<(f64, f64)> {
    let end = u.duration_ms();
    let starts: Vec<f64> = if u.words.is_empty() {
        let mut s = Vec::new();
        let mut in_speech = false;
        for p in &u.phones {
            let speech = p.viseme != SILENCE;
            if speech && !in_speech {
                s.push(p.start_ms);
            }
            in_speech = speech;
        }
        s
    } else {
        u.words.clone()
    };
    starts
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            let e = starts.get(i + 1).copied().unwrap_or(end);
            (s, sounding_end(u, s, e))
        })
        .filter(|(s, e)| e > s)
        .collect()
}

/// The end of the last phone that sounds (not silence) and starts in `[s, e)`: a pause
/// after a word is not part of it (the mouth may already open there for the next word).
fn sounding_end(u: &Utterance, s: f64, e: f64) -> f64 {
    u.phones
        .iter()
        .filter(|p| p.viseme != SILENCE && p.start_ms >= s && p.start_ms < e)
        .map(|p| p.end_ms.min(e))
        .fold(s, f64::max)
}

/// The first time in `points` (time, value; time-ordered) at which the value crosses
/// half-way between its extremes, linearly interpolated; `None` when it does not move.
fn half_rise(points: &[(f64, f64)]) -> Option<f64> {
    let lo = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    if hi - lo <= 1e-9 || !hi.is_finite() {
        return None;
    }
    let mid = 0.5 * (lo + hi);
    // The rise to the word's peak: cross `mid` upwards before the maximum.
    let peak = points.iter().position(|p| p.1 >= hi)?;
    let mut i = peak;
    while i > 0 && points[i - 1].1 >= mid {
        i -= 1;
    }
    if i == 0 {
        return Some(points[0].0);
    }
    let (a, b) = (points[i - 1], points[i]);
    let u = (mid - a.1) / (b.1 - a.1);
    Some(a.0 + u * (b.0 - a.0))
}

/// Measures each word of `u` in `audio` against the mouth samples `trace`.
pub fn lip_sync(u: &Utterance, audio: &Audio, trace: &[MouthSample]) -> SyncReport {
    let env = audio.envelope(ENVELOPE_MS);
    let mut offsets = Vec::new();
    let mut unmeasured = 0;
    for (s, e) in word_windows(u) {
        let sound: Vec<(f64, f64)> = env
            .iter()
            .enumerate()
            .map(|(i, &v)| ((i as f64 + 0.5) * ENVELOPE_MS, v))
            .filter(|(t, _)| *t >= s && *t < e)
            .collect();
        let mouth: Vec<(f64, f64)> = trace
            .iter()
            .map(|m| (m.audio_ms, f64::from(m.jaw)))
            .filter(|(t, _)| *t >= s && *t < e)
            .collect();
        match (half_rise(&sound), half_rise(&mouth)) {
            (Some(a), Some(m)) => offsets.push(m - a),
            _ => unmeasured += 1,
        }
    }
    let mut abs: Vec<f64> = offsets.iter().map(|o| o.abs()).collect();
    abs.sort_by(f64::total_cmp);
    SyncReport {
        p50_ms: abs.get(abs.len() / 2).copied().unwrap_or(0.0),
        max_ms: abs.last().copied().unwrap_or(0.0),
        offsets_ms: offsets,
        unmeasured,
    }
}
