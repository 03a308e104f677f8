//! `fapstream eval`: runs the evaluation protocols (method note §6) on a dataset and prints a
//! table, or one JSON object with `--json`.

use std::path::PathBuf;

use anyhow::Context as _;
use fapstream::face::Dataset;
use fapstream::model::eval::{self, EvalOptions};
use indicatif::{ProgressBar, ProgressStyle};

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset directory (default: the built-in face with its default options).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// How to fit the model in every protocol.
    #[command(flatten)]
    pub fit: super::fit_args::FitArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let data = match &args.data {
        Some(dir) => {
            Dataset::load(dir).with_context(|| format!("loading the dataset {}", dir.display()))?
        }
        None => builtin()?,
    };
    let opts = EvalOptions {
        fit: args.fit.config()?,
        ..EvalOptions::default()
    };
    let bar = ProgressBar::new(eval::steps(&data) as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message("training reconstruction");
    let report = eval::run(&data, &opts, &mut |done, _, what| {
        bar.set_position(done as u64);
        bar.set_message(what.to_string());
    });
    bar.finish_and_clear();
    let report = report.context("evaluation failed")?;
    if args.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_table());
    }
    Ok(())
}

/// The built-in face with its default options.
fn builtin() -> anyhow::Result<Dataset> {
    use fapstream::face::builtin::{BuiltinOptions, try_dataset};
    try_dataset(&BuiltinOptions::default()).context("building the built-in face")
}
