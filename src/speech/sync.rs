//! The lip-sync offset, measured from outputs: for each word, its audio onset in the WAV's
//! samples against the mouth's opening in the FAP stream as sent.
//!
//! - **Audio onset**: the RMS of 5 ms windows; the noise floor is the envelope's 10th
//!   percentile; a window sounds when it is above both 12 dB over the floor and 40 dB under
//!   the loudest window. A word's onset is the first sounding window after at least
//!   [`MIN_GAP_MS`] of quiet ones, searched from [`SEARCH_BEFORE_MS`] before the word's
//!   start (its first phoneme's, see [`super::espeak`]; or after a pause) to the end of its
//!   first sounding phone (a stop's burst inside a word, "talking"'s k, is not the word's
//!   onset), each onset serving one word at most. A word whose sound runs on from the word
//!   before (connected speech: "I am a") has no onset there and is counted as `connected`,
//!   not measured.
//! - **Mouth opening**: the inner lips' gap as sent (FAP 3 - FAP 4 - FAP 5, MNS), frame by
//!   frame. For an onset at `a`, the mouth's opening is where the gap rises through a
//!   quarter of the way from its narrowest in the [`OPEN_BEFORE_MS`] before `a` to its
//!   widest in the [`MATCH_MS`] after it (the last such rise before the widest point and
//!   after `a - OPEN_BEFORE_MS`, linearly interpolated between frames). The look back is
//!   short so that the word before is not taken for this one: in "a talking", the narrowest
//!   in 250 ms before "talking"'s burst was the m of "am", and the opening found was the "a"
//!   after it. A mouth that does not widen by [`MIN_RISE`] of its
//!   range over the utterance there is `unmeasured`.
//!
//! A positive offset means the mouth opens after the sound.

use super::talking::MouthSample;
use super::timeline::Utterance;
use super::viseme::SILENCE;
use super::wav::Audio;

/// Loudness envelope window, ms.
pub const ENVELOPE_MS: f64 = 5.0;

/// Quiet before an onset, ms (a stop's closure is longer; a dip inside a sound is not).
pub const MIN_GAP_MS: f64 = 15.0;

/// How far before a word's start its onset is searched, ms (two envelope windows and a
/// little: the onset is the start of a 5 ms window).
pub const SEARCH_BEFORE_MS: f64 = 15.0;

/// How far after an onset the mouth's widest point is looked for, ms.
pub const MATCH_MS: f64 = 250.0;

/// How far before an onset the mouth's narrowest point (and its opening) is looked for, ms:
/// a stop's closure, the rest in a pause.
pub const OPEN_BEFORE_MS: f64 = 60.0;

/// The least rise of the mouth around an onset, as a part of its range in the utterance.
pub const MIN_RISE: f64 = 0.1;

/// Per-word offsets and their summary.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SyncReport {
    /// Mouth opening minus audio onset, ms, one per word measured.
    pub offsets_ms: Vec<f64>,
    /// Median of the absolute offsets, ms.
    pub p50_ms: f64,
    /// Largest absolute offset, ms.
    pub max_ms: f64,
    /// Words whose sound runs on from the word before (no onset in the samples).
    pub connected: usize,
    /// Words with an onset but no opening of the mouth around it.
    pub unmeasured: usize,
}

impl SyncReport {
    /// The summary of `offsets_ms`.
    pub fn from_offsets(offsets_ms: Vec<f64>, connected: usize, unmeasured: usize) -> Self {
        let mut abs: Vec<f64> = offsets_ms.iter().map(|o| o.abs()).collect();
        abs.sort_by(f64::total_cmp);
        SyncReport {
            p50_ms: abs.get(abs.len() / 2).copied().unwrap_or(0.0),
            max_ms: abs.last().copied().unwrap_or(0.0),
            offsets_ms,
            connected,
            unmeasured,
        }
    }
}

/// One word's times, ms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WordTimes {
    /// Its start.
    pub start: f64,
    /// The end of its first sounding phone (where its onset is searched to).
    pub first_end: f64,
    /// The end of its last sounding phone.
    pub end: f64,
}

/// The words of `u` with their times.
pub fn word_windows(u: &Utterance) -> Vec<WordTimes> {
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
            let first_end = u
                .phones
                .iter()
                .find(|p| p.viseme != SILENCE && p.start_ms >= s - 1e-6 && p.start_ms < e)
                .map_or(s, |p| p.end_ms.min(e));
            WordTimes {
                start: s,
                first_end,
                end: sounding_end(u, s, e),
            }
        })
        .filter(|w| w.end > w.start)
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

/// Which 5 ms windows of `audio` sound (the module's rule).
pub fn sounding_windows(audio: &Audio) -> Vec<bool> {
    let env = audio.envelope(ENVELOPE_MS);
    let mut sorted = env.clone();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted.get(sorted.len() / 10).copied().unwrap_or(0.0);
    let peak = sorted.last().copied().unwrap_or(0.0);
    let threshold = (floor * 10f64.powf(12.0 / 20.0)).max(peak * 10f64.powf(-40.0 / 20.0));
    env.iter().map(|&v| v > threshold && v > 0.0).collect()
}

