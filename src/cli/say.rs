//! `fapstream say`: a talking head. Text (through espeak-ng), a `.pho` file or Rhubarb mouth
//! cues become a phoneme timeline; its mouth (visemes, FAP 1 and the jaw/lip/tongue FAPs)
//! is laid over the performer's expression (`--expression`, held while it speaks) and
//! streamed to the sinks; the WAV is written, and the lip-sync offset measured against its
//! samples is reported (`--json`: on stdout with the engine's summary).
//!
//! With `--control ADDR` the control port also takes
//! `{"cmd":"say","text":"...","voice":"en","interrupt":false}`: queued after the current
//! sentence, or replacing it with `"interrupt": true`.

#[path = "say_report.rs"]
mod report;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, bail};
use fapstream::engine::{ClipSpec, ControlServer, Controller, Performer, Pipeline, Repertoire};
use fapstream::fap::ExtractOptions;
use fapstream::model::Style;
use fapstream::speech::input::{SayInput, held_clip, load_table};
use fapstream::speech::measure::builtin_table;
use fapstream::speech::mouth::{Mouth, MouthParams};
use fapstream::speech::port::SayPort;
use fapstream::speech::sync::lip_sync;
use fapstream::speech::talking::Talking;

use super::args::Fps;
use super::run::ClockArgs;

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
    #[arg(long, default_value = "25", value_parser = super::args::fps)]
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
    #[arg(long, value_parser = super::args::socket_addr)]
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

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let plan = super::destinations::check(&args.to)?;
    let u = SayInput {
        text: args.text.clone(),
        voice: args.voice.clone(),
        pho: args.pho.clone(),
        cues: args.cues.clone(),
        audio: args.audio.clone(),
    }
    .utterance()?;
    if u.phones.is_empty() {
        bail!("nothing to say: the timeline has no phonemes");
    }
    let wrote_wav = match (&u.audio, args.audio.is_none()) {
        (Some(a), true) => {
            a.write_wav(&args.wav)?;
            Some(args.wav.display().to_string())
        }
        _ => None,
    };
    let model = super::stream::load_or_fit(args.model.as_deref(), args.people, !args.clock.json)?;
    let style = Style::from_weights(&model, None, None, 1.0, 1.0)?;
    let repertoire = Repertoire::new(Arc::new(model), style, ExtractOptions::default())?;
    let clip = args
        .expression
        .as_ref()
        .map(|e| held_clip(e, args.lead_ms, u.duration_ms()));
    if let Some(c) = &clip {
        repertoire
            .clip(c)
            .with_context(|| format!("--expression {}", c.expression))?;
    }
    let mut table = builtin_table(0)?;
    if let Some(p) = &args.visemes {
        table = load_table(p, &table)?;
    }
    let frame_ms = 1000.0 / args.fps.hz();
    let mouth = Mouth::new(&u, table.clone(), MouthParams::default());
    let lead_ns = args.lead_ms * 1_000_000;
    let run_ms = args.lead_ms as f64 + u.duration_ms() + 400.0;
    let performer = Performer::new(repertoire.stage()?);
    let state = performer.state();
    let (audio_out, played) = super::say_audio::open(args.mute);
    let mut talking = Talking::new(performer, frame_ms)
        .with_lead(lead_ns)
        .with_trace((run_ms / frame_ms) as usize + 16);
    if let Some(tx) = audio_out {
        talking = talking.with_audio_out(tx);
    }
    talking.say(mouth);
    let trace = talking.trace();
    let speaker = talking.speaker();
    let talking_state = talking.state();
    let duration = match args.control {
        Some(_) => None,
        None => Some(Duration::from_millis(run_ms as u64)),
    };
    let cfg = args.clock.config(args.fps.hz(), duration, "fapstream say");
    let mut to = super::destinations::Destinations::open(plan, &Default::default(), None)?;
    let heads = to.attach_heads()?;
    let pipeline = Pipeline::start(Box::new(talking), &to.registry, &to.addresses, &cfg)?;
    super::run::report_thread_setup(&pipeline);
    let controller = Controller::attach(&pipeline, repertoire, state);
    if let Some(c) = clip {
        controller.play(&[c])?;
    }
    let server = match args.control {
        Some(addr) => {
            let port = SayPort {
                speaker,
                table,
                voice: args.voice.clone(),
            };
            let s = ControlServer::bind_with(addr, controller.clone(), port.commands())
                .with_context(|| format!("--control {addr}"))?;
            eprintln!("control: listening on {} (with say)", s.local_addr());
            Some(s)
        }
        None => None,
    };
    let status = super::run::run_until_done(pipeline, || Some(controller.status()));
    if let Some(s) = server {
        s.shutdown();
    }
    heads.finish();
    let samples = trace.lock().map(|t| t.clone()).unwrap_or_default();
    let sync = u.audio.as_ref().map(|a| lip_sync(&u, a, &samples));
    let said = report::Said {
        utterance: &u,
        sync: sync.as_ref(),
        wav: wrote_wav.as_deref(),
        utterances: talking_state.started(),
        audio: played.report(),
    };
    report::print(&args, &status, &said)?;
    super::run::check_device_links(&status, args.clock.one_way)
}
