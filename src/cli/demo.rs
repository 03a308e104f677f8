//! `fapstream demo`: the main job end to end with no data ([`fapstream::demo`]): the
//! built-in face learned, a short programme performed and streamed in real time to the
//! 12-channel example head on the loopback simulator, a UDP device end, a player relay and
//! `DIR/demo.fap`, the paper's figures and an `index.html` written to `--out`. This module
//! parses the arguments, opens `--to` and `--view` through [`super::destinations`] and
//! hands the demo a console that also shows the stream in the live view.

use std::path::PathBuf;

use fapstream::demo::console::Console;
use fapstream::demo::{DemoConfig, Extra, Observer, StyleChoice};
use fapstream::engine::Pipeline;

use super::destinations::Destinations;
use super::view::Attached;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where the recording (demo.fap), the pictures and index.html are written; kept.
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Frames of each expression of the programme (neutral -> peak -> neutral), at least 8.
    #[arg(long, default_value_t = 100)]
    pub frames: u16,
    /// People of the built-in face to learn from (at least 4).
    #[arg(long, default_value_t = 6)]
    pub people: usize,
    /// The programme's first expression and its style (default: a smile mixing p0's and
    /// p1's geometry with p2's and p3's motion); the second is a surprise, gamma 1.3, tau 1.5.
    #[command(flatten)]
    pub style: super::style_args::StyleArgs,
    /// Frame rate, a whole number of frames per second 1..=10000; `--rate` is an alias.
    #[arg(long, alias = "rate", default_value = "50", value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: super::args::Fps,
    /// Head id the frames are addressed to (default: the example head's, 1).
    #[arg(long)]
    pub head_id: Option<u8>,
    /// The simulated link to the example head (keys as in `loopback?link=`).
    #[arg(long, default_value = "baud=115200,loss=0.01,latency=2ms,jitter=1ms")]
    pub link: String,
    /// Also stream to this address (repeatable), as `stream --to` does; a device that
    /// never answers or refuses fails the run.
    #[arg(long = "to")]
    pub to: Vec<String>,
    /// The `--to` devices may be one-way receivers (a plain UDP listener, a player): their
    /// silence does not fail the run.
    #[arg(long)]
    pub one_way: bool,
    /// The live view in the browser (`--view ADDR`).
    #[command(flatten)]
    pub view: super::view::ViewArgs,
}

/// The console, with the live view shown once the stream starts.
struct Shown {
    console: Console,
    view: Attached,
}

impl Observer for Shown {
    fn line(&mut self, line: &str) {
        self.console.line(line);
    }

    fn stage(&mut self, what: &str, steps: u64) {
        self.console.stage(what, steps);
    }

    fn advance(&mut self, done: u64) {
        self.console.advance(done);
    }

    fn streaming(&mut self, pipeline: &Pipeline) {
        super::run::report_thread_setup(pipeline);
        self.view.show(pipeline, None);
    }

    fn stop_requested(&mut self) -> bool {
        crate::stop_requested()
    }
}

/// The programme: the first expression from the options, then the demo's second.
fn programme(style: super::style_args::StyleArgs) -> Vec<StyleChoice> {
    let mut programme = fapstream::demo::default_programme();
    let given = StyleChoice {
        expression: style.expression,
        geometry: style.mix.geometry,
        motion: style.mix.motion,
        gamma: style.mix.gamma,
        tau: style.mix.tau,
    };
    if let Some(first) = programme.first_mut() {
        // Unset weights keep the demo's own mix.
        first.expression = given.expression;
        first.geometry = given.geometry.or(first.geometry.take());
        first.motion = given.motion.or(first.motion.take());
        first.gamma = given.gamma;
        first.tau = given.tau;
    }
    programme
}

/// Registers the plots' font (plotters keeps one table for the process), saying so when
/// none is found.
fn register_font() {
    #[cfg(feature = "plot")]
    if !fapstream::sim::plot::find_font()
        .is_some_and(|f| fapstream::sim::plot::register_font_file(&f))
    {
        eprintln!("demo: no font found (fonts-dejavu-core), the plots are drawn without text");
    }
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let plan = super::destinations::check(&args.to)?;
    let mut to = Destinations::open(plan, &args.view, None)?;
    let _heads = to.attach_heads()?;
    register_font();
    let config = DemoConfig {
        frames: args.frames,
        people: args.people,
        programme: programme(args.style),
        // Fps::MAX fits a u16.
        rate: u16::try_from(args.fps.get()).unwrap_or(u16::MAX),
        head_id: args.head_id,
        link: args.link,
        out: args.out,
        one_way: args.one_way,
        ..DemoConfig::default()
    };
    let extra = Extra {
        hub: to.hub(),
        registry: to.registry,
        addresses: to.addresses,
    };
    let mut shown = Shown {
        console: Console::new(),
        view: to.view,
    };
    fapstream::demo::run(&config, extra, &mut shown)?;
    Ok(())
}
