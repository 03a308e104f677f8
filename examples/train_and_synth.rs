//! Trains the model on the built-in face, saves and reloads it, synthesises a smile in a mix
//! of two people's geometry and a third's motion (caricatured, stronger), and writes the
//! smile's FAPs as a `.fap` file any MPEG-4 player reads.
//!
//! Needs nothing but the checkout. Run: `cargo run --release --example train_and_synth`
//! (writes into the system's temporary directory and prints where).

use fapstream::engine::ModelFapSource;
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::fap::text::WriteOptions;
use fapstream::fap::text::{FapFile, write_fap_file};
use fapstream::fap::{ExtractOptions, FapValues};
use fapstream::model::{FaceModel, FitConfig, Style};

fn main() -> anyhow::Result<()> {
    let out = std::env::temp_dir().join("fapstream-examples");
    std::fs::create_dir_all(&out)?;

    // Your own capture would be `fapstream::Dataset::load(dir)?` (docs/data-format.md).
    let data = builtin::try_dataset(&BuiltinOptions {
        people: 4,
        ..Default::default()
    })?;
    let model = FaceModel::fit(&data, &FitConfig::default())?;
    let path = out.join("face.model");
    model.save(&path)?;
    let model = FaceModel::load(&path)?;
    println!(
        "model of {} people x {} expressions saved to {}",
        model.people().len(),
        model.expressions().len(),
        path.display()
    );

    let smile = model.require_expression("smile")?;
    let style = Style::from_weights(
        &model,
        Some(&[("p0".into(), 0.5), ("p1".into(), 0.5)]),
        Some(&[("p2".into(), 1.0)]),
        1.3,  // gamma: caricature the geometry
        1.25, // tau: a stronger smile
    )?;
    // The whole face at the smile's peak (phase pi: neutral -> peak -> neutral over 2 pi).
    let neutral = model.synthesize(smile, &style, 0.0);
    let peak = model.synthesize(smile, &style, std::f64::consts::PI);
    let moved = neutral
        .chunks(3)
        .zip(peak.chunks(3))
        .map(|(a, b)| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    println!("at the peak the face's largest motion is {moved:.1} mm");

    // FAPs at 25 frames per second over one cycle (two seconds).
    let mut source = ModelFapSource::new(&model, smile, &style, ExtractOptions::default())?;
    let frames = 50;
    let mut all = Vec::with_capacity(frames);
    for i in 0..frames {
        let theta = std::f64::consts::TAU * i as f64 / frames as f64;
        let mut values = FapValues::default();
        source.frame(theta, &mut values)?;
        all.push(values);
    }
    let jaw_peak = all.iter().filter_map(|v| v.get(3)).max().unwrap_or(0);
    let fap = out.join("smile.fap");
    let report = write_fap_file(
        &fap,
        &FapFile::from_values("smile", 25.0, all),
        &WriteOptions::default(),
    )?;
    println!(
        "wrote {} frames to {} (open_jaw peaks at {jaw_peak} MNS)",
        report.frames,
        fap.display()
    );
    Ok(())
}
