//! `fapstream dataset builtin`: writes the built-in procedural face as a dataset directory.

use std::path::PathBuf;

use anyhow::Context;

use fapstream::face::builtin::{self, BuiltinOptions};

/// Arguments of `fapstream dataset builtin`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of people (p0, p1, ...).
    #[arg(long, default_value_t = 8)]
    pub people: usize,
    /// Frames per sequence (at least 8).
    #[arg(long, default_value_t = 40)]
    pub frames: usize,
    /// Seed of the capture noise, intensity jitter and head motion.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Expressions, comma separated (default: smile,surprise,anger,sadness).
    #[arg(long, value_delimiter = ',')]
    pub expressions: Option<Vec<String>>,
    /// Capture noise (standard deviation, mm) on frames after the first.
    #[arg(long, default_value_t = 0.02)]
    pub noise: f64,
    /// Add rigid head motion (writes a head pose per frame).
    #[arg(long)]
    pub head_motion: bool,
    /// Capture rate, a whole number of frames per second 1..=10000.
    #[arg(long, default_value = "25", value_parser = crate::cli::args::fps, allow_negative_numbers = true)]
    pub fps: crate::cli::args::Fps,
    /// List the built-in expressions and exit.
    #[arg(long)]
    pub list: bool,
    /// Output dataset directory.
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
}

/// Runs `fapstream dataset builtin`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.list {
        for e in builtin::expression_names() {
            println!("{e}");
        }
        return Ok(());
    }
    let Some(out) = args.out else {
        anyhow::bail!("--out DIR is required");
    };
    let mut opts = BuiltinOptions {
        people: args.people,
        frames: args.frames,
        fps: args.fps.hz(),
        noise_mm: args.noise,
        head_motion: args.head_motion,
        seed: args.seed,
        ..BuiltinOptions::default()
    };
    if let Some(e) = args.expressions {
        opts.expressions = e.into_iter().map(|s| s.trim().to_string()).collect();
    }
    let data = builtin::try_dataset(&opts)?;
    data.save(&out)
        .with_context(|| format!("writing dataset to {}", out.display()))?;
    println!("{}", super::wrote_line(&out, &data, opts.frames));
    Ok(())
}
