//! A destination of your own: a sink that draws the jaw opening of each frame as a bar on the
//! terminal. It implements `SinkIo` (open, frame, finish), is made by a `SinkFactory` for its
//! own address scheme (`bars://`), and is registered beside the built-in ones, so the clock,
//! the performer and the pipeline drive it like any link (docs/link.md, "Adding a sink").
//!
//! Needs nothing but the checkout. Run: `cargo run --release --example custom_sink`.

use std::sync::Arc;
use std::time::Duration;

use fapstream::engine::{ClipSpec, EngineConfig, Pipeline, Repertoire};
use fapstream::fap::ExtractOptions;
use fapstream::model::Style;
use fapstream::sink::{
    Address, OutFrame, Sink, SinkBase, SinkError, SinkFactory, SinkIo, StatsRecorder, StreamInfo,
};

/// Prints every `every`-th frame's FAP 3 (open_jaw) as a bar.
struct Bars {
    address: String,
    every: u64,
    stats: Option<StatsRecorder>,
}

impl SinkIo for Bars {
    type Event = ();

    fn address(&self) -> &str {
        &self.address
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        println!(
            "{}: {} at {} frames/s",
            self.address, stream.name, stream.rate_hz
        );
        self.stats = Some(stats.clone());
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        if frame.tick.is_multiple_of(self.every) {
            let jaw = frame.values.get(3).unwrap_or(0);
            let bar = "#".repeat((jaw.max(0) / 10) as usize);
            println!(
                "{:6.2} s  open_jaw {jaw:4} {bar}",
                frame.timestamp_us as f64 / 1e6
            );
        }
        if let Some(s) = &self.stats {
            s.frame_sent(frame.key_frame);
        }
    }

    async fn finish(&mut self) {
        println!("{}: done", self.address);
    }
}

/// Makes `bars://NAME?every=N` sinks.
struct BarsFactory;

impl SinkFactory for BarsFactory {
    fn scheme(&self) -> &'static str {
        "bars"
    }

    fn usage(&self) -> &'static str {
        "bars://NAME[?every=N]  the jaw as a bar on the terminal, every N-th frame"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address.expect_keys(&["every"])?;
        let every = address.param::<u64>("every")?.unwrap_or(5).max(1);
        Ok(SinkBase::boxed(Bars {
            address: address.as_str().to_string(),
            every,
            stats: None,
        }))
    }
}

fn main() -> anyhow::Result<()> {
    // The built-in face with 3 people, and the model fitted on it (as `fapstream demo` does).
    let model = fapstream::demo::fit_builtin(3, &mut |_| {})?;
    let style = Style::mean(model.people().len());
    let repertoire = Repertoire::new(Arc::new(model), style, ExtractOptions::default())?;

    let mut registry = fapstream::registry::sinks();
    registry.register(Box::new(BarsFactory));
    let mut cfg = EngineConfig {
        duration: Some(Duration::from_millis(1800)),
        name: "custom_sink example".into(),
        ..EngineConfig::default()
    };
    cfg.clock.rate_hz = 50.0;
    cfg.clock.realtime = false;
    let (pipeline, controller) = Pipeline::perform(
        repertoire,
        &registry,
        &["bars://terminal?every=5".to_string()],
        &cfg,
    )?;
    controller.play(&[ClipSpec::new("smile")])?;
    let status = pipeline.wait();
    println!("frames the sink took: {}", status.sinks[0].sent);
    anyhow::ensure!(status.sinks[0].sent > 0, "the sink took no frame");
    Ok(())
}
