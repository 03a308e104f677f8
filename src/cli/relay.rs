//! `fapstream relay --from ADDR --to ADDR ...`: frames from a source (a fapstream stream over
//! UDP, a recording) relayed to sinks, paced by the engine's clock, with the status line and
//! summary of `stream` plus the source's figures (`source` in the JSON).

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use fapstream::engine::{EngineStatus, Pipeline};
use fapstream::sink::HeadCommand;
use fapstream::source::{SourceHandle, SourceStatus};

use super::destinations::Destinations;
use super::run::{ClockArgs, report_thread_setup, status_line};

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The source: udp://HOST:PORT[?head=1&delay_ms=auto|MS&late_ms=40&keyfile=PATH] (a
    /// fapstream stream, answered as a head; the jitter buffer sized from the stream's
    /// measured jitter unless delay_ms is given), greta+stomp://HOST:61613 (Greta's
    /// frames from its ActiveMQ topic), file://PATH.fap or file://PATH.fba.
    #[arg(long)]
    pub from: String,
    /// A sink address (repeatable), as for `stream --to`.
    #[arg(long = "to", required = true)]
    pub to: Vec<String>,
    /// The relay's frame rate, a whole number (default: the source's rate: a recording's,
    /// Greta's 25; 100 for a fapstream stream).
    #[arg(long, value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: Option<super::args::Fps>,
    /// Stop after this long (default: until Ctrl-C, or a recording's end).
    #[arg(long, value_parser = super::args::duration)]
    pub duration: Option<Duration>,
    /// Stop once the source has sent nothing for this long, after its first frame.
    #[arg(long, value_parser = super::args::duration)]
    pub until_idle: Option<Duration>,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
    /// The live view in the browser (`--view ADDR`).
    #[command(flatten)]
    pub view: super::view_args::ViewArgs,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let plan = super::destinations::check(&args.to)?;
    let (opened, fps) = super::destinations::open_source(&args.from, args.fps)?;
    let cfg = args.clock.config(fps, args.duration, "fapstream relay");
    let mut to = Destinations::open(plan, &args.view, None)?;
    let heads = to.attach_heads()?;
    let source = opened.handle;
    eprintln!("relay: from {} at {fps} Hz", args.from);
    let pipeline = Pipeline::start(opened.feed, &to.registry, &to.addresses, &cfg)?;
    report_thread_setup(&pipeline);
    to.view.show(&pipeline, None);
    let (status, stops) = run_until_done(pipeline, &source, args.until_idle);
    let source = source.stop();
    heads.finish();
    print_summary(&status, &source, stops, args.clock.json)?;
    super::run::check_device_links(&status, args.clock.one_way)
}

/// The device command an upstream mode asks of the relay's own devices: a stop is
/// forwarded; Resume never is (a stop latches at each head until released there).
fn forwarded(mode: Option<&str>) -> Option<HeadCommand> {
    match mode {
        Some("emergency_stop") => Some(HeadCommand::EmergencyStop),
        Some("parked") => Some(HeadCommand::Neutral),
        _ => None,
    }
}

/// Waits for the pipeline to end (its duration, the source's end, Ctrl-C, or the source idle
/// for `until_idle`), drawing a status line on a terminal.
/// An upstream emergency stop or "go to neutral" is forwarded to every sink with a device
/// as it is seen (within one 10-ms poll); returns the final figures and the stops forwarded.
fn run_until_done(
    pipeline: Pipeline,
    source: &SourceHandle,
    until_idle: Option<Duration>,
) -> (EngineStatus, u64) {
    let stop = pipeline.stop_handle();
    let tty = std::io::stderr().is_terminal();
    let mut last_line = Instant::now();
    let mut mode: Option<String> = None;
    let mut stops = 0;
    while pipeline.is_running() {
        std::thread::sleep(Duration::from_millis(10));
        let now = source.status().mode;
        if now != mode {
            if let Some(command) = forwarded(now.as_deref()) {
                stops += 1;
                for (sink, result) in pipeline.device_command(command) {
                    match result {
                        Ok(()) => eprintln!("relay: upstream {command:?} forwarded to {sink}"),
                        Err(e) => eprintln!("relay: forwarding {command:?} to {sink}: {e}"),
                    }
                }
            }
            mode = now;
        }
        let idle = until_idle
            .zip(source.since_last_frame())
            .is_some_and(|(limit, since)| since >= limit);
        if (crate::stop_requested() || idle) && !stop.is_stopping() {
            stop.stop();
        }
        if tty && last_line.elapsed() >= Duration::from_millis(500) {
            last_line = Instant::now();
            let line = status_line(&pipeline.status());
            eprint!("\r\x1b[2K{}  {}", source.status().status_line(), line);
            let _ = std::io::stderr().flush();
        }
    }
    if tty {
        eprint!("\r\x1b[2K");
    }
    (pipeline.wait(), stops)
}

/// The summary: `stream`'s, with the source's figures (`source` in the JSON).
fn print_summary(
    status: &EngineStatus,
    source: &SourceStatus,
    stops_forwarded: u64,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        let mut v = serde_json::to_value(status)?;
        v["source"] = serde_json::to_value(source)?;
        v["stops_forwarded"] = stops_forwarded.into();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let mut lines = source.summary_lines();
    if stops_forwarded > 0 {
        lines.insert(
            2,
            format!("  upstream stops forwarded to the sinks' devices: {stops_forwarded}"),
        );
    }
    for line in lines {
        println!("{line}");
    }
    super::run::print_summary(status, false)
}
