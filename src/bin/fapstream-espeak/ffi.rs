//! espeak-ng's library, loaded at run time (`libloading`, a hand-written declaration of the
//! five functions used from `speak_lib.h`, espeak-ng 1.49 and later), so nothing needs
//! espeak-ng's headers to build and a machine without it gets a clear message.
//!
//! espeak-ng is initialised in `AUDIO_OUTPUT_SYNCHRONOUS` mode with phoneme events; its synth
//! callback receives the samples and, with them, the phoneme and word events, each with its
//! position in that very audio (`audio_position`, ms). Called once per process.

use std::cell::RefCell;
use std::ffi::{CString, c_char, c_int, c_uint, c_void};

use fapstream::speech::espeak::HelperExit;
use fapstream::speech::wav::Audio;

/// The library file tried first, then the unversioned name.
const LIBRARY_NAMES: [&str; 2] = ["libespeak-ng.so.1", "libespeak-ng.so"];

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

/// What the callback gathers: the audio, the phonemes (time ms, name) and word onsets (ms).
#[derive(Default)]
pub struct Collected {
    /// The audio synthesised.
    pub audio: Audio,
    /// Each phoneme event: its time in the audio (ms) and espeak-ng's name.
    pub phonemes: Vec<(f64, String)>,
    /// Each word event's time in the audio (ms).
    pub words: Vec<f64>,
}

thread_local! {
    static COLLECTED: RefCell<Option<Collected>> = const { RefCell::new(None) };
}

unsafe extern "C" fn collect(wav: *mut i16, n: c_int, events: *mut Event) -> c_int {
    COLLECTED.with(|c| {
        let mut guard = c.borrow_mut();
        let Some(out) = guard.as_mut() else { return };
        if !wav.is_null() && n > 0 {
            // SAFETY: espeak-ng hands `n` samples at `wav`, valid for this call.
            out.audio
                .samples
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

/// Loads the library, or says why not.
pub fn load() -> Result<libloading::Library, String> {
    let mut reason = String::new();
    for name in LIBRARY_NAMES {
        // SAFETY: loading espeak-ng runs no initialisers with preconditions of ours.
        match unsafe { libloading::Library::new(name) } {
            Ok(l) => return Ok(l),
            Err(e) => reason = e.to_string(),
        }
    }
    Err(reason)
}

/// The words of `text` as espeak-ng's translator divides them (`espeak_TextToPhonemes`,
/// after [`synthesise`] set the voice), each its phoneme names (stress marks dropped); empty
/// when the library lacks the function. The phoneme events carry no word boundaries and the
/// word events' audio positions fall up to a phoneme early, so these give each word its first
/// phoneme event.
pub fn word_phonemes(lib: &libloading::Library, text: &str) -> Vec<Vec<String>> {
    let Ok(ctext) = CString::new(text) else {
        return Vec::new();
    };
    // SAFETY: the signature is that of speak_lib.h (revision 10 and later); the library is
    // initialised and the text is a NUL-terminated UTF-8 string that outlives the calls.
    unsafe {
        let Ok(to_phonemes) =
            lib.get::<unsafe extern "C" fn(*mut *const c_void, c_int, c_int) -> *const c_char>(
                b"espeak_TextToPhonemes\0",
            )
        else {
            return Vec::new();
        };
        let mut ptr: *const c_void = ctext.as_ptr().cast();
        let mut words = Vec::new();
        // Phonemes separated by '|' (bits 8-23), words by spaces, one clause per call.
        while !ptr.is_null() {
            let out = to_phonemes(&mut ptr, CHARS_UTF8 as c_int, i32::from(b'|') << 8);
            if out.is_null() {
                break;
            }
            let clause = std::ffi::CStr::from_ptr(out).to_string_lossy().into_owned();
            for word in clause.split_whitespace() {
                let names: Vec<String> = word
                    .split('|')
                    .map(|n| n.trim_start_matches(['\'', ',', '%', '=']).to_string())
                    .filter(|n| !n.is_empty() && !n.starts_with('_'))
                    .collect();
                if !names.is_empty() {
                    words.push(names);
                }
            }
        }
        words
    }
}

/// Synthesises `text` with `voice`; the error is the exit code and the reason.
pub fn synthesise(
    lib: &libloading::Library,
    text: &str,
    voice: &str,
) -> Result<Collected, (HelperExit, String)> {
    let ctext = CString::new(text).map_err(|_| (HelperExit::Input, "NUL in the text".into()))?;
    let cvoice = CString::new(voice).map_err(|_| (HelperExit::Voice, voice.to_string()))?;
    let sym = |e: libloading::Error| (HelperExit::Missing, e.to_string());
    // SAFETY: the signatures are those of speak_lib.h (espeak-ng 1.49 and later).
    unsafe {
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
        let rate = initialize(
            AUDIO_OUTPUT_SYNCHRONOUS,
            0,
            std::ptr::null(),
            INITIALIZE_PHONEME_EVENTS,
        );
        if rate <= 0 {
            return Err((
                HelperExit::Init,
                "espeak_Initialize failed (is espeak-ng-data installed?)".into(),
            ));
        }
        set_callback(collect);
        if set_voice(cvoice.as_ptr()) != 0 {
            return Err((HelperExit::Voice, voice.to_string()));
        }
        COLLECTED.with(|c| *c.borrow_mut() = Some(Collected::default()));
        let bytes = ctext.as_bytes_with_nul();
        // Synchronous: returns with the synthesis done, the callback having had every sample.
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
        let mut collected = COLLECTED
            .with(|c| c.borrow_mut().take())
            .unwrap_or_default();
        if code != 0 {
            return Err((HelperExit::Synth, format!("espeak_Synth returned {code}")));
        }
        collected.audio.rate = rate as u32;
        Ok(collected)
    }
}
