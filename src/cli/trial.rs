//! `fapstream trial`: a hardware-in-the-loop trial in virtual time. Real FapFrames,
//! synthesised from a model (the built-in face, fitted here, without `--model`), encoded by
//! the protocol crate, sent through a simulated faulty link to a simulated head running the
//! firmware's device core; prints what the head did (`--json` for the summary) and draws
//! commanded and actual positions (`--plot`).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use fapstream::engine::{ClipSpec, Performer, PerformerCommand, Repertoire};
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::fap::ExtractOptions;
use fapstream::fap::FapValues;
use fapstream::head::Profile;
use fapstream::model::{FaceModel, FitConfig, Style};
#[cfg(feature = "plot")]
use fapstream::sim::plot;
use fapstream::sim::{LinkSpec, TrialConfig, run_trial};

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
    /// Without it, the --expression in the given style loops (one default clip, 1500 ms).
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
    pub view: super::view::ViewArgs,
}

/// The FAP-name resolver profiles use: the MPEG-4 table's names and aliases.
pub fn fap_by_name(name: &str) -> Option<u8> {
    fapstream::fap::by_name(name).map(|f| f.number)
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let link = LinkSpec::parse(&args.link)?;
    let duration_us = u64::try_from(args.duration.as_micros()).unwrap_or(u64::MAX);
    let profile = Profile::load(&args.profile, &fap_by_name)?;
    let clips: Vec<ClipSpec> = if args.play.is_empty() {
        vec![ClipSpec::new(&args.style.expression)]
    } else {
        args.play.clone()
    };

    let t0 = Instant::now();
    let model = match &args.model {
        Some(path) => {
            FaceModel::load(path).with_context(|| format!("loading {}", path.display()))?
        }
        None => {
            ensure!(args.people >= 2, "--people must be at least 2");
            let data = builtin::try_dataset(&BuiltinOptions {
                people: args.people,
                ..Default::default()
            })
            .context("building the built-in face")?;
            FaceModel::fit(&data, &FitConfig::default()).context("fitting the model")?
        }
    };
    let model_s = t0.elapsed().as_secs_f64();
    let mut clip_loop = ClipLoop::new(model, &args.style, clips)?;
    let mut view = args.view.open_alone()?;
    let mut frames = |t_us: u64| {
        let values = clip_loop.frame(t_us)?;
        view.record_trial_frame(t_us, &values);
        Ok(values)
    };

    let config = TrialConfig {
        link,
        duration_us,
        fps: args.fps.get(),
        seed: args.seed,
        trace_interval_us: if args.plot.is_some() || args.view.view.is_some() {
            10_000
        } else {
            0
        },
    };
    #[cfg(not(feature = "plot"))]
    if args.plot.is_some() {
        anyhow::bail!("--plot needs fapstream built with the `plot` cargo feature");
    }
    let t1 = Instant::now();
    let report = run_trial(&profile, &config, &mut frames)?;
    let trial_s = t1.elapsed().as_secs_f64();
    #[cfg(feature = "plot")]
    if let Some(path) = &args.plot {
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
    println!(
        "trial: {} ({} channels) over {:?}, {} s at {} frames/s, seed {} (model {:.1} s, trial {:.2} s of wall time)",
        s.profile,
        s.channels.len(),
        s.link,
        s.duration_ms / 1e3,
        s.fps,
        s.seed,
        model_s,
        trial_s
    );
    println!(
        "  frames: {} sent, {} dropped at the sender, {} lost, {} lost to disconnects, {} damaged, {} applied ({:.1}/s)",
        s.frames_sent,
        s.frames_dropped_at_sender,
        s.frames_lost,
        s.frames_lost_disconnected,
        s.frames_damaged,
        s.frames_applied,
        s.applied_rate_hz
    );
    println!(
        "  corrupted: {} detected, {} decoded undetected, {} applied; stale applied: {}",
        s.frames_corrupted_detected,
        s.frames_corrupted_decoded,
        s.frames_corrupted_applied,
        s.frames_stale_applied
    );
    println!(
        "  latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; watchdog {} trips ({} ms)",
        s.latency_ms.p50,
        s.latency_ms.p99,
        s.latency_ms.max,
        s.watchdog_trips,
        s.watchdog_timeout_ms
    );
    for o in &s.outages {
        let f = |x: Option<f64>| x.map_or("never".to_string(), |v| format!("{v:.0} ms"));
        println!(
            "  disconnect at {} ms: watchdog after {}, neutral after {} (servos {}), resumed {} after the link returned",
            o.drop_at_ms,
            f(o.watchdog_tripped_after_ms),
            f(o.time_to_neutral_ms),
            f(o.actual_time_to_neutral_ms),
            f(o.resumed_after_ms)
        );
    }
    for c in &s.channels {
        println!(
            "  {:<18} rms error {:6.1}, max {:6.1}",
            c.name, c.rms_error, c.max_error
        );
    }
    if let Some(path) = &args.plot {
        println!("plot: {}", path.display());
    }
    view.replay_trial(&report);
    Ok(())
}

/// The trial's frames: the engine's performer playing the clips in turn, looping, in virtual
/// time, so a clip looks in a trial exactly as `stream --play` performs it (timing, ease
/// ramps, hold, per-clip style).
struct ClipLoop {
    repertoire: Repertoire,
    performer: Performer,
    clips: Vec<ClipSpec>,
}

impl ClipLoop {
    /// Checks every clip against `model` in `style` (the clips' own gamma and tau override
    /// the style's).
    fn new(model: FaceModel, style: &StyleArgs, clips: Vec<ClipSpec>) -> anyhow::Result<Self> {
        let style = Style::from_weights(
            &model,
            style.geometry.as_deref(),
            style.motion.as_deref(),
            style.gamma,
            style.tau,
        )?;
        let repertoire = Repertoire::new(Arc::new(model), style, ExtractOptions::default())?;
        for clip in &clips {
            repertoire
                .clip(clip)
                .with_context(|| format!("--play {}", clip.expression))?;
        }
        let performer = Performer::new(repertoire.stage()?);
        Ok(ClipLoop {
            repertoire,
            performer,
            clips,
        })
    }

    /// The FAPs at `t_us` (called with growing times). One pass of the clips is always
    /// queued behind the one playing, so each pass starts exactly when the last ended.
    fn frame(&mut self, t_us: u64) -> Result<FapValues, String> {
        let now_ns = t_us.saturating_mul(1000);
        if self.performer.state().queued() == 0 {
            let pass = self
                .clips
                .iter()
                .map(|c| {
                    self.repertoire
                        .clip(c)
                        .map_err(|e| fapstream::error_text::chain(&e))
                })
                .collect::<Result<Vec<_>, _>>()?;
            self.performer
                .apply(PerformerCommand::Enqueue(pass), now_ns);
        }
        let mut v = FapValues::default();
        self.performer.frame(now_ns, &mut v);
        Ok(v)
    }
}
