//! `fapstream stream`: performs expressions live at a fixed rate to one or more sinks, steered
//! by `--play` clips and, with `--control`, by newline-delimited JSON on a TCP port.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use fapstream::engine::{ClipSpec, ControlServer, Pipeline, Repertoire};
use fapstream::fap::ExtractOptions;
use fapstream::model::FaceModel;

use super::destinations::Destinations;
use super::run::{
    ClockArgs, check_device_links, print_summary, report_thread_setup, run_until_done,
};

use super::args::Fps;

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
    /// Whose geometry and motion, gamma and tau.
    #[command(flatten)]
    pub mix: super::style_args::MixArgs,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
    /// The live view in the browser (`--view ADDR`).
    #[command(flatten)]
    pub view: super::view_args::ViewArgs,
}

/// The model at `path`, or the built-in face fitted on `people` people (its stages said on
/// standard output when `verbose`).
pub fn load_or_fit(
    path: Option<&std::path::Path>,
    people: usize,
    verbose: bool,
) -> anyhow::Result<FaceModel> {
    Ok(match path {
        Some(p) => FaceModel::load(p).with_context(|| format!("loading {}", p.display()))?,
        None => fapstream::demo::fit_builtin(people, &mut |line| {
            if verbose {
                println!("{line}")
            }
        })?,
    })
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    // Simulated heads' profiles and every address are checked before the model is fitted.
    let plan = super::destinations::check(&args.to)?;
    let model = load_or_fit(args.model.as_deref(), args.people, !args.clock.json)?;
    let style = args.mix.style(&model)?;
    // With --model, the view draws the model's mean face (it needs the whole model).
    let model_face = args.model.as_deref().map(|p| (p, &model));
    let mut to = Destinations::open(plan, &args.view, model_face)?;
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
    let heads = to.attach_heads()?;
    let (pipeline, controller) = Pipeline::perform(repertoire, &to.registry, &to.addresses, &cfg)?;
    report_thread_setup(&pipeline);
    to.view.show(&pipeline, Some(&controller));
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
