//! `fapstream stream`: performs expressions live at a fixed rate to one or more sinks, steered
//! by `--play` clips and, with `--control`, by newline-delimited JSON on a TCP port.
//!
//! Also holds what `play` shares with it: options of the clock, the run loop with its live
//! status line (only when stderr is a terminal) and the end-of-run summary (`--json`).

use std::io::IsTerminal;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use fapstream::engine::{
    ClipSpec, ClockConfig, ControlServer, EngineConfig, EngineStatus, Pipeline, Repertoire,
    StopHandle,
};
use fapstream::fap::ExtractOptions;
use fapstream::model::{FaceModel, Style};

use super::args::Fps;
use super::style_args::parse_weights;

/// Clock and channel options shared by `stream` and `play`.
#[derive(clap::Args, Debug, Clone)]
pub struct ClockArgs {
    /// Busy-wait this many µs before each deadline (0 = off; costs that much CPU per tick).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Do not try SCHED_FIFO for the clock thread.
    #[arg(long)]
    pub no_realtime: bool,
    /// Frames each sink's channel holds before the oldest is replaced.
    #[arg(long, default_value_t = 4)]
    pub queue: usize,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// The device links may be one-way receivers (a plain UDP listener, a player): do not
    /// fail the run when one never answers. A device that refuses, or whose replies fail
    /// our signatures, still fails it.
    #[arg(long)]
    pub one_way: bool,
}

impl ClockArgs {
    /// The engine configuration at `fps` for `duration`.
    pub fn config(&self, fps: f64, duration: Option<Duration>, name: &str) -> EngineConfig {
        EngineConfig {
            clock: ClockConfig {
                rate_hz: fps,
                spin: Duration::from_micros(self.spin_us),
                realtime: !self.no_realtime,
                ..ClockConfig::default()
            },
            queue_depth: self.queue,
            duration,
            name: name.to_string(),
            ..EngineConfig::default()
        }
    }
}

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A model file (from `fapstream train`); without it the built-in face is fitted as
    /// `demo` does (a few seconds).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// People of the built-in face to fit when no --model is given.
    #[arg(long, default_value_t = 6)]
    pub people: usize,
    /// Frames per second, a whole number 1..=10000.
    #[arg(long, default_value = "100", value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: Fps,
    /// A sink address (repeatable): udp://HOST:PORT, serial:///dev/ttyX?baud=115200,
    /// can://IFACE, file://PATH.fap, file://PATH.fba, loopback, or
    /// loopback?profile=HEAD.toml[&link=SPEC&seed=N] for a simulated head on the loopback link.
    #[arg(long = "to", required = true)]
    pub to: Vec<String>,
    /// Serve the JSON control protocol on this address (e.g. 127.0.0.1:7878 or
    /// localhost:7878; a host name is resolved, its first address taken).
    #[arg(long, value_parser = super::args::socket_addr)]
    pub control: Option<SocketAddr>,
    /// Serve the same control commands as Zenoh queries on the control key of this address
    /// (zenoh://fapstream/HEAD/frames?connect=..: queries on fapstream/HEAD/control).
    #[cfg(feature = "zenoh")]
    #[arg(long)]
    pub control_zenoh: Option<String>,
    /// Stop after this long (e.g. 10s, 500ms, 2m); default: until Ctrl-C or `stop`. A face
    /// still performing then fades to neutral over 300 ms more.
    #[arg(long, value_parser = super::args::duration, allow_hyphen_values = true)]
    pub duration: Option<Duration>,
    /// Play a clip at the start: EXPRESSION[:ms=1500,hold=0s,ease_in=200ms,ease_out=200ms,gamma=1.2,tau=1.5];
    /// repeat for a sequence.
    #[arg(long = "play", value_parser = ClipSpec::parse)]
    pub play: Vec<ClipSpec>,
    /// Geometry style as person weights, e.g. p0=0.5,p1=0.5 (default: the mean style).
    #[arg(long, value_parser = parse_weights)]
    pub geometry: Option<std::vec::Vec<(String, f64)>>,
    /// Motion style as person weights (default: the mean style).
    #[arg(long, value_parser = parse_weights)]
    pub motion: Option<std::vec::Vec<(String, f64)>>,
    /// Geometry exaggeration (caricature).
    #[arg(long, default_value_t = 1.0)]
    pub gamma: f64,
    /// Motion intensity.
    #[arg(long, default_value_t = 1.0)]
    pub tau: f64,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
    /// The live view in the browser (`--view ADDR`).
    #[command(flatten)]
    pub view: super::view::ViewArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    // Simulated heads' profiles and every address are checked before the model is fitted.
    let plan = super::loopback_heads::plan(&args.to)?;
    super::args::check_sinks("--to", &plan.addresses)?;
    let model = match &args.model {
        Some(p) => FaceModel::load(p).with_context(|| format!("loading {}", p.display()))?,
        None => {
            let verbose = !args.clock.json;
            fapstream::demo::fit_builtin(args.people, &mut |line| {
                if verbose {
                    println!("{line}")
                }
            })?
        }
    };
    let style = Style::from_weights(
        &model,
        args.geometry.as_deref(),
        args.motion.as_deref(),
        args.gamma,
        args.tau,
    )?;
    let hub = fapstream::link::loopback::LoopbackHub::new();
    let mut registry = fapstream::registry::sinks_with_loopback(hub.clone());
    let mut addresses = plan.addresses.clone();
    // With --model, the view draws the model's mean face (it needs the whole model).
    let model_face = args.model.as_deref().map(|p| (p, &model));
    let view = args
        .view
        .open_with_model(&mut registry, &mut addresses, model_face)?;
    // Check the clips against the model before anything opens.
    let repertoire = Repertoire::new(Arc::new(model), style, ExtractOptions::default())?;
    for clip in &args.play {
        repertoire
            .clip(clip)
            .with_context(|| format!("--play {}", clip.expression))?;
    }
    let cfg = args
        .clock
        .config(args.fps.hz(), args.duration, "fapstream stream");
    let heads = plan.attach(&hub)?;
    let (pipeline, controller) = Pipeline::perform(repertoire, &registry, &addresses, &cfg)?;
    report_thread_setup(&pipeline);
    view.show(&pipeline, Some(&controller));
    if !args.play.is_empty() {
        controller.play(&args.play)?;
    }
    let server = match args.control {
        Some(addr) => {
            let s = ControlServer::bind(addr, controller.clone())
                .with_context(|| format!("--control {addr}"))?;
            eprintln!(
                "control: listening on {} (newline-delimited JSON)",
                s.local_addr()
            );
            Some(s)
        }
        None => None,
    };
    #[cfg(feature = "zenoh")]
    let _zenoh_control = match &args.control_zenoh {
        Some(a) => {
            let q = fapstream::zenoh::serve_control(a, &controller)
                .with_context(|| format!("--control-zenoh {a}"))?;
            eprintln!("control: answering Zenoh queries on {}", q.key());
            Some(q)
        }
        None => None,
    };
    let status = run_until_done(pipeline, || Some(controller.status()));
    if let Some(s) = server {
        s.shutdown();
    }
    heads.finish();
    print_summary(&status, args.clock.json)?;
    check_device_links(&status, args.clock.one_way)
}

