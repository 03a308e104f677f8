//! Text to a timed utterance through espeak-ng's library, loaded at run time (`libloading`,
//! a hand-written declaration of the five functions used), so fapstream builds and runs where
//! espeak-ng is absent and [`synthesise`] then says what to install.
//!
//! espeak-ng is initialised in `AUDIO_OUTPUT_SYNCHRONOUS` mode with phoneme events; its synth
//! callback receives the samples and, with them, the phoneme and word events, each with its
//! position in that very audio (`audio_position`, ms). The library keeps global state, so
//! one synthesis runs at a time (a lock), and each call initialises and terminates it: no
//! state outlives the call.

use std::cell::RefCell;
use std::ffi::{CString, c_char, c_int, c_uint, c_void};
use std::sync::Mutex;

use super::timeline::Utterance;
use super::viseme::{PhonemeSet, SILENCE};
use super::wav::Audio;

/// The library file tried first, then the unversioned name.
pub const LIBRARY_NAMES: [&str; 2] = ["libespeak-ng.so.1", "libespeak-ng.so"];

/// What to install when the library is missing.
pub const INSTALL_HINT: &str =
    "install espeak-ng's library (Debian/Ubuntu: apt-get install libespeak-ng1 espeak-ng-data)";

/// Why text could not be synthesised.
#[derive(Debug, thiserror::Error)]
pub enum EspeakError {
    /// The library could not be loaded.
    #[error("espeak-ng is not available ({reason}): {INSTALL_HINT}")]
    Missing {
        /// The loader's message.
        reason: String,
    },
    /// `espeak_Initialize` failed (its data directory is missing?).
    #[error("espeak-ng did not initialise (is espeak-ng-data installed?)")]
    Init,
    /// The voice is unknown to espeak-ng.
    #[error("espeak-ng has no voice {0:?} (espeak-ng --voices lists them)")]
    Voice(String),
    /// The text holds a NUL byte.
    #[error("the text holds a NUL byte")]
    Nul,
    /// `espeak_Synth` returned an error code.
    #[error("espeak_Synth failed with code {0}")]
    Synth(i32),
    /// espeak-ng reported a phoneme the viseme table does not know.
    #[error("espeak-ng phoneme {0:?} is not in the viseme table")]
    Phoneme(String),
}

/// `espeak_EVENT` of `speak_lib.h`.
#[repr(C)]
struct Event {
    kind: c_int,
    unique_identifier: c_uint,
    text_position: c_int,
    length: c_int,
    audio_position: c_int,
    sample: c_int,
    user_data: *mut c_void,
    id: [u8; 8],
}

const EVENT_LIST_TERMINATED: c_int = 0;
const EVENT_WORD: c_int = 1;
const EVENT_PHONEME: c_int = 7;
const AUDIO_OUTPUT_SYNCHRONOUS: c_int = 2;
const INITIALIZE_PHONEME_EVENTS: c_int = 0x0001;
const POS_CHARACTER: c_int = 1;
const CHARS_UTF8: c_uint = 1;
const ENDPAUSE: c_uint = 0x1000;

type SynthCallback = unsafe extern "C" fn(*mut i16, c_int, *mut Event) -> c_int;

/// What the callback gathers.
#[derive(Default)]
struct Collected {
    samples: Vec<i16>,
    phonemes: Vec<(f64, String)>,
    words: Vec<f64>,
}

thread_local! {
    static COLLECTED: RefCell<Option<Collected>> = const { RefCell::new(None) };
}

/// One synthesis at a time: espeak-ng's state is global.
static LOCK: Mutex<()> = Mutex::new(());

unsafe extern "C" fn collect(wav: *mut i16, n: c_int, events: *mut Event) -> c_int {
    COLLECTED.with(|c| {
        let mut guard = c.borrow_mut();
        let Some(out) = guard.as_mut() else { return };
        if !wav.is_null() && n > 0 {
            // SAFETY: espeak-ng hands `n` samples at `wav`, valid for this call.
            out.samples
                .extend_from_slice(unsafe { std::slice::from_raw_parts(wav, n as usize) });
        }
        let mut e = events;
        // SAFETY: the list is terminated by an event of type LIST_TERMINATED.
        while !e.is_null() && unsafe { (*e).kind } != EVENT_LIST_TERMINATED {
            let ev = unsafe { &*e };
            let t = f64::from(ev.audio_position);
            match ev.kind {
                EVENT_PHONEME => {
                    let len = ev.id.iter().position(|&b| b == 0).unwrap_or(8);
                    let name = String::from_utf8_lossy(&ev.id[..len]).into_owned();
                    out.phonemes.push((t, name));
                }
                EVENT_WORD => out.words.push(t),
                _ => {}
            }
            e = unsafe { e.add(1) };
        }
    });
    0
}

