//! A relay from Greta: subscribes to the ActiveMQ topic Greta publishes its FAP frames on
//! (`greta.FAP`, over STOMP), plays them out at their time on Greta's clock behind a jitter
//! buffer, and records them to a `.fap` file (any other `--to` address works the same way:
//! a serial head, a simulated one, another player).
//!
//! **Needs a broker**: ActiveMQ with a STOMP connector on 127.0.0.1:61613 (docs/players.md says
//! how to add one; `GRETA_STOMP=HOST:PORT` for another), and Greta, or anything else,
//! publishing on the topic. Run: `cargo run --release --example greta_relay` (it relays for
//! ten seconds, then prints what arrived, was held back and released). Without a broker it
//! says it could not connect.

use std::time::Duration;

use fapstream::engine::{EngineConfig, Pipeline};

fn main() -> anyhow::Result<()> {
    let broker = std::env::var("GRETA_STOMP").unwrap_or_else(|_| "127.0.0.1:61613".into());
    let opened = fapstream::registry::sources().open(&format!("greta+stomp://{broker}"))?;
    let out = std::env::temp_dir().join("fapstream-examples");
    std::fs::create_dir_all(&out)?;
    let to = format!("file://{}", out.join("from-greta.fap").display());
    let mut cfg = EngineConfig {
        duration: Some(Duration::from_secs(10)),
        name: "greta_relay example".into(),
        ..EngineConfig::default()
    };
    cfg.clock.rate_hz = opened.rate_hz.unwrap_or(25.0);
    let registry = fapstream::registry::sinks();
    let pipeline = Pipeline::start(opened.feed, &registry, std::slice::from_ref(&to), &cfg)?;
    let status = pipeline.wait();
    let source = opened.handle.stop();
    println!("source: {}", source.status_line());
    println!("{to}: {} frames written", status.sinks[0].sent);
    Ok(())
}
