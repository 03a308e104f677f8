//! `fapstream view --from ADDR`: a source shown alone in the live view in the browser
//! ([`fapstream::view`]); the `--view` options every other command takes are in
//! [`super::view_args`].

use std::time::Duration;

use fapstream::engine::Pipeline;
use fapstream::sink::SinkRegistry;

use super::run::{ClockArgs, print_summary, report_thread_setup, run_until_done};
use super::view_args::{DEFAULT_VIEW, ViewArgs};

/// Arguments of `fapstream view`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The source, as for `relay --from`: udp://HOST:PORT[?...], file://PATH.fap|.fba.
    #[arg(long)]
    pub from: String,
    /// Where the page is served (default 127.0.0.1:8080, this host only), and the mesh it
    /// draws.
    #[command(flatten)]
    pub view: ViewArgs,
    /// Frame rate, a whole number 1..=10000 (default: the recording's rate, 100 for a live
    /// source).
    #[arg(long, value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: Option<super::args::Fps>,
    /// Stop after this long (default: until Ctrl-C, or a recording's end).
    #[arg(long, value_parser = super::args::duration)]
    pub duration: Option<Duration>,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
}

/// Runs `fapstream view`: the source into the view alone.
pub fn run(mut args: Args) -> anyhow::Result<()> {
    let (opened, fps) = super::destinations::open_source(&args.from, args.fps)?;
    let cfg = args.clock.config(fps, args.duration, "fapstream view");
    if args.view.view.is_none() {
        args.view.view = Some(DEFAULT_VIEW.parse()?);
    }
    let mut registry = SinkRegistry::empty();
    let mut addresses = Vec::new();
    let view = args.view.open(&mut registry, &mut addresses)?;
    let pipeline = Pipeline::start(opened.feed, &registry, &addresses, &cfg)?;
    report_thread_setup(&pipeline);
    view.show(&pipeline, None);
    let status = run_until_done(pipeline, || None);
    let _source = opened.handle.stop();
    print_summary(&status, args.clock.json)
}
