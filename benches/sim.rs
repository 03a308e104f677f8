//! How many simulated heads one core carries at 100 Hz: each head is a full trial (frames
//! synthesised from the built-in model through `ModelFapSource`, encoded by the protocol
//! crate, sent through the simulated link with its faults, decoded and applied by the device
//! core, servos integrated at 1 kHz, Telemetry back through the return link), run in virtual
//! time on one thread. Heads per core = simulated seconds / wall seconds.
//!
//! `cargo bench --bench sim` (release). `FAPSTREAM_BENCH_SECS` sets the simulated seconds per
//! head (default 10).

use std::hint::black_box;
use std::time::Instant;

use fapstream::engine::ModelFapSource;
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::fap::ExtractOptions;
use fapstream::fap::FapValues;
use fapstream::head::Profile;
use fapstream::model::{FaceModel, FitConfig, Style};
use fapstream::sim::link::LinkSpec;
use fapstream::sim::trial::{TrialConfig, run_trial};

fn profile(name: &str) -> Profile {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/heads")
        .join(name);
    Profile::load(&path, &fapstream::fap::number_by_name).expect("profile")
}

fn main() {
    let secs: u64 = std::env::var("FAPSTREAM_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let t = Instant::now();
    let data = builtin::try_dataset(&BuiltinOptions {
        people: 4,
        ..Default::default()
    })
    .expect("built-in face");
    let model = FaceModel::fit(&data, &FitConfig::default()).expect("fit");
    let smile = model.require_expression("smile").expect("smile");
    let style = Style::from_weights(&model, None, None, 1.0, 1.0).expect("style");
    let mut source =
        ModelFapSource::new(&model, smile, &style, ExtractOptions::default()).expect("source");
    println!(
        "model fitted in {:.1} s (not counted)",
        t.elapsed().as_secs_f64()
    );

    // Synthesis alone, for scale.
    let t = Instant::now();
    let mut v = FapValues::default();
    for i in 0..10_000 {
        source.frame(f64::from(i) * 0.01, &mut v).expect("frame");
        black_box(&v);
    }
    let synth_us = t.elapsed().as_secs_f64() * 1e6 / 10_000.0;
    println!("synthesis + extraction: {synth_us:.2} us per frame");

    for (head, link) in [
        (
            "head12.toml",
            "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s",
        ),
        ("head12.toml", ""),
        (
            "head12.toml",
            "can=fd,bitrate=1M,data_bitrate=5M,loss=0.01,ber=1e-5",
        ),
        (
            "head3.toml",
            "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s",
        ),
    ] {
        let p = profile(head);
        let config = TrialConfig {
            link: LinkSpec::parse(link).expect("link"),
            duration_us: secs * 1_000_000,
            fps: 100,
            seed: 1,
            trace_interval_us: 0,
        };
        let mut best = f64::INFINITY;
        let mut applied = 0;
        for _ in 0..3 {
            let t = Instant::now();
            let mut frames = |t_us: u64| {
                let mut v = FapValues::default();
                let theta = std::f64::consts::TAU * (t_us % 2_000_000) as f64 / 2e6;
                source.frame(theta, &mut v).map_err(|e| e.to_string())?;
                Ok(v)
            };
            let r = run_trial(&p, &config, &mut frames).expect("trial");
            best = best.min(t.elapsed().as_secs_f64());
            applied = r.summary.frames_applied;
        }
        println!(
            "{head} over {:?}: {secs} s simulated in {:.1} ms ({applied} frames applied) -> one core carries {:.0} heads at 100 Hz in real time",
            if link.is_empty() {
                "perfect datagrams"
            } else {
                link
            },
            best * 1e3,
            secs as f64 / best
        );
    }
}
