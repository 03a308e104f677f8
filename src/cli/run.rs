//! The run of a pipeline, shared by `stream`, `play`, `relay` and `view`: the clock's
//! options, waiting for the end with a live status line (only when stderr is a terminal),
//! the end-of-run summary (`--json`) and the exit code that says what the devices did.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use fapstream::engine::{ClockConfig, EngineConfig, EngineStatus, Pipeline, StopHandle};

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
    let links = s.failed_device_links(one_way);
    let sinks: Vec<String> = s
        .sinks
        .iter()
        .filter_map(|k| {
            let why = k.own.as_ref()?.failure.as_ref()?;
            Some(format!("{}: {why}", k.address))
        })
        .collect();
    let mut parts = Vec::new();
    if !links.is_empty() {
        let hint = if one_way {
            ""
        } else {
            " (--one-way accepts a receiver that never answers)"
        };
        parts.push(format!(
            "{} device link(s) without a verified answer{hint}:\n  {}",
            links.len(),
            links.join("\n  ")
        ));
    }
    if !sinks.is_empty() {
        parts.push(format!(
            "{} destination(s) failed:\n  {}",
            sinks.len(),
            sinks.join("\n  ")
        ));
    }
    if parts.is_empty() {
        return Ok(());
    }
    anyhow::bail!("{}", parts.join("\n"))
}
