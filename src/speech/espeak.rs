//! Text to a timed utterance through espeak-ng, in a process of its own: the
//! `fapstream-espeak` program (built with fapstream, `src/bin/fapstream-espeak/`) asks
//! espeak-ng's library once and exits, so espeak-ng's process-wide state and its thread
//! never live in the caller (the library deadlocks when initialised a second time in one
//! process). Each phoneme's time is its position in the audio synthesised, as the library's
//! events report it.
//!
//! The program reads the text on standard input and takes the voice as its one argument
//! (`--check` only loads the library). It writes, on standard output, the line
//! [`HELPER_MAGIC`], `rate HZ`, one `phoneme MS NAME` per phoneme event and one `word MS`
//! per word event, then `wav BYTES` and that many bytes of a 16-bit PCM WAV. On failure it
//! exits with a [`HelperExit`] code and says why on standard error.
//!
//! It is found at `$FAPSTREAM_ESPEAK`, else beside the running program (or one folder up,
//! where cargo keeps test programs), else on `PATH`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::timeline::Utterance;
use super::viseme::{PhonemeSet, SILENCE};
use super::wav::Audio;

/// The helper program's name.
pub const HELPER: &str = "fapstream-espeak";

/// The variable that names the helper program, over the search.
pub const HELPER_ENV: &str = "FAPSTREAM_ESPEAK";

/// The first line of the helper's output (its format's version).
pub const HELPER_MAGIC: &str = "fapstream-espeak 1";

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
    let (rate, phonemes, words, audio) = parse_output(&out)?;
    build(rate, phonemes, words, audio)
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

/// The helper's output read: rate, phoneme events (ms, name), word events (ms), audio.
type Parsed = (u32, Vec<(f64, String)>, Vec<f64>, Audio);

/// Reads the helper's output (the format in this module's doc).
pub fn parse_output(b: &[u8]) -> Result<Parsed, EspeakError> {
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
    let (mut rate, mut phonemes, mut words) = (0u32, Vec::new(), Vec::new());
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
            "rate" => rate = rest.parse().map_err(|_| bad(l))?,
            "phoneme" => {
                let (t, name) = rest.split_once(' ').unwrap_or((rest, ""));
                phonemes.push((ms(t)?, name.to_string()));
            }
            "word" => words.push(ms(rest)?),
            "wav" => break rest.parse::<usize>().map_err(|_| bad(l))?,
            _ => return Err(bad(l)),
        }
    };
    let wav = b
        .get(pos..pos + wav_len)
        .ok_or_else(|| bad("the WAV cut short"))?;
    let audio = Audio::from_wav_bytes(wav).map_err(|e| bad(&e.to_string()))?;
    Ok((rate, phonemes, words, audio))
}

fn build(
    rate: u32,
    phonemes: Vec<(f64, String)>,
    words: Vec<f64>,
    audio: Audio,
) -> Result<Utterance, EspeakError> {
    if rate == 0 || audio.rate != rate {
        return Err(EspeakError::Synth(format!(
            "rate {rate} Hz against the WAV's {} Hz",
            audio.rate
        )));
    }
    let end = audio.duration_ms();
    let mut u = Utterance {
        words,
        ..Utterance::default()
    };
    for (i, (t, name)) in phonemes.iter().enumerate() {
        let next = phonemes.get(i + 1).map_or(end, |p| p.0).max(*t);
        if name.starts_with('_') || name.is_empty() {
            // A pause event at the same time as the next phoneme has no length: skipped.
            if next > *t {
                u.push(SILENCE, name, *t, next);
            }
        } else if !u.push_phoneme(PhonemeSet::Espeak, name, *t, next) {
            return Err(EspeakError::Phoneme(name.clone()));
        }
    }
    u.audio = Some(audio);
    Ok(u)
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
        let (rate, p, w, a) = parse_output(&b).unwrap();
        assert_eq!(
            (rate, p.len(), w.clone(), a.samples.len()),
            (22050, 3, vec![100.0], 22050)
        );
        let u = build(rate, p, w, a).unwrap();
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
