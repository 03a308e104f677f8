//! The mouth as streamed: [`Talking`] over an expression source, ticked as the clock ticks
//! it, on espeak-ng's real phoneme times: the lips close at every bilabial within one frame
//! of the phoneme's time in the audio at 25 and at 10 frames/s (a p shorter than a frame is
//! not lost), the jaw opens at every open vowel within one frame at 25 frames/s, a smile's
//! corners stay while it speaks, and FAP 1 names the viseme.

use fapstream::engine::FrameSource;
use fapstream::fap::FapValues;
use fapstream::speech::measure::builtin_table;
use fapstream::speech::mouth::{Mouth, MouthParams};
use fapstream::speech::talking::Talking;
use fapstream::speech::timeline::Utterance;
use fapstream::speech::viseme::{AA, PP};

use super::{SENTENCES, synthesise};

/// A held expression: lip corners raised (FAPs 12/13) and stretched (6/7), jaw a little open.
struct Smile;

impl FrameSource for Smile {
    fn frame(&mut self, _now_ns: u64, out: &mut FapValues) -> bool {
        *out = FapValues::default();
        for (fap, v) in [
            (3, 40),
            (6, 90),
            (7, 90),
            (12, 120),
            (13, 120),
            (53, 90),
            (54, 90),
        ] {
            out.values[fap - 1] = v;
            out.mask.set(fap, true);
        }
        true
    }
}

/// Every frame at `fps` over the utterance: (time in the audio ms, FAPs as sent).
fn frames(u: &Utterance, fps: f64) -> Vec<(f64, FapValues)> {
    let table = builtin_table(0).unwrap();
    let frame_ms = 1000.0 / fps;
    let mut t = Talking::new(Smile, frame_ms);
    t.say(Mouth::new(u, table, MouthParams::default()));
    let mut out = Vec::new();
    let mut v = FapValues::default();
    let n = ((u.duration_ms() + 200.0) / frame_ms) as u64;
    for k in 0..n {
        let now = (k as f64 * frame_ms * 1e6) as u64;
        assert!(t.frame(now, &mut v));
        out.push((k as f64 * frame_ms, v));
    }
    out
}

/// The inner lips' gap in MNS from the FAPs as sent: jaw (3) less the upper lip's drop (4)
/// and the lower lip's raise (5); at or below 0 the lips touch.
fn aperture(v: &FapValues) -> i32 {
    v.values[2] - v.values[3] - v.values[4]
}

fn near(frames: &[(f64, FapValues)], start: f64, end: f64, frame_ms: f64) -> Vec<&FapValues> {
    frames
        .iter()
        .filter(|(t, _)| *t >= start - frame_ms && *t <= end + frame_ms)
        .map(|(_, v)| v)
        .collect()
}

#[test]
fn lips_close_at_every_bilabial_and_the_jaw_opens_at_every_open_vowel() {
    let table = builtin_table(0).unwrap();
    let wide = table.shapes[usize::from(AA)].jaw;
    for fps in [25.0, 10.0] {
        let frame_ms = 1000.0 / fps;
        for s in SENTENCES {
            let Some(u) = synthesise(s) else { return };
            let f = frames(&u, fps);
            let (mut bilabials, mut opens) = (0, 0);
            for p in &u.phones {
                let around = near(&f, p.start_ms, p.end_ms, frame_ms);
                if p.viseme == PP {
                    bilabials += 1;
                    assert!(
                        around.iter().any(|v| aperture(v) <= 0),
                        "{fps} fps, {s:?}: lips open at {} ({:.0}-{:.0} ms): {:?}",
                        p.symbol,
                        p.start_ms,
                        p.end_ms,
                        around.iter().map(|v| aperture(v)).collect::<Vec<_>>()
                    );
                    assert!(around.iter().any(|v| v.viseme.select1 == PP));
                }
                if fps >= 25.0 && p.viseme == AA && p.duration_ms() >= 40.0 {
                    opens += 1;
                    let best = around.iter().map(|v| v.values[2]).max().unwrap();
                    assert!(
                        f64::from(best) >= 0.5 * wide,
                        "{fps} fps, {s:?}: jaw {best} at {} ({:.0} ms), AA opens {wide:.0}",
                        p.symbol,
                        p.start_ms
                    );
                }
            }
            if s.starts_with("Bob") && fps >= 25.0 {
                assert!(bilabials >= 4 && opens >= 1, "{s:?}: {bilabials} {opens}");
            }
        }
    }
}

#[test]
fn the_mouth_blends_and_a_smile_stays_a_smile() {
    let Some(u) = synthesise(SENTENCES[0]) else {
        return;
    };
    let f = frames(&u, 100.0);
    let mut max_jaw = 0;
    let spoken = u.duration_ms();
    let jaws = f.iter().map(|(_, v)| v.values[2]);
    let range = jaws.clone().max().unwrap() - jaws.min().unwrap();
    for w in f.windows(2) {
        let (a, b) = (&w[0].1, &w[1].1);
        let speaking = w[1].0 < spoken;
        // No step: at 100 frames/s the jaw moves less than a fifth of its range per frame.
        assert!(
            (a.values[2] - b.values[2]).abs() < range / 5,
            "{:?} -> {:?} (range {range})",
            a.values[2],
            b.values[2]
        );
        // The smile's raised corners are the expression's, untouched by speech.
        assert_eq!(b.values[11], 120);
        assert_eq!(b.values[12], 120);
        // Its stretch stays (speech adds rounding or spreading to it), and FAP 1 names the
        // viseme while it speaks (after the utterance the expression alone is sent).
        assert!(b.mask.contains(6), "stretch dropped at {} ms", w[1].0);
        assert!(!speaking || b.mask.contains(1), "no FAP 1 at {} ms", w[1].0);
        max_jaw = max_jaw.max(b.values[2]);
    }
    assert!(max_jaw > 150, "the jaw never opened: {max_jaw}");
    // Stretch during the spread vowel "I" of "I am" stays wider than the smile alone.
    let i = u.phones.iter().find(|p| p.symbol.contains("aI")).unwrap();
    let at = f
        .iter()
        .find(|(t, _)| *t >= 0.75 * i.end_ms + 0.25 * i.start_ms)
        .unwrap();
    assert!(at.1.values[5] >= 90, "{:?}", at.1.values[5]);
}
