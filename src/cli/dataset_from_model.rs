//! `fapstream dataset from-model KIND --source DIR ...`: builds a dataset from a real face
//! model, or lists the model's expressions with `--list`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use fapstream::face::import::{self, FromModelOptions, ModelKind};
use fapstream::fap::FapuLengths;
use indicatif::{ProgressBar, ProgressStyle};

/// Arguments of `dataset from-model`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The model: sfm, ict or candide.
    #[arg(value_parser = parse_kind)]
    pub kind: ModelKind,
    /// The model's folder, e.g. ../shared/data/faces/sfm.
    #[arg(long)]
    pub source: PathBuf,
    /// Lists the model's expressions (defaults first) and exits.
    #[arg(long)]
    pub list: bool,
    /// Number of people.
    #[arg(long, default_value_t = 4)]
    pub people: usize,
    /// Comma-separated expressions (default: the model's default set).
    #[arg(long, value_delimiter = ',')]
    pub expressions: Option<Vec<String>>,
    /// Frames per sequence (at least 8).
    #[arg(long, default_value_t = 40)]
    pub frames: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Adds rigid head motion (written as head_pose).
    #[arg(long)]
    pub head_motion: bool,
    /// Capture rate written to the dataset, a whole number of frames per second 1..=10000.
    #[arg(long, default_value = "25", value_parser = crate::cli::args::fps, allow_negative_numbers = true)]
    pub fps: crate::cli::args::Fps,
    /// Spread of identities (1 = the model's own).
    #[arg(long, default_value_t = 1.0)]
    pub identity_scale: f64,
    /// Gaussian noise in mm added to frames after the first.
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Output dataset directory.
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
}

fn parse_kind(s: &str) -> Result<ModelKind, import::UnknownModelKind> {
    s.parse()
}

/// Runs `dataset from-model`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let spinner = ProgressBar::new_spinner().with_message(format!(
        "reading {} model from {}",
        a.kind.as_str(),
        a.source.display()
    ));
    spinner.enable_steady_tick(Duration::from_millis(120));
    let model = import::load_model(a.kind, &a.source, &FapuLengths)
        .with_context(|| format!("reading the {} model", a.kind.as_str()))?;
    spinner.finish_and_clear();
    if a.list {
        let defaults = import::default_expressions(&model);
        println!("default expressions of {}:", a.kind.as_str());
        for d in &defaults {
            println!("  {d}");
        }
        println!("single shapes (also usable as expressions):");
        for s in &model.shapes {
            if !defaults.contains(&s.name) {
                println!("  {}", s.name);
            }
        }
        return Ok(());
    }
    let Some(out) = a.out else {
        anyhow::bail!("--out DIR is required");
    };
    let opts = FromModelOptions {
        people: a.people,
        expressions: a.expressions,
        frames: a.frames,
        seed: a.seed,
        head_motion: a.head_motion,
        fps: a.fps.hz(),
        identity_scale: a.identity_scale,
        noise_mm: a.noise,
    };
    let n_expr = opts
        .expressions
        .as_ref()
        .map(Vec::len)
        .unwrap_or_else(|| import::default_expressions(&model).len());
    let bar = ProgressBar::new((opts.people * n_expr) as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} sequences")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("building");
    let data = import::build_from_model(&model, &opts, |k| bar.set_position(k as u64))?;
    bar.set_message("writing");
    data.save(&out)
        .with_context(|| format!("writing {}", out.display()))?;
    bar.finish_and_clear();
    println!("{}", super::wrote_line(&out, &data, opts.frames));
    Ok(())
}
