//! `fapstream trial`: a hardware-in-the-loop trial in virtual time. Real FapFrames,
//! synthesised from a model (the built-in face, fitted here, without `--model`), encoded by
//! the protocol crate, sent through a simulated faulty link to a simulated head running the
//! firmware's device core; prints what the head did (`--json` for the summary) and draws
//! commanded and actual positions (`--plot`).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use fapstream::engine::{ClipLoop, ClipSpec};
use fapstream::head::Profile;
use fapstream::model::FaceModel;
use fapstream::sim::link::LinkSpec;
#[cfg(feature = "plot")]
use fapstream::sim::plot;
use fapstream::sim::trial::programme;
use fapstream::sim::trial::{TrialConfig, run_trial};

use super::args::Fps;
use super::style_args::StyleArgs;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The head's calibration profile (TOML), e.g. examples/heads/head12.toml.
    #[arg(long)]
    pub profile: PathBuf,
    /// The simulated link, e.g. "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s".
    #[arg(long, default_value = "")]
    pub link: String,
    /// A model file (`fapstream train`); without it the built-in face is fitted first.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Clips to play in turn, looping, in the grammar of `stream --play`:
    /// EXPRESSION[:ms=1500,hold=0s,ease_in=200ms,ease_out=200ms,gamma=G,tau=T] (repeat the option).
    /// Without it, the default programme: every expression of the model in turn (1500 ms
    /// each, --expression first) in the given style, with gaze, blinks and neck turns laid
    /// over them, so every channel of the head moves.
    #[arg(long = "play", value_parser = ClipSpec::parse)]
    pub play: Vec<ClipSpec>,
    /// Simulated duration, e.g. 10s or 2500ms.
    #[arg(long, default_value = "10s", value_parser = super::args::duration, allow_hyphen_values = true)]
    pub duration: Duration,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Draw commanded and actual position per channel to this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Seed of the link's random choices.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frames per second the host streams, a whole number 1..=10000.
    #[arg(long, default_value = "100", value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: Fps,
    /// People of the built-in face to fit when no --model is given.
    #[arg(long, default_value_t = 4)]
    pub people: usize,
    /// The expression and style (without --play).
    #[command(flatten)]
    pub style: StyleArgs,
    /// The live view in the browser (`--view ADDR`): after the trial (virtual time), its
    /// frames and the head's channels replayed on the page at real time.
    #[command(flatten)]
    pub view: super::view_args::ViewArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let link = LinkSpec::parse(&args.link)?;
    let duration_us = u64::try_from(args.duration.as_micros()).unwrap_or(u64::MAX);
    let profile = Profile::load(&args.profile, &fapstream::fap::number_by_name)?;
    if let Some(path) = &args.plot {
        fapstream::render::check_png_path(path).context("--plot")?;
    }
    #[cfg(not(feature = "plot"))]
    if args.plot.is_some() {
        anyhow::bail!("--plot needs fapstream built with the `plot` cargo feature");
    }

    let t0 = Instant::now();
    let model = match &args.model {
        Some(path) => {
            FaceModel::load(path).with_context(|| format!("loading {}", path.display()))?
        }
        None => fapstream::demo::fit_builtin(args.people, &mut |_| {})?,
    };
    let model_s = t0.elapsed().as_secs_f64();
    let style = args.style.mix.style(&model)?;
    let whole_head = args.play.is_empty();
    let clips = if whole_head {
        model.require_expression(&args.style.expression)?;
        programme::every_expression(model.expressions(), &args.style.expression)
    } else {
        args.play.clone()
    };
    let mut clip_loop = ClipLoop::new(model, style, clips).context("--play")?;
    let mut view = args.view.open_alone()?;
    let mut frames = |t_us: u64| {
        let mut values = clip_loop
            .frame(t_us)
            .map_err(|e| fapstream::error_text::chain(&e))?;
        if whole_head {
            programme::add_gaze_blinks_and_neck(t_us, &mut values);
        }
        view.record_trial_frame(t_us, &values);
        Ok(values)
    };
    let config = TrialConfig {
        link,
        duration_us,
        fps: args.fps.get(),
        seed: args.seed,
        trace_interval_us: u64::from(args.plot.is_some() || args.view.view.is_some()) * 10_000,
    };
    let t1 = Instant::now();
    let report = run_trial(&profile, &config, &mut frames)?;
    let trial_s = t1.elapsed().as_secs_f64();
    #[cfg(feature = "plot")]
    if let Some(path) = &args.plot {
        // Plotters' font table is process-wide: the binary registers the font, once.
        let labels = plot::find_font().is_some_and(|f| plot::register_font_file(&f));
        if !labels {
            eprintln!(
                "note: no font found (install fonts-dejavu-core or set FAPSTREAM_PLOT_FONT); plot has no labels"
            );
        }
        plot::write_png(&report.trace, path, labels)?;
    }
    let s = &report.summary;
    if args.json {
        println!("{}", serde_json::to_string_pretty(s)?);
        view.replay_trial(&report);
        return Ok(());
    }
    let wall = format!("model {model_s:.1} s, trial {trial_s:.2} s of wall time");
    println!("{} ({wall})", s.heading());
    for line in s.text_lines() {
        println!("{line}");
    }
    if let Some(path) = &args.plot {
        println!("plot: {}", path.display());
    }
    view.replay_trial(&report);
    Ok(())
}
