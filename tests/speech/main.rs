//! Talking heads (issue #22): espeak-ng's real phonemes through the one viseme table, the
//! mouth at every bilabial and open vowel, FAP 1 in a written `.fap` read back by the FAP
//! layer and by an independent reader, and the `say` command through the real binary.
//! Tests that need espeak-ng say SKIPPED (with the reason) where it is absent.

#[path = "../cli_support/mod.rs"]
mod cli_support;

#[cfg(feature = "audio")]
mod audio;
mod control;
mod fap1;
mod link;
mod mouth;
mod phonemes;

use std::process::Command;

use fapstream::speech::espeak;
use fapstream::speech::timeline::Utterance;
use fapstream::speech::viseme::{PhonemeSet, split_diphthong, viseme_of};

/// The sentences tested.
pub const SENTENCES: [&str; 4] = [
    "Hello, I am a talking head",
    "Bob made a map of the park",
    "Five thick fish swim by the shore",
    "Would you go out with me?",
];

/// espeak-ng's library's utterance of `text`, or `None` (SKIPPED printed) without it.
pub fn synthesise(text: &str) -> Option<Utterance> {
    if let Err(e) = espeak::available() {
        eprintln!("SKIPPED: {e}");
        return None;
    }
    Some(espeak::synthesise(text, "en").expect("espeak-ng synthesises"))
}

/// The visemes of `espeak-ng -q -x --sep=|` (its command line, not the library), merged as
/// [`Utterance::viseme_sequence`] merges them; `None` without the program.
fn cli_visemes(text: &str) -> Option<Vec<u8>> {
    let out = match Command::new("espeak-ng")
        .args(["-q", "-v", "en", "-x", "--sep=|", text])
        .output()
    {
        Ok(o) if o.status.success() => o,
        other => {
            eprintln!("SKIPPED: espeak-ng (the program) did not run: {other:?}");
            return None;
        }
    };
    let text = String::from_utf8(out.stdout).unwrap();
    let mut seq: Vec<u8> = Vec::new();
    let mut push = |v: u8| {
        if v != 0 && seq.last() != Some(&v) {
            seq.push(v);
        }
    };
    for name in text.split(|c: char| c == '|' || c.is_whitespace()) {
        if name.is_empty() {
            continue;
        }
        if let Some((a, b)) = split_diphthong(PhonemeSet::Espeak, name) {
            push(a);
            push(b);
        } else {
            let v = viseme_of(PhonemeSet::Espeak, name)
                .unwrap_or_else(|| panic!("espeak-ng -x phoneme {name:?} not in the table"));
            push(v);
        }
    }
    Some(seq)
}

#[test]
fn known_sentences_give_espeak_ngs_own_visemes() {
    for s in SENTENCES {
        let (Some(u), Some(expected)) = (synthesise(s), cli_visemes(s)) else {
            return;
        };
        assert_eq!(u.viseme_sequence(), expected, "{s:?}: {:?}", u.phones);
        // Phones tile the audio in order, and the audio is the utterance's length.
        let audio = u.audio.as_ref().unwrap();
        assert!(audio.samples.len() > 1000);
        for w in u.phones.windows(2) {
            assert!(w[0].end_ms <= w[1].start_ms + 1e-9 && w[0].start_ms < w[0].end_ms);
        }
        assert!(u.phones.last().unwrap().end_ms <= audio.duration_ms() + 1e-6);
        assert!(!u.words.is_empty());
    }
    // The Done-when sentence, by name: "Hello, I am a talking head".
    if let Some(u) = synthesise(SENTENCES[0]) {
        let names: Vec<&str> = u
            .viseme_sequence()
            .iter()
            .map(|&v| fapstream::speech::viseme::viseme_name(v))
            .collect();
        assert_eq!(
            names,
            [
                "kk", "E", "nn", "oh", "ou", "AA", "ih", "E", "PP", "E", "DD", "oh", "kk", "ih",
                "kk", "E", "DD"
            ],
            "{names:?}"
        );
    }
}

#[test]
fn an_unknown_voice_is_named() {
    if espeak::available().is_err() {
        eprintln!("SKIPPED: espeak-ng's library is absent");
        return;
    }
    let e = espeak::synthesise("hello", "no-such-voice-xx").unwrap_err();
    assert!(e.to_string().contains("no-such-voice-xx"), "{e}");
}
