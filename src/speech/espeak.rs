//! Text to a timed utterance through espeak-ng, in a process of its own: the
//! `fapstream-espeak` program (built with fapstream, `src/bin/fapstream-espeak/`) asks
//! espeak-ng's library once and exits, so espeak-ng's process-wide state and its thread
//! never live in the caller (the library deadlocks when initialised a second time in one
//! process). Each phoneme's time is its position in the audio synthesised, as the library's
//! events report it.
//!
//! The program reads the text on standard input and takes the voice as its one argument
//! (`--check` only loads the library). It writes, on standard output, the line
//! [`HELPER_MAGIC`], `rate HZ`, one `phoneme MS NAME` per phoneme event, one `word MS`
//! per word event and one `wordphonemes NAME...` per word as espeak-ng's translator divides
//! the text, then `wav BYTES` and that many bytes of a 16-bit PCM WAV. On failure it
//! exits with a [`HelperExit`] code and says why on standard error.
//!
//! Two facts of espeak-ng's events shape the timeline ([`build`]):
//! - **Words** start at their first phoneme event: the word events' audio positions fall up
//!   to a phoneme early (in "I am a talking head", "a" is reported during the m of "am"),
//!   so each word of `wordphonemes` is given the phoneme events its phonemes name, in order
//!   (the word events serve only when the two disagree).
//! - **A voiceless stop's event is its release**: espeak-ng synthesises the closure of p, t,
//!   k and tS as the silence *before* the stop's event (in the previous phone's time). So a
//!   stop's phone starts where that silence starts in the samples (at most
//!   [`MAX_CLOSURE_MS`]), and a p's lips open at its event: the part after it takes the next
//!   phone's viseme.
//!
//! It is found at `$FAPSTREAM_ESPEAK`, else beside the running program (or one folder up,
//! where cargo keeps test programs), else on `PATH`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::timeline::Utterance;
use super::viseme::{PP, PhonemeSet, SILENCE, split_diphthong, viseme_of};
use super::wav::Audio;

/// The longest closure of a voiceless stop taken from the silence before its event, ms.
pub const MAX_CLOSURE_MS: f64 = 100.0;

/// espeak-ng's voiceless stops and affricates, whose closure precedes their event.
const VOICELESS_STOPS: [&str; 7] = ["p", "t", "k", "c", "tS", "t#", "t2"];

/// The helper program's name.
pub const HELPER: &str = "fapstream-espeak";

/// The variable that names the helper program, over the search.
pub const HELPER_ENV: &str = "FAPSTREAM_ESPEAK";

/// The first line of the helper's output (its format's version).
pub const HELPER_MAGIC: &str = "fapstream-espeak 2";

/// What to install when espeak-ng is missing.
pub const INSTALL_HINT: &str =
    "install espeak-ng (Debian/Ubuntu: apt-get install espeak-ng, which brings libespeak-ng1)";

/// The helper's exit codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum HelperExit {
    /// espeak-ng's library could not be loaded.
    Missing = 2,
    /// `espeak_Initialize` failed.
    Init = 3,
    /// The voice is unknown.
    Voice = 4,
    /// `espeak_Synth` failed.
    Synth = 5,
    /// Bad arguments or input, or standard output could not be written.
    Input = 6,
}

/// Why text could not be synthesised.
#[derive(Debug, thiserror::Error)]
pub enum EspeakError {
    /// espeak-ng's library, or the helper program, is not there.
    #[error("espeak-ng is not available ({reason}): {INSTALL_HINT}")]
    Missing {
        /// What was missing.
        reason: String,
    },
    /// `espeak_Initialize` failed (its data directory is missing?).
    #[error("espeak-ng did not initialise (is espeak-ng-data installed?): {0}")]
    Init(String),
    /// The voice is unknown to espeak-ng.
    #[error("espeak-ng has no voice {0:?} (espeak-ng --voices lists them)")]
    Voice(String),
    /// The text holds a NUL byte.
    #[error("the text holds a NUL byte")]
    Nul,
    /// The synthesis failed, timed out or its output was not understood.
    #[error("espeak-ng failed: {0}")]
    Synth(String),
    /// espeak-ng reported a phoneme the viseme table does not know.
    #[error("espeak-ng phoneme {0:?} is not in the viseme table")]
    Phoneme(String),
}

