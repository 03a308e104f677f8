//! Talking heads: speech to visemes, blended with the expression, in sync with the audio.
//!
//! ```text
//! text --espeak-ng (espeak)--+                         +--> FAP 1 (viseme, blend)
//! .pho (pho) ----------------+--> Utterance --> Mouth -+--> jaw/lip/tongue FAPs
//! Rhubarb cues (cues) + WAV -+   (timeline)    (mouth:        |
//!                                               coarticulation) v
//!                         Performer frame --> Talking (talking: blend_speech) --> clock
//! ```
//!
//! - [`viseme`]: the one table from espeak-ng, SAMPA and Rhubarb phonemes to MPEG-4's 15
//!   visemes.
//! - [`timeline`]: [`Utterance`](timeline::Utterance), timed phones with their visemes, word onsets and audio.
//! - [`espeak`]: text through espeak-ng's library, loaded at run time; each phoneme's time is
//!   its position in the audio synthesised.
//! - [`pho`] and [`cues`]: MBROLA `.pho` files and Rhubarb Lip Sync mouth cues.
//! - [`wav`]: 16-bit PCM WAV, written and read.
//! - [`measure`]: the viseme table measured on the built-in face through the FAP layer.
//! - [`table_file`]: a viseme table given for a head, over the measured one.
//! - [`mouth`]: viseme shapes as FAPs and the coarticulation blend.
//! - [`talking`]: the [`FrameSource`](crate::engine::FrameSource) combinator that lays the
//!   mouth over the performer's expression, by one documented rule.
//! - `playback` (cargo feature `audio`): the audio through the system's output device, its
//!   start aligned with the stream's clock and the device's announced playout delay.
//! - [`port`]: `say` on the control port, queued or interrupting.
//! - [`sync`]: the lip-sync offset, word by word, from the WAV's samples and the FAPs sent.
//!
//! `docs/speech.md` documents the command and the figures.

pub mod cues;
pub mod espeak;
pub mod input;
pub mod measure;
pub mod mouth;
pub mod pho;
#[cfg(feature = "audio")]
pub mod playback;
pub mod port;
pub mod sync;
pub mod table_file;
pub mod talking;
pub mod timeline;
pub mod viseme;
pub mod wav;
