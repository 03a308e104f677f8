//! `fapstream train`: fits the generative model on a dataset directory (or the built-in
//! face) and writes a model file.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use fapstream::face::Dataset;
use fapstream::face::builtin::{BuiltinOptions, try_dataset};
use fapstream::model::FaceModel;
use indicatif::{ProgressBar, ProgressStyle};

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset directory (default: the built-in face with default options).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Model file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// How to fit the model.
    #[command(flatten)]
    pub fit: super::fit_args::FitArgs,
}

fn spinner(msg: &str) -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    pb.set_message(msg.to_string());
    pb.enable_steady_tick(Duration::from_millis(120));
    pb
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = args.fit.config()?;
    let start = Instant::now();
    let data = match &args.data {
        Some(dir) => {
            let pb = spinner(&format!("loading {}", dir.display()));
            let d =
                Dataset::load(dir).with_context(|| format!("loading dataset {}", dir.display()));
            pb.finish_and_clear();
            d?
        }
        None => {
            let pb = spinner("building the built-in face");
            let d = try_dataset(&BuiltinOptions::default()).context("building the built-in face");
            pb.finish_and_clear();
            d?
        }
    };
    let loaded = start.elapsed();
    let pb = ProgressBar::new(1);
    pb.set_style(
        ProgressStyle::with_template("fitting {bar:30} {percent}% {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let fit_start = Instant::now();
    let model = FaceModel::fit_with_progress(&data, &cfg, &|_, _| true, &|done, total| {
        pb.set_length(total as u64);
        pb.set_position(done as u64)
    });
    pb.finish_and_clear();
    let model = model.context("fitting the model")?;
    let fitted = fit_start.elapsed();
    let pb = spinner(&format!("writing {}", args.out.display()));
    let saved = model.save(&args.out);
    pb.finish_and_clear();
    saved?;
    let size = std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0);
    let frames: usize = data.sequences.iter().map(|s| s.frames.n_frames()).sum();
    println!(
        "trained on {} people x {} expressions ({} frames, {} vertices) from {}",
        model.people().len(),
        model.expressions().len(),
        frames,
        model.n_vertices(),
        args.data
            .as_ref()
            .map(|d| d.display().to_string())
            .unwrap_or_else(|| "the built-in face".into())
    );
    println!(
        "config: centres {} kernel {} lambda {} side {} embedding {} dims {}",
        cfg.centres,
        cfg.kernel.as_str(),
        cfg.lambda,
        cfg.side.as_str(),
        cfg.embedding.as_str(),
        cfg.motion_dims
            .map(|d| d.to_string())
            .unwrap_or_else(|| "all".into())
    );
    println!(
        "people: {}; expressions: {}",
        model.people().join(", "),
        model.expressions().join(", ")
    );
    println!(
        "wrote {} ({:.1} MB); load {:.2} s, fit {:.3} s",
        args.out.display(),
        size as f64 / 1e6,
        loaded.as_secs_f64(),
        fitted.as_secs_f64()
    );
    Ok(())
}
