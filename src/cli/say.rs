//! `fapstream say`: a talking head. Text (through espeak-ng), a `.pho` file or Rhubarb mouth
//! cues become a phoneme timeline; its mouth (visemes, FAP 1 and the jaw/lip/tongue FAPs)
//! is laid over the performer's expression (`--expression`, held while it speaks) and
//! streamed to the sinks; the WAV is written, and the lip-sync offset measured against its
//! samples is reported (`--json`: on stdout with the engine's summary).
//!
//! With `--control ADDR` the control port also takes
//! `{"cmd":"say","text":"...","voice":"en","interrupt":false}`: queued after the current
//! sentence, or replacing it with `"interrupt": true`.

#[path = "say_args.rs"]
mod args;
#[path = "say_report.rs"]
mod report;

pub use args::Args;

use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, bail};
use fapstream::engine::{ControlServer, Controller, Performer, Pipeline, Repertoire};
use fapstream::fap::ExtractOptions;
use fapstream::model::Style;
use fapstream::speech::input::{SayInput, held_clip, load_table};
use fapstream::speech::measure::builtin_table;
use fapstream::speech::mouth::{Mouth, MouthParams};
use fapstream::speech::port::SayPort;
use fapstream::speech::sync::lip_sync;
use fapstream::speech::talking::Talking;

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
