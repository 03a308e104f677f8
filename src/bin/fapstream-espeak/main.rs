//! `fapstream-espeak VOICE`: synthesises the text on standard input with espeak-ng's library
//! and writes, on standard output, each phoneme and word event with its position in the
//! audio, then the audio as a WAV (the format is in [`fapstream::speech::espeak`], which
//! runs this program).
//!
//! Why a process of its own: espeak-ng's library keeps process-wide state and starts a
//! thread of its own even in synchronous mode, and initialising it a second time in one
//! process deadlocks in `espeak_Terminate`. Debian's `espeak-ng` program writes the WAV and
//! the phoneme names but not their times (its `--pho` needs an MBROLA voice, which Debian's
//! main archive does not carry), so this program asks the library once, prints, and exits:
//! nothing of espeak-ng outlives one synthesis, and the caller stays free of it.
//!
//! Exit codes: 0 done, 2 library missing, 3 no initialisation, 4 unknown voice, 5 synthesis
//! failed, 6 bad input; the reason is on standard error.

mod ffi;

use std::io::{Read as _, Write as _};
use std::process::ExitCode;

use fapstream::speech::espeak::{HELPER_MAGIC, HelperExit};

fn fail(code: HelperExit, why: &str) -> ExitCode {
    eprintln!("{why}");
    ExitCode::from(code as u8)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // Never unloaded: espeak-ng's own thread may still run when this process exits.
    let lib: &'static libloading::Library = match ffi::load() {
        Ok(l) => Box::leak(Box::new(l)),
        Err(reason) => return fail(HelperExit::Missing, &reason),
    };
    if args.first().map(String::as_str) == Some("--check") {
        return ExitCode::SUCCESS;
    }
    let [voice] = args.as_slice() else {
        return fail(HelperExit::Input, "usage: fapstream-espeak VOICE < TEXT");
    };
    let mut text = String::new();
    if let Err(e) = std::io::stdin().read_to_string(&mut text) {
        return fail(HelperExit::Input, &format!("reading the text: {e}"));
    }
    let out = match ffi::synthesise(lib, &text, voice) {
        Ok(o) => o,
        Err((code, why)) => return fail(code, &why),
    };
    let mut s = format!("{HELPER_MAGIC}\nrate {}\n", out.audio.rate);
    for (t, name) in &out.phonemes {
        s.push_str(&format!("phoneme {t} {name}\n"));
    }
    for t in &out.words {
        s.push_str(&format!("word {t}\n"));
    }
    for w in ffi::word_phonemes(lib, &text) {
        s.push_str(&format!("wordphonemes {}\n", w.join(" ")));
    }
    let wav = out.audio.to_wav_bytes();
    s.push_str(&format!("wav {}\n", wav.len()));
    let mut stdout = std::io::stdout().lock();
    if stdout
        .write_all(s.as_bytes())
        .and_then(|()| stdout.write_all(&wav))
        .and_then(|()| stdout.flush())
        .is_err()
    {
        return fail(HelperExit::Input, "writing standard output");
    }
    // No espeak_Terminate: the process ends here and takes espeak-ng's state and thread
    // with it (terminating is where the library can hang).
    ExitCode::SUCCESS
}
