//! `fapstream trial`: a hardware-in-the-loop trial in virtual time. Real FapFrames,
//! synthesised from a model (the built-in face, fitted here, without `--model`), encoded by
//! the protocol crate, sent through a simulated faulty link to a simulated head running the
//! firmware's device core; prints what the head did (`--json` for the summary) and draws
//! commanded and actual positions (`--plot`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, ensure};
use fapstream::engine::ModelFapSource;
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::fap::ExtractOptions;
use fapstream::fap::FapValues;
use fapstream::model::{FaceModel, FitConfig, Style};
use fapstream::sim::link::spec::parse_duration_us;
use fapstream::sim::{LinkSpec, Profile, TrialConfig, plot, run_trial};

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
    /// Clips to play in turn, looping: NAME[:gamma=G,tau=T,ms=MS] (repeat the option).
    /// Without it, the --expression in the given style loops every 2 s.
    #[arg(long)]
    pub play: Vec<String>,
    /// Simulated duration, e.g. 10s or 2500ms.
    #[arg(long, default_value = "10s")]
    pub duration: String,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Draw commanded and actual position per channel to this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Seed of the link's random choices.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frames per second the host streams.
    #[arg(long, default_value_t = 100)]
    pub fps: u32,
    /// People of the built-in face to fit when no --model is given.
    #[arg(long, default_value_t = 4)]
    pub people: usize,
    /// The expression and style (without --play).
    #[command(flatten)]
    pub style: StyleArgs,
}

/// The FAP-name resolver profiles use: the MPEG-4 table's names and aliases.
pub fn fap_by_name(name: &str) -> Option<u8> {
    fapstream::fap::by_name(name).map(|f| f.number)
}

/// One playing clip: its source and length.
struct Playing {
    source: ModelFapSource,
    ms: f64,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let link = LinkSpec::parse(&args.link)?;
    let duration_us =
        parse_duration_us("--duration", &args.duration).map_err(|e| anyhow::anyhow!(e.message))?;
    ensure!(duration_us > 0, "--duration must be above 0");
    ensure!((1..=10_000).contains(&args.fps), "--fps must be 1..=10000");
    let profile = Profile::load(&args.profile, &fap_by_name)?;
    let clips: Vec<Clip> = if args.play.is_empty() {
        vec![Clip {
            expression: args.style.expression.clone(),
            gamma: args.style.gamma,
            tau: args.style.tau,
            ms: 2000.0,
        }]
    } else {
        args.play
            .iter()
            .map(|s| parse_clip(s).map_err(|e| anyhow::anyhow!("--play {s:?}: {e}")))
            .collect::<anyhow::Result<_>>()?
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
    let mut playing = Vec::new();
    for clip in &clips {
        let expression = model.require_expression(&clip.expression)?;
        let style = Style::from_weights(
            &model,
            args.style.geometry.as_deref(),
            args.style.motion.as_deref(),
            clip.gamma,
            clip.tau,
        )?;
        playing.push(Playing {
            source: ModelFapSource::new(&model, expression, &style, ExtractOptions::default())?,
            ms: clip.ms,
        });
    }
    let total_ms: f64 = playing.iter().map(|p| p.ms).sum();
    let mut frames = |t_us: u64| -> Result<FapValues, String> {
        let mut local = (t_us as f64 / 1e3) % total_ms;
        for p in playing.iter_mut() {
            if local < p.ms {
                let theta = std::f64::consts::TAU * local / p.ms;
                let mut v = FapValues::default();
                p.source.frame(theta, &mut v).map_err(|e| e.to_string())?;
                return Ok(v);
            }
            local -= p.ms;
        }
        Ok(FapValues::default())
    };

    let config = TrialConfig {
        link,
        duration_us,
        fps: args.fps,
        seed: args.seed,
        trace_interval_us: if args.plot.is_some() { 10_000 } else { 0 },
    };
    let t1 = Instant::now();
    let report = run_trial(&profile, &config, &mut frames)?;
    let trial_s = t1.elapsed().as_secs_f64();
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
    Ok(())
}

// `--play` clips: `NAME[:gamma=G,tau=T,ms=MS]`.

/// One clip: an expression, its caricature and intensity, and how long one cycle lasts.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    /// Expression name, e.g. smile.
    pub expression: String,
    /// Geometry exaggeration.
    pub gamma: f64,
    /// Motion intensity.
    pub tau: f64,
    /// Length of one neutral -> peak -> neutral cycle, ms.
    pub ms: f64,
}

/// Parses `smile`, `smile:tau=1.5` or `surprise:gamma=1.2,tau=0.8,ms=1500`.
pub fn parse_clip(s: &str) -> Result<Clip, String> {
    let (name, opts) = s.split_once(':').unwrap_or((s, ""));
    let name = name.trim();
    if name.is_empty() {
        return Err("no expression name (e.g. smile:tau=1.5,ms=1500)".into());
    }
    let mut clip = Clip {
        expression: name.to_string(),
        gamma: 1.0,
        tau: 1.0,
        ms: 2000.0,
    };
    for part in opts.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (k, v) = part
            .split_once('=')
            .ok_or_else(|| format!("{part:?}: expected key=value"))?;
        let x: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("{k}={v}: not a number"))?;
        if !x.is_finite() {
            return Err(format!("{k}={v}: must be finite"));
        }
        match k.trim() {
            "gamma" => clip.gamma = x,
            "tau" => clip.tau = x,
            "ms" if (10.0..=600_000.0).contains(&x) => clip.ms = x,
            "ms" => return Err(format!("ms={v}: must be 10..=600000")),
            other => return Err(format!("unknown key {other:?} (gamma, tau, ms)")),
        }
    }
    Ok(clip)
}
