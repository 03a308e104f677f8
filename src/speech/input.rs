//! What `fapstream say` speaks, from the command's inputs: text through espeak-ng, an MBROLA
//! `.pho` file or Rhubarb mouth cues, with the recording they go with; a head's own viseme
//! table over the built-in one; and the expression clip held while the sentence lasts. Every
//! error names the file and the input it came from.

use std::path::{Path, PathBuf};

use super::cues::{CuesError, parse_cues};
use super::espeak::{self, EspeakError};
use super::mouth::MouthTable;
use super::pho::{PhoError, parse_pho};
use super::table_file::{TableFileError, parse_table};
use super::timeline::Utterance;
use super::wav::{Audio, WavError};
use crate::engine::ClipSpec;

/// Where an utterance comes from (the inputs of `fapstream say`).
#[derive(Clone, Debug, Default)]
pub struct SayInput {
    /// Text to synthesise through espeak-ng.
    pub text: Option<String>,
    /// espeak-ng's voice for `text`.
    pub voice: String,
    /// An MBROLA `.pho` file (instead of text).
    pub pho: Option<PathBuf>,
    /// Rhubarb Lip Sync mouth cues, TSV or JSON (instead of text).
    pub cues: Option<PathBuf>,
    /// The recording that `pho` or `cues` go with (16-bit PCM WAV).
    pub audio: Option<PathBuf>,
}

/// Why an utterance or a viseme table could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// Neither text nor a timing file was given.
    #[error("say what? give TEXT, --pho FILE.pho or --cues FILE --audio FILE.wav")]
    Nothing,
    /// A file could not be read.
    #[error("reading {path}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A `.pho` file is malformed.
    #[error("--pho {path}")]
    Pho {
        /// The file.
        path: String,
        /// What is wrong, with its line.
        #[source]
        source: PhoError,
    },
    /// A cues file is malformed.
    #[error("--cues {path}")]
    Cues {
        /// The file.
        path: String,
        /// What is wrong.
        #[source]
        source: CuesError,
    },
    /// A viseme table is malformed.
    #[error("--visemes {path}")]
    Table {
        /// The file.
        path: String,
        /// What is wrong.
        #[source]
        source: TableFileError,
    },
    /// espeak-ng could not speak the text.
    #[error(transparent)]
    Espeak(#[from] EspeakError),
    /// The recording could not be read.
    #[error(transparent)]
    Wav(#[from] WavError),
}

fn read(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|source| InputError::Read {
        path: path.display().to_string(),
        source,
    })
}

impl SayInput {
    /// The utterance these inputs describe, with its audio (espeak-ng's, or the recording).
    pub fn utterance(&self) -> Result<Utterance, InputError> {
        let shown = |p: &Path| p.display().to_string();
        let mut u = if let Some(p) = &self.pho {
            parse_pho(&read(p)?).map_err(|source| InputError::Pho {
                path: shown(p),
                source,
            })?
        } else if let Some(p) = &self.cues {
            parse_cues(&read(p)?).map_err(|source| InputError::Cues {
                path: shown(p),
                source,
            })?
        } else if let Some(text) = &self.text {
            espeak::synthesise(text, &self.voice)?
        } else {
            return Err(InputError::Nothing);
        };
        if let Some(a) = &self.audio {
            u.audio = Some(Audio::read_wav(a)?);
        }
        Ok(u)
    }
}

/// `base` with the visemes a head's table file at `path` gives replacing its own.
pub fn load_table(path: &Path, base: &MouthTable) -> Result<MouthTable, InputError> {
    parse_table(&read(path)?, base).map_err(|source| InputError::Table {
        path: path.display().to_string(),
        source,
    })
}

/// The expression clip `spec` held over `speech_ms` of speech starting `lead_ms` in: it eases
/// in over the lead (so the face is set when the words begin) and out over 300 ms after.
pub fn held_clip(spec: &ClipSpec, lead_ms: u64, speech_ms: f64) -> ClipSpec {
    let mut c = spec.clone();
    c.ease_in_ms = lead_ms.max(1);
    c.ease_out_ms = 300;
    c.hold_ms = speech_ms.ceil() as u64;
    c.ms = c.ease_in_ms + c.hold_ms + c.ease_out_ms;
    c
}