/// The helper program's path, or why it was not found.
pub fn helper_path() -> Result<PathBuf, EspeakError> {
    if let Some(p) = std::env::var_os(HELPER_ENV) {
        return Ok(PathBuf::from(p));
    }
    let name = format!("{HELPER}{}", std::env::consts::EXE_SUFFIX);
    if let Ok(exe) = std::env::current_exe() {
        for dir in exe.ancestors().skip(1).take(2) {
            let p = dir.join(&name);
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    std::env::var_os("PATH")
        .and_then(|path| {
            std::env::split_paths(&path)
                .map(|d| d.join(&name))
                .find(|p| p.is_file())
        })
        .ok_or_else(|| EspeakError::Missing {
            reason: format!(
                "no {name} beside this program, on PATH or at ${HELPER_ENV} (it is built with fapstream)"
            ),
        })
}

/// Whether espeak-ng can be used here: the helper is found and loads the library.
pub fn available() -> Result<(), EspeakError> {
    run_helper(&helper_path()?, &["--check"], "").map(|_| ())
}

/// Synthesises `text` with `voice` (e.g. `en`); returns the utterance with its audio and
/// each phoneme's time in that audio.
pub fn synthesise(text: &str, voice: &str) -> Result<Utterance, EspeakError> {
    if text.contains('\0') {
        return Err(EspeakError::Nul);
    }
    let out = run_helper(&helper_path()?, &[voice], text)?;
    build(parse_output(&out)?)
}

/// How long one synthesis may take: generous on a loaded machine (espeak-ng runs many
/// times faster than real time).
fn time_limit(text: &str) -> Duration {
    Duration::from_secs(30) + Duration::from_millis(20) * text.len() as u32
}

/// Runs the helper with `args`, `text` on its standard input; its standard output, or the
/// error its exit code and standard error say. Killed past [`time_limit`].
fn run_helper(helper: &Path, args: &[&str], text: &str) -> Result<Vec<u8>, EspeakError> {
    let mut child = Command::new(helper)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| EspeakError::Missing {
            reason: format!("{}: {e}", helper.display()),
        })?;
    let (mut stdin, mut stdout, mut stderr) =
        (child.stdin.take(), child.stdout.take(), child.stderr.take());
    let deadline = Instant::now() + time_limit(text);
    let (out, err, status) = std::thread::scope(|s| {
        let writer = s.spawn(move || stdin.take().map(|mut i| i.write_all(text.as_bytes())));
        let reader = s.spawn(move || read_all(stdout.as_mut()));
        let err_reader = s.spawn(move || read_all(stderr.as_mut()));
        let status = loop {
            match child.try_wait() {
                Ok(Some(st)) => break Ok(st),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                Ok(None) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    break Err(EspeakError::Synth(format!(
                        "{HELPER} did not finish in {:?}; killed",
                        time_limit(text)
                    )));
                }
                Err(e) => break Err(EspeakError::Synth(format!("waiting for {HELPER}: {e}"))),
            }
        };
        let _ = writer.join();
        let out = reader.join().unwrap_or_default();
        let err = err_reader.join().unwrap_or_default();
        (out, err, status)
    });
    let status = status?;
    let why = String::from_utf8_lossy(&err).trim().to_string();
    match status.code() {
        Some(0) => Ok(out),
        Some(c) if c == HelperExit::Missing as i32 => Err(EspeakError::Missing { reason: why }),
        Some(c) if c == HelperExit::Init as i32 => Err(EspeakError::Init(why)),
        Some(c) if c == HelperExit::Voice as i32 => Err(EspeakError::Voice(why)),
        _ => Err(EspeakError::Synth(format!(
            "{HELPER} ended with {status}: {why}"
        ))),
    }
}

fn read_all(r: Option<&mut impl std::io::Read>) -> Vec<u8> {
    let mut v = Vec::new();
    if let Some(r) = r {
        let _ = r.read_to_end(&mut v);
    }
    v
}

/// The helper's output, read.
#[derive(Clone, Debug, Default)]
pub struct HelperOutput {
    /// espeak-ng's sample rate, Hz.
    pub rate: u32,
    /// Each phoneme event: its time in the audio (ms) and espeak-ng's name.
    pub phonemes: Vec<(f64, String)>,
    /// Each word event's time in the audio, ms.
    pub words: Vec<f64>,
    /// The words as espeak-ng's translator divides the text, each its phoneme names.
    pub word_phonemes: Vec<Vec<String>>,
    /// The audio synthesised.
    pub audio: Audio,
}

