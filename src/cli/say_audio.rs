//! `fapstream say`'s audio: played through the system's output device when fapstream is
//! built with the `audio` feature and a device exists, its sample 0 at the instant the
//! talking source says it is due; otherwise the reason, and the lip sync stays measured
//! against the WAV's sample positions.

use std::time::{Duration, Instant};

use fapstream::speech::talking::TalkingState;
use fapstream::speech::wav::Audio;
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
                "frames_written": p.frames_written(),
            }),
            Played::Not(why) => json!({ "played": false, "reason": why }),
        }
    }
}

/// Waits (up to 2 s) for the first utterance to start, then plays `audio` from the instant
/// its sample 0 is due. `mute` or a missing device or feature: not played, with the reason
/// said on standard error.
pub fn start(audio: Option<&Audio>, state: &TalkingState, mute: bool) -> Played {
    let why = if mute {
        "--mute".to_string()
    } else if let Some(a) = audio {
        match due(state) {
            Some(due_ns) => match play(a, due_ns) {
                Ok(p) => return p,
                Err(e) => e,
            },
            None => "the utterance did not start within 2 s".to_string(),
        }
    } else {
        "no audio".to_string()
    };
    if !mute {
        eprintln!(
            "audio: not played ({why}); the lip sync is measured against the WAV's sample positions"
        );
    }
    Played::Not(why)
}

fn due(state: &TalkingState) -> Option<u64> {
    let deadline = Instant::now() + Duration::from_secs(2);
    while Instant::now() < deadline {
        if let Some(d) = state.current_due_ns() {
            return Some(d);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    None
}

#[cfg(feature = "audio")]
fn play(a: &Audio, due_ns: u64) -> Result<Played, String> {
    fapstream::speech::playback::Playback::start(a, due_ns)
        .map(Played::Playing)
        .map_err(|e| e.to_string())
}

#[cfg(not(feature = "audio"))]
fn play(_: &Audio, _: u64) -> Result<Played, String> {
    Err("fapstream was built without the `audio` feature".to_string())
}