/// Onset times (ms): the start of each sounding window after [`MIN_GAP_MS`] of quiet (or
/// the file's start).
pub fn audio_onsets(sounding: &[bool]) -> Vec<f64> {
    let gap = (MIN_GAP_MS / ENVELOPE_MS).ceil() as usize;
    let mut quiet = gap;
    let mut onsets = Vec::new();
    for (i, &s) in sounding.iter().enumerate() {
        if s {
            if quiet >= gap {
                onsets.push(i as f64 * ENVELOPE_MS);
            }
            quiet = 0;
        } else {
            quiet += 1;
        }
    }
    onsets
}

/// Where the inner lips' gap in `trace` opens for an audio onset at `onset_ms` (the
/// module's rule), or `None`.
pub fn mouth_opening(trace: &[MouthSample], onset_ms: f64) -> Option<f64> {
    let range = trace
        .iter()
        .map(|m| m.aperture)
        .fold(f64::NEG_INFINITY, f64::max)
        - trace
            .iter()
            .map(|m| m.aperture)
            .fold(f64::INFINITY, f64::min);
    let before = trace
        .iter()
        .filter(|m| m.audio_ms >= onset_ms - OPEN_BEFORE_MS && m.audio_ms <= onset_ms);
    let lo = before.map(|m| m.aperture).fold(f64::INFINITY, f64::min);
    let (peak, hi) = trace
        .iter()
        .enumerate()
        .filter(|(_, m)| m.audio_ms >= onset_ms && m.audio_ms <= onset_ms + MATCH_MS)
        .map(|(i, m)| (i, m.aperture))
        .fold((None, f64::NEG_INFINITY), |acc, (i, a)| {
            if a > acc.1 { (Some(i), a) } else { acc }
        });
    let peak = peak?;
    if !(hi - lo >= MIN_RISE * range && range > 1e-9) {
        return None;
    }
    let level = lo + 0.25 * (hi - lo);
    let mut i = peak;
    let back = onset_ms - OPEN_BEFORE_MS;
    while i > 0 && trace[i - 1].aperture >= level && trace[i - 1].audio_ms >= back {
        i -= 1;
    }
    if i == 0 || trace[i - 1].audio_ms < back {
        return Some(trace[i].audio_ms);
    }
    let (a, b) = (&trace[i - 1], &trace[i]);
    let u = (level - a.aperture) / (b.aperture - a.aperture);
    Some(a.audio_ms + u * (b.audio_ms - a.audio_ms))
}

/// Measures each word of `u` in `audio` against the mouth samples `trace`.
pub fn lip_sync(u: &Utterance, audio: &Audio, trace: &[MouthSample]) -> SyncReport {
    let onsets = audio_onsets(&sounding_windows(audio));
    let (mut offsets, mut connected, mut unmeasured) = (Vec::new(), 0, 0);
    let mut used = f64::NEG_INFINITY;
    for w in word_windows(u) {
        let Some(&a) = onsets.iter().find(|&&t| {
            t > used && t >= w.start - SEARCH_BEFORE_MS && t <= w.first_end + ENVELOPE_MS
        }) else {
            connected += 1;
            continue;
        };
        used = a;
        match mouth_opening(trace, a) {
            Some(m) => offsets.push(m - a),
            None => unmeasured += 1,
        }
    }
    SyncReport::from_offsets(offsets, connected, unmeasured)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(audio_ms: f64, aperture: f64) -> MouthSample {
        MouthSample {
            t_ns: 0,
            audio_ms,
            jaw: 0,
            aperture,
            speech_aperture: aperture,
        }
    }

    #[test]
    fn onsets_follow_quiet_and_skip_short_dips() {
        // 50 ms silence, 100 ms tone, a 5 ms dip, 100 ms tone, 50 ms silence, 50 ms tone.
        let rate = 8000;
        let ms = |n: usize| n * rate / 1000;
        let mut samples = vec![0i16; ms(50)];
        let tone = |n: usize| (0..n).map(|i| if i % 2 == 0 { 8000 } else { -8000 });
        samples.extend(tone(ms(100)));
        samples.extend(std::iter::repeat_n(0, ms(5)));
        samples.extend(tone(ms(100)));
        samples.extend(std::iter::repeat_n(0, ms(50)));
        samples.extend(tone(ms(50)));
        let audio = Audio {
            rate: rate as u32,
            samples,
        };
        let on = audio_onsets(&sounding_windows(&audio));
        assert_eq!(on, vec![50.0, 305.0]);
    }

    #[test]
    fn the_mouth_opens_a_quarter_of_its_rise_around_the_onset() {
        let trace = |values: &[f64]| -> Vec<MouthSample> {
            values
                .iter()
                .enumerate()
                .map(|(i, &a)| sample(i as f64 * 40.0, a))
                .collect()
        };
        let t = trace(&[
            0.0, 0.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 60.0, 60.0, 100.0,
        ]);
        // From 0 to 100: through 25 at 40 + 0.25 * 40 = 50 ms.
        assert_eq!(mouth_opening(&t, 45.0), Some(50.0));
        // From 60 (the narrowest in the 60 ms before 395) to 100: through 70 at 370 ms.
        assert_eq!(mouth_opening(&t, 395.0), Some(370.0));
        // Open all along around 300 ms: no opening.
        let open = trace(&[
            0.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0,
        ]);
        assert_eq!(mouth_opening(&open, 300.0), None);
        let r = SyncReport::from_offsets(vec![-10.0, 30.0, 5.0], 1, 0);
        assert_eq!((r.p50_ms, r.max_ms), (10.0, 30.0));
    }
}