/// Reads the helper's output (the format in this module's doc).
pub fn parse_output(b: &[u8]) -> Result<HelperOutput, EspeakError> {
    let bad = |what: &str| EspeakError::Synth(format!("{HELPER}'s output: {what}"));
    let mut pos = 0;
    let mut line = || -> Result<&str, EspeakError> {
        let rest = &b[pos..];
        let n = rest
            .iter()
            .position(|&c| c == b'\n')
            .ok_or_else(|| bad("a line without its end"))?;
        pos += n + 1;
        std::str::from_utf8(&rest[..n]).map_err(|_| bad("a line that is not UTF-8"))
    };
    if line()? != HELPER_MAGIC {
        return Err(bad("not its first line"));
    }
    let mut o = HelperOutput::default();
    let wav_len = loop {
        let l = line()?;
        let (key, rest) = l.split_once(' ').unwrap_or((l, ""));
        let ms = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|t| t.is_finite())
                .ok_or_else(|| bad(l))
        };
        match key {
            "rate" => o.rate = rest.parse().map_err(|_| bad(l))?,
            "phoneme" => {
                let (t, name) = rest.split_once(' ').unwrap_or((rest, ""));
                o.phonemes.push((ms(t)?, name.to_string()));
            }
            "word" => o.words.push(ms(rest)?),
            "wordphonemes" => o
                .word_phonemes
                .push(rest.split_whitespace().map(str::to_string).collect()),
            "wav" => break rest.parse::<usize>().map_err(|_| bad(l))?,
            _ => return Err(bad(l)),
        }
    };
    let wav = b
        .get(pos..pos + wav_len)
        .ok_or_else(|| bad("the WAV cut short"))?;
    o.audio = Audio::from_wav_bytes(wav).map_err(|e| bad(&e.to_string()))?;
    Ok(o)
}

fn is_pause(name: &str) -> bool {
    name.starts_with('_') || name.is_empty()
}

/// Each phoneme event's start (ms): its event time, or for a voiceless stop where the
/// silence before its event starts (the module's rule).
fn starts(o: &HelperOutput) -> Vec<f64> {
    let quiet: Vec<bool> = super::sync::sounding_windows(&o.audio)
        .iter()
        .map(|s| !s)
        .collect();
    let w = super::sync::ENVELOPE_MS;
    let mut out: Vec<f64> = o.phonemes.iter().map(|p| p.0).collect();
    for (i, (t, name)) in o.phonemes.iter().enumerate() {
        if !VOICELESS_STOPS.contains(&name.as_str()) {
            continue;
        }
        // The quiet windows that end at the event, back to the previous phone's start.
        let floor = if i > 0 { out[i - 1] + w } else { 0.0 };
        let mut k = (t / w).floor() as usize;
        let mut start = *t;
        while k > 0 && quiet.get(k - 1) == Some(&true) {
            let s = (k - 1) as f64 * w;
            if s < floor || t - s > MAX_CLOSURE_MS {
                break;
            }
            start = s;
            k -= 1;
        }
        out[i] = start;
    }
    out
}

/// The timeline of the helper's output (the module's rules).
pub fn build(o: HelperOutput) -> Result<Utterance, EspeakError> {
    if o.rate == 0 || o.audio.rate != o.rate {
        return Err(EspeakError::Synth(format!(
            "rate {} Hz against the WAV's {} Hz",
            o.rate, o.audio.rate
        )));
    }
    let end = o.audio.duration_ms();
    let start = starts(&o);
    let mut u = Utterance::default();
    for (i, (t, name)) in o.phonemes.iter().enumerate() {
        let s = start[i];
        let next = start.get(i + 1).copied().unwrap_or(end).max(s);
        if is_pause(name) {
            // A pause event at the same time as the next phoneme has no length: skipped.
            if next > s {
                u.push(SILENCE, name, s, next);
            }
            continue;
        }
        let release = viseme_of(PhonemeSet::Espeak, name) == Some(PP) && s < *t && *t < next;
        let closure_end = if release { *t } else { next };
        if !u.push_phoneme(PhonemeSet::Espeak, name, s, closure_end) {
            return Err(EspeakError::Phoneme(name.clone()));
        }
        if release {
            // The lips part at a p's release: its aspiration shows the next phone's shape.
            let after = o.phonemes[i + 1..]
                .iter()
                .filter(|p| !is_pause(&p.1))
                .find_map(|p| {
                    split_diphthong(PhonemeSet::Espeak, &p.1)
                        .map(|(a, _)| a)
                        .or_else(|| viseme_of(PhonemeSet::Espeak, &p.1))
                })
                .unwrap_or(SILENCE);
            u.push(after, name, *t, next);
        }
    }
    u.words = word_starts(&o, &start);
    u.audio = Some(o.audio);
    Ok(u)
}

