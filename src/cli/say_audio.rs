//! `fapstream say`'s audio: played through the system's output device when fapstream is
//! built with the `audio` feature and a device exists. The talking source hands each
//! utterance's audio (the sentence, and every `say` of the control port) to the player as it
//! starts, with the instant its sample 0 is due; otherwise the reason is said, and the lip
//! sync stays measured against the WAV's sample positions.

use fapstream::speech::talking::DueAudio;
use serde_json::{Value, json};

/// The audio's fate in one run.
pub enum Played {
    /// Playing (kept alive until the run ends).
    #[cfg(feature = "audio")]
    Playing(fapstream::speech::playback::Playback),
    /// Not played, and why.
    Not(String),
}

impl Played {
    /// The report's `audio` object.
    pub fn report(&self) -> Value {
        match self {
            #[cfg(feature = "audio")]
            Played::Playing(p) => json!({
                "played": true,
                "device_delay_ms": p.device_delay_ms(),
                "device_rate_hz": p.device_rate(),
                "device_channels": p.device_channels(),
                "device_format": p.device_format(),
                "frames_written": p.frames_written(),
                "utterances_played": p.clips(),
                "start_error_ms": p.start_error_ms(),
            }),
            Played::Not(why) => json!({ "played": false, "reason": why }),
        }
    }
}

/// Opens the output device (unless `mute`): the channel the talking source hands the audio
/// to, and the player; or no channel and the reason, said on standard error.
pub fn open(mute: bool) -> (Option<crossbeam_channel::Sender<DueAudio>>, Played) {
    let (tx, rx) = crossbeam_channel::bounded(8);
    let why = if mute {
        "--mute".to_string()
    } else {
        match play(rx) {
            Ok(p) => return (Some(tx), p),
            Err(e) => e,
        }
    };
    if !mute {
        eprintln!(
            "audio: not played ({why}); the lip sync is measured against the WAV's sample positions"
        );
    }
    (None, Played::Not(why))
}

#[cfg(feature = "audio")]
fn play(rx: crossbeam_channel::Receiver<DueAudio>) -> Result<Played, String> {
    fapstream::speech::playback::Playback::start(rx)
        .map(Played::Playing)
        .map_err(|e| e.to_string())
}

#[cfg(not(feature = "audio"))]
fn play(_: crossbeam_channel::Receiver<DueAudio>) -> Result<Played, String> {
    Err("fapstream was built without the `audio` feature".to_string())
}