/// Whether espeak-ng's library can be loaded here.
pub fn available() -> Result<(), EspeakError> {
    load().map(|_| ())
}

fn load() -> Result<libloading::Library, EspeakError> {
    let mut reason = String::new();
    for name in LIBRARY_NAMES {
        // SAFETY: loading espeak-ng runs no initialisers with preconditions of ours.
        match unsafe { libloading::Library::new(name) } {
            Ok(l) => return Ok(l),
            Err(e) => reason = e.to_string(),
        }
    }
    Err(EspeakError::Missing { reason })
}

/// Synthesises `text` with `voice` (e.g. `en`); returns the utterance with its audio and
/// each phoneme's time in that audio.
pub fn synthesise(text: &str, voice: &str) -> Result<Utterance, EspeakError> {
    let ctext = CString::new(text).map_err(|_| EspeakError::Nul)?;
    let cvoice = CString::new(voice).map_err(|_| EspeakError::Voice(voice.to_string()))?;
    let lib = load()?;
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let sym = |e: libloading::Error| EspeakError::Missing {
        reason: e.to_string(),
    };
    // SAFETY: the signatures are those of speak_lib.h (espeak-ng 1.49 and later).
    let (rate, collected) = unsafe {
        let initialize: libloading::Symbol<
            unsafe extern "C" fn(c_int, c_int, *const c_char, c_int) -> c_int,
        > = lib.get(b"espeak_Initialize\0").map_err(sym)?;
        let set_callback: libloading::Symbol<unsafe extern "C" fn(SynthCallback)> =
            lib.get(b"espeak_SetSynthCallback\0").map_err(sym)?;
        let set_voice: libloading::Symbol<unsafe extern "C" fn(*const c_char) -> c_int> =
            lib.get(b"espeak_SetVoiceByName\0").map_err(sym)?;
        #[allow(clippy::type_complexity)]
        let synth: libloading::Symbol<
            unsafe extern "C" fn(
                *const c_void,
                usize,
                c_uint,
                c_int,
                c_uint,
                c_uint,
                *mut c_uint,
                *mut c_void,
            ) -> c_int,
        > = lib.get(b"espeak_Synth\0").map_err(sym)?;
        let terminate: libloading::Symbol<unsafe extern "C" fn() -> c_int> =
            lib.get(b"espeak_Terminate\0").map_err(sym)?;
        let rate = initialize(
            AUDIO_OUTPUT_SYNCHRONOUS,
            0,
            std::ptr::null(),
            INITIALIZE_PHONEME_EVENTS,
        );
        if rate <= 0 {
            return Err(EspeakError::Init);
        }
        set_callback(collect);
        if set_voice(cvoice.as_ptr()) != 0 {
            terminate();
            return Err(EspeakError::Voice(voice.to_string()));
        }
        COLLECTED.with(|c| *c.borrow_mut() = Some(Collected::default()));
        let bytes = ctext.as_bytes_with_nul();
        let code = synth(
            bytes.as_ptr().cast(),
            bytes.len(),
            0,
            POS_CHARACTER,
            0,
            CHARS_UTF8 | ENDPAUSE,
            std::ptr::null_mut(),
            std::ptr::null_mut(),
        );
        // In synchronous mode espeak_Synth returns with the synthesis done (no
        // espeak_Synchronize: it waits on the playback thread, which can hang after a
        // terminate and re-initialise in one process).
        terminate();
        let collected = COLLECTED
            .with(|c| c.borrow_mut().take())
            .unwrap_or_default();
        if code != 0 {
            return Err(EspeakError::Synth(code));
        }
        (rate as u32, collected)
    };
    build(rate, collected)
}

fn build(rate: u32, c: Collected) -> Result<Utterance, EspeakError> {
    let audio = Audio {
        rate,
        samples: c.samples,
    };
    let end = audio.duration_ms();
    let mut u = Utterance {
        words: c.words,
        ..Utterance::default()
    };
    for (i, (t, name)) in c.phonemes.iter().enumerate() {
        let next = c.phonemes.get(i + 1).map_or(end, |p| p.0).max(*t);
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
