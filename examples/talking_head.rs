//! A talking head: a sentence through espeak-ng becomes visemes and mouth FAPs, laid over a
//! smile that keeps the upper face and the lip corners, streamed at 25 frames per second to
//! a `.fap` recording in Xface's profile (any `--to` address works the same way:
//! docs/speech.md).
//!
//! **Needs espeak-ng** (`apt-get install espeak-ng`) and fapstream's helper program
//! `fapstream-espeak`, which cargo builds beside the examples (`cargo build --release`
//! first, or set `FAPSTREAM_ESPEAK`). Run: `cargo run --release --example talking_head`.

use std::sync::Arc;
use std::time::Duration;

use fapstream::engine::{ClipSpec, Controller, EngineConfig, Performer, Pipeline, Repertoire};
use fapstream::fap::ExtractOptions;
use fapstream::model::Style;
use fapstream::speech::espeak;
use fapstream::speech::measure::builtin_table;
use fapstream::speech::mouth::{Mouth, MouthParams};
use fapstream::speech::talking::Talking;

fn main() -> anyhow::Result<()> {
    let utterance = espeak::synthesise("Hello, I am a talking head", "en")?;
    let mouth = Mouth::new(&utterance, builtin_table(0)?, MouthParams::default());
    println!(
        "espeak-ng: {} phones over {:.0} ms",
        utterance.phones.len(),
        utterance.duration_ms()
    );

    // The built-in face with 3 people, and the model fitted on it (as `fapstream demo` does).
    let model = fapstream::demo::fit_builtin(3, &mut |_| {})?;
    let style = Style::mean(model.people().len());
    let repertoire = Repertoire::new(Arc::new(model), style, ExtractOptions::default())?;
    let performer = Performer::new(repertoire.stage()?);
    let state = performer.state();
    let fps = 25.0;
    let mut talking = Talking::new(performer, 1000.0 / fps);
    talking.say(mouth);

    let out = std::env::temp_dir().join("fapstream-examples");
    std::fs::create_dir_all(&out)?;
    let to = format!("file://{}?profile=xface", out.join("talk.fap").display());
    let mut cfg = EngineConfig {
        duration: Some(Duration::from_millis(utterance.duration_ms() as u64 + 400)),
        name: "talking_head example".into(),
        ..EngineConfig::default()
    };
    cfg.clock.rate_hz = fps;
    cfg.clock.realtime = false;
    let registry = fapstream::registry::sinks();
    let pipeline = Pipeline::start(
        Box::new(talking),
        &registry,
        std::slice::from_ref(&to),
        &cfg,
    )?;
    let controller = Controller::attach(&pipeline, repertoire, state);
    controller.play(&[ClipSpec {
        ms: utterance.duration_ms() as u64 + 400,
        ..ClipSpec::new("smile")
    }])?;
    let status = pipeline.wait();
    println!("{to}: {} frames", status.sinks[0].sent);
    anyhow::ensure!(status.sinks[0].sent > 0, "no frame was recorded");
    Ok(())
}
