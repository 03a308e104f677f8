//! A hardware-in-the-loop trial in code: the 12-channel example head
//! (`examples/heads/head12.toml`) behind a faulty 115,200-baud serial link that loses a fifth
//! of its frames and drops out for two seconds, driven by a smile then a surprise, in virtual
//! time. Prints what the head did: frames applied, latency, the watchdog, the return to
//! neutral and back (the same summary as `fapstream trial`, docs/sim.md).
//!
//! Needs nothing but the checkout. Run from the checkout's root:
//! `cargo run --release --example hil_trial`.

use std::path::Path;

use fapstream::engine::{ClipLoop, ClipSpec};
use fapstream::head::Profile;
use fapstream::model::Style;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::trial::{TrialConfig, run_trial};

fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let profile = Profile::load(
        &root.join("examples/heads/head12.toml"),
        &fapstream::fap::number_by_name,
    )?;
    // The built-in face with 3 people, and the model fitted on it (as `fapstream demo` does).
    let model = fapstream::demo::fit_builtin(3, &mut |_| {})?;
    let style = Style::mean(model.people().len());
    let mut clips = ClipLoop::new(
        model,
        style,
        vec![ClipSpec::new("smile"), ClipSpec::new("surprise")],
    )?;
    let config = TrialConfig {
        link: LinkSpec::parse(
            "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s",
        )?,
        duration_us: 10_000_000,
        fps: 100,
        seed: 1,
        trace_interval_us: 0,
    };
    let mut frames = |t_us: u64| clips.frame(t_us).map_err(|e| e.to_string());
    let report = run_trial(&profile, &config, &mut frames)?;
    let s = &report.summary;
    println!("trial of {} over {}:", s.profile, s.link);
    for line in s.text_lines() {
        println!("  {line}");
    }
    anyhow::ensure!(s.frames_applied > 0, "the head applied no frame");
    Ok(())
}