/// Each word's start: its first phoneme event's start, the words of `wordphonemes` given
/// the phoneme events in order; espeak-ng's word events when the two disagree.
fn word_starts(o: &HelperOutput, start: &[f64]) -> Vec<f64> {
    let sounding: Vec<(f64, &str)> = o
        .phonemes
        .iter()
        .zip(start)
        .filter(|(p, _)| !is_pause(&p.1))
        .map(|(p, &s)| (s, p.1.as_str()))
        .collect();
    let mut words = Vec::with_capacity(o.word_phonemes.len());
    let mut j = 0;
    for w in &o.word_phonemes {
        let Some(&(s, _)) = sounding.get(j) else {
            return o.words.clone();
        };
        for name in w {
            if sounding.get(j).map(|p| p.1) != Some(name.as_str()) {
                return o.words.clone();
            }
            j += 1;
        }
        words.push(s);
    }
    if words.is_empty() || j != sounding.len() {
        return o.words.clone();
    }
    words
}

#[cfg(test)]
mod tests {
    use super::*;

    fn output(body: &str, audio: &Audio) -> Vec<u8> {
        let wav = audio.to_wav_bytes();
        let mut b = format!("{HELPER_MAGIC}\n{body}wav {}\n", wav.len()).into_bytes();
        b.extend_from_slice(&wav);
        b
    }

    #[test]
    fn reads_the_helpers_output() {
        let audio = Audio {
            rate: 22050,
            samples: vec![0; 22050],
        };
        let b = output(
            "rate 22050\nphoneme 0 _:\nphoneme 100 h\nphoneme 180 @\nword 100\n",
            &audio,
        );
        let o = parse_output(&b).unwrap();
        assert_eq!(
            (
                o.rate,
                o.phonemes.len(),
                o.words.clone(),
                o.audio.samples.len()
            ),
            (22050, 3, vec![100.0], 22050)
        );
        let u = build(o).unwrap();
        assert_eq!(u.phones.len(), 3);
        assert!((u.phones[2].end_ms - 1000.0).abs() < 1e-9);
        let cut = &b[..b.len() - 10];
        assert!(
            parse_output(cut)
                .unwrap_err()
                .to_string()
                .contains("cut short")
        );
        assert!(parse_output(b"hello\n").is_err());
    }

    #[test]
    fn a_stops_closure_is_the_silence_before_its_event_and_words_start_at_phonemes() {
        // "a pa": 140 ms of sound, 40 ms of silence (the p's closure), the burst at 180 ms,
        // then a vowel and the end pause.
        let rate = 22050;
        let ms = |n: usize| n * rate / 1000;
        let tone = |n: usize| (0..ms(n)).map(|i| if i % 2 == 0 { 8000 } else { -8000 });
        let mut samples: Vec<i16> = tone(140).collect();
        samples.extend(std::iter::repeat_n(0, ms(40)));
        samples.extend(tone(200));
        // The end pause (the loudness floor is the quietest tenth of the windows).
        samples.extend(std::iter::repeat_n(0, ms(100)));
        let o = HelperOutput {
            rate: rate as u32,
            phonemes: vec![(0.0, "a".into()), (180.0, "p".into()), (210.0, "a".into())],
            // The word event of "pa" falls early, inside "a".
            words: vec![0.0, 100.0],
            word_phonemes: vec![vec!["a".into()], vec!["p".into(), "a".into()]],
            audio: Audio {
                rate: rate as u32,
                samples,
            },
        };
        let u = build(o.clone()).unwrap();
        let spans: Vec<(u8, f64, f64)> = u
            .phones
            .iter()
            .map(|p| (p.viseme, p.start_ms, p.end_ms))
            .collect();
        // The p's lips close over its silence (to the 5 ms window: the one at 140 ms holds
        // the tone's end) and part at its burst (the next vowel's shape).
        assert_eq!(
            spans,
            [
                (10, 0.0, 145.0),
                (PP, 145.0, 180.0),
                (10, 180.0, 210.0),
                (10, 210.0, 480.0)
            ]
        );
        assert_eq!(u.words, [0.0, 145.0]);
        // Words that do not match the events: espeak-ng's word events serve.
        let mut other = o;
        other.word_phonemes = vec![vec!["a".into(), "b".into()]];
        assert_eq!(build(other).unwrap().words, [0.0, 100.0]);
    }

    proptest::proptest! {
        #[test]
        fn never_panics(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..300)) {
            let mut b = format!("{HELPER_MAGIC}\n").into_bytes();
            b.extend_from_slice(&bytes);
            let _ = parse_output(&b);
            let _ = parse_output(&bytes);
        }
    }
}
