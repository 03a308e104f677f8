//! `fapstream say`'s arguments.

use std::net::SocketAddr;
use std::path::PathBuf;

use fapstream::engine::ClipSpec;

use super::super::args::Fps;
use super::super::run::ClockArgs;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to say (synthesised by espeak-ng); or give --pho or --cues instead.
    pub text: Option<String>,
    /// espeak-ng's voice (`espeak-ng --voices` lists them).
    #[arg(long, default_value = "en")]
    pub voice: String,
    /// An MBROLA .pho file (SAMPA phonemes with durations) instead of text.
    #[arg(long, conflicts_with_all = ["text", "cues"])]
    pub pho: Option<PathBuf>,
    /// Rhubarb Lip Sync mouth cues (TSV or JSON) for the recorded --audio.
    #[arg(long, conflicts_with = "text", requires = "audio")]
    pub cues: Option<PathBuf>,
    /// The recording that --pho or --cues go with (16-bit PCM WAV).
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// Where the synthesised speech is written as a WAV file.
    #[arg(long, default_value = "say.wav")]
    pub wav: PathBuf,
    /// An expression held while speaking: EXPRESSION[:gamma=1.2,tau=1.5] (its length is the
    /// sentence's).
    #[arg(long, value_parser = ClipSpec::parse)]
    pub expression: Option<ClipSpec>,
    /// Sink addresses (repeatable), as for `stream --to`; `file://talk.fap?profile=xface`
    /// writes FAP 1 as Xface and Greta read it.
    #[arg(long = "to", required = true)]
    pub to: Vec<String>,
    /// Frames per second, a whole number 1..=10000.
    #[arg(long, default_value = "25", value_parser = super::super::args::fps)]
    pub fps: Fps,
    /// The device's playout delay: the audio (and the mouth) start this long after the
    /// stream (ms); also the expression's ease-in, so the face is set when the words begin.
    #[arg(long, default_value_t = 200)]
    pub lead_ms: u64,
    /// This head's viseme table (TOML, a table per viseme: jaw, upper, lower, stretch, push,
    /// tongue_raise, tongue_thrust in FAPU) over the one measured on the built-in face.
    #[arg(long)]
    pub visemes: Option<PathBuf>,
    /// Serve the JSON control protocol (with `say`) here; the stream then runs until Ctrl-C
    /// or `stop`.
    #[arg(long, value_parser = super::super::args::socket_addr)]
    pub control: Option<SocketAddr>,
    /// A model file (from `fapstream train`); without it the built-in face is fitted.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// People of the built-in face to fit when no --model is given.
    #[arg(long, default_value_t = 6)]
    pub people: usize,
    /// Do not play the speech through the system's audio (played when fapstream is built
    /// with the `audio` feature and an output device exists).
    #[arg(long)]
    pub mute: bool,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
}
