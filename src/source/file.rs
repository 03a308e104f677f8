//! `file://PATH.fap` and `file://PATH.fba`: a recording read whole at open and played at its
//! own rate on the clock thread (resampled when the clock runs at another rate), ending after
//! its last frame. Masked-off FAPs hold their last value (`FapFile::held`), so every frame
//! carries the full state, as a live source's do.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

use fapstream_protocol::FapValues;

use super::status::{SourceCounters, bump};
use super::{Opened, Source, SourceError, SourceFactory, SourceHandle};
use crate::engine::{FrameSource, PackedRecording, PerformerCommand};
use crate::fap::fba::decode_fba;
use crate::fap::text::read_fap_file;
use crate::sink::Address;

/// The `file` scheme.
#[derive(Debug, Default, Clone, Copy)]
pub struct FileSourceFactory;

impl SourceFactory for FileSourceFactory {
    fn scheme(&self) -> &'static str {
        "file"
    }

    fn usage(&self) -> &'static str {
        "file://PATH.fap | file://PATH.fba: a recording, played at its frame rate"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError> {
        address.expect_keys(&[])?;
        let path = PathBuf::from(address.target());
        let fba = match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("fap") => false,
            Some(e) if e.eq_ignore_ascii_case("fba") => true,
            _ => {
                return Err(address
                    .bad_value("target", address.target(), "expected a .fap or .fba file")
                    .into());
            }
        };
        Ok(Box::new(FileSource {
            address: address.as_str().to_string(),
            path,
            fba,
        }))
    }
}

/// A recording by address, not yet read.
#[derive(Debug)]
pub struct FileSource {
    address: String,
    path: PathBuf,
    fba: bool,
}

/// A recording read into memory: its frames (held) and what the reader had to say.
#[derive(Debug)]
pub struct Recording {
    /// The frames, delta-packed.
    pub frames: PackedRecording,
    /// Frames the decoder could not read (an `.fba` stream cut short: 1, the rest is lost).
    pub rejected: u64,
    /// The tolerant reader's warnings or the decoder's error, if any.
    pub note: Option<String>,
}

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file could not be read.
    #[error("reading {path}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The `.fba` stream's header could not be decoded.
    #[error("decoding {path}")]
    Fba {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: crate::fap::fba::FbaError,
    },
    /// The `.fap` file could not be parsed.
    #[error("reading {path}")]
    Fap {
        /// The file.
        path: String,
        /// The cause (it names the line and field).
        #[source]
        source: crate::fap::text::FapReadError,
    },
    /// The file's frame rate is not a positive number.
    #[error("{path}")]
    Rate {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: crate::engine::FrameRateError,
    },
}

/// Reads `path` (`.fba` when `fba`, else `.fap`) into held frames: every frame carries the
/// full state (a FAP a frame does not set keeps its last value, [`FapValues::hold`]), folded
/// frame by frame into the delta-packed recording, so the full frames are never all in
/// memory at once.
pub fn read_recording(path: &Path, fba: bool) -> Result<Recording, RecordingError> {
    let shown = || path.display().to_string();
    let rate = |source| RecordingError::Rate {
        path: shown(),
        source,
    };
    if fba {
        let bytes = std::fs::read(path).map_err(|source| RecordingError::Read {
            path: shown(),
            source,
        })?;
        let stream = decode_fba(&bytes).map_err(|source| RecordingError::Fba {
            path: shown(),
            source,
        })?;
        let note = stream.error.as_ref().map(|e| {
            format!(
                "decoding stopped early ({e}); {} frames before it",
                stream.frames.len()
            )
        });
        let frames =
            PackedRecording::from_frames(stream.frames.iter().map(|f| &f.values), stream.fps)
                .map_err(rate)?;
        return Ok(Recording {
            frames,
            rejected: u64::from(note.is_some()),
            note,
        });
    }
    let outcome = read_fap_file(path).map_err(|source| RecordingError::Fap {
        path: shown(),
        source,
    })?;
    let note = (!outcome.warnings.is_empty()).then(|| {
        format!(
            "{} warning(s) from the tolerant reader: {}",
            outcome.warnings.len(),
            outcome.warning_codes().join(", ")
        )
    });
    let mut frames = PackedRecording::new(outcome.file.header.fps).map_err(rate)?;
    let mut state = FapValues::default();
    for v in outcome.file.values() {
        state.hold(v);
        frames.push(&state);
    }
    frames.shrink_to_fit();
    Ok(Recording {
        frames,
        rejected: 0,
        note,
    })
}

impl Source for FileSource {
    fn address(&self) -> &str {
        &self.address
    }

    fn open(self: Box<Self>) -> Result<Opened, SourceError> {
        let recording =
            read_recording(&self.path, self.fba).map_err(|e| SourceError::Recording {
                address: self.address.clone(),
                reason: crate::error_text::chain(&e),
            })?;
        let frames = recording.frames;
        if frames.is_empty() {
            return Err(SourceError::Recording {
                address: self.address.clone(),
                reason: format!("{}: no frames", self.path.display()),
            });
        }
        let counters = Arc::new(SourceCounters::default());
        let n = frames.len() as u64;
        counters.received.store(n + recording.rejected, Relaxed);
        counters.decoded.store(n, Relaxed);
        counters.frames.store(n, Relaxed);
        counters.malformed.store(recording.rejected, Relaxed);
        counters.running.store(true, Relaxed);
        counters.set_sender(self.path.display().to_string());
        if let Some(note) = recording.note {
            counters.note(note);
        }
        let rate_hz = Some(frames.fps());
        let feed = RecordingFeed {
            frames,
            counters: counters.clone(),
            last: None,
        };
        let handle = SourceHandle::new(
            &self.address,
            counters,
            Arc::new(AtomicBool::new(false)),
            None,
        );
        Ok(Opened {
            feed: Box::new(feed),
            handle,
            rate_hz,
        })
    }
}

/// The recording on the clock thread, counting what the clock took.
struct RecordingFeed {
    frames: PackedRecording,
    counters: Arc<SourceCounters>,
    /// The index of the last frame shown (a clock faster than the file repeats frames).
    last: Option<u64>,
}

impl FrameSource for RecordingFeed {
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool {
        if !self.frames.frame(now_ns, out) {
            self.counters.running.store(false, Relaxed);
            return false;
        }
        let index = (now_ns as f64 * self.frames.fps() / 1e9 + 1e-6) as u64;
        if self.last != Some(index) {
            self.last = Some(index);
            bump(&self.counters.taken);
            bump(&self.counters.handed_over);
        } else {
            bump(&self.counters.repeated_ticks);
        }
        true
    }

    fn command(&mut self, cmd: PerformerCommand, now_ns: u64) {
        let _ = (cmd, now_ns);
    }
}