/// The one log line when SCHED_FIFO was asked for and refused.
pub fn report_thread_setup(pipeline: &Pipeline) {
    if let Some(why) = pipeline.thread_setup().fifo_refused {
        eprintln!("clock: {why}");
    }
}

/// Waits for `pipeline` to end, stopping it on Ctrl-C, with a live status line on a
/// terminal (`status` gives the figures, with the performer's when there is one).
pub fn run_until_done(
    pipeline: Pipeline,
    status: impl Fn() -> Option<EngineStatus>,
) -> EngineStatus {
    let stop: StopHandle = pipeline.stop_handle();
    let tty = std::io::stderr().is_terminal();
    let mut last_line = Instant::now();
    while pipeline.is_running() {
        std::thread::sleep(Duration::from_millis(50));
        if crate::stop_requested() && !stop.is_stopping() {
            stop.stop();
        }
        if tty && last_line.elapsed() >= Duration::from_millis(500) {
            last_line = Instant::now();
            let s = status().unwrap_or_else(|| pipeline.status());
            eprint!("\r\x1b[2K{}", status_line(&s));
            let _ = std::io::stderr().flush();
        }
    }
    if tty {
        eprint!("\r\x1b[2K");
    }
    let performer = status().and_then(|s| s.performer);
    let mut final_status = pipeline.wait();
    final_status.performer = performer;
    final_status
}

/// One line: rate, lateness, drops per sink ([`EngineStatus::status_line`]).
pub fn status_line(s: &EngineStatus) -> String {
    s.status_line()
}

/// Prints the end-of-run summary (text on stderr, or JSON on stdout).
pub fn print_summary(s: &EngineStatus, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(s)?);
        return Ok(());
    }
    for line in s.summary_lines() {
        println!("{line}");
    }
    Ok(())
}

/// An error naming every device link that never answered, refused or failed our
/// signatures (silence is excused with `one_way`), and every sink whose own figures say
/// the run failed ([`fapstream::sink::SinkFigures::failure`]: a player that refused or never
/// took what was sent); files and other sinks never fail a run.
pub fn check_device_links(s: &EngineStatus, one_way: bool) -> anyhow::Result<()> {
    let mut failed = s.failed_device_links(one_way);
    failed.extend(s.sinks.iter().filter_map(|k| {
        let why = k.own.as_ref()?.failure.as_ref()?;
        Some(format!("{}: {why}", k.address))
    }));
    if failed.is_empty() {
        return Ok(());
    }
    let hint = if one_way {
        ""
    } else {
        " (--one-way accepts a receiver that never answers)"
    };
    anyhow::bail!(
        "{} device link(s) without a verified answer{hint}:\n  {}",
        failed.len(),
        failed.join("\n  ")
    )
}
