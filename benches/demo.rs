//! How long `fapstream demo` takes, stage by stage, against the minute and against
//! its floor: the programme streams in real time, so its length in seconds of programme is
//! the least the streaming stage can take. Runs the demo in-process (the library's
//! [`fapstream::demo::run`], what the binary calls) with its default programme into a
//! temporary directory, `FAPSTREAM_BENCH_RUNS` times (default 3), and prints each run.
//!
//! `cargo bench --bench demo` (release).

use std::time::{Duration, Instant};

use fapstream::demo::{DemoConfig, Extra, Observer};

/// Keeps when each stage began.
#[derive(Default)]
struct StageClock {
    stages: Vec<(String, Instant)>,
}

impl Observer for StageClock {
    fn line(&mut self, _: &str) {}

    fn stage(&mut self, what: &str, _: u64) {
        self.stages.push((what.to_string(), Instant::now()));
    }
}

impl StageClock {
    /// Each stage's name and length, the last ending at `end`.
    fn lengths(&self, end: Instant) -> Vec<(String, Duration)> {
        let ends = (self.stages.iter().skip(1).map(|(_, t)| *t)).chain(std::iter::once(end));
        (self.stages.iter().zip(ends))
            .map(|((what, start), end)| (what.clone(), end - *start))
            .collect()
    }
}

fn main() {
    let runs: usize = std::env::var("FAPSTREAM_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    #[cfg(feature = "plot")]
    if !fapstream::sim::plot::find_font()
        .is_some_and(|f| fapstream::sim::plot::register_font_file(&f))
    {
        println!("no font found (fonts-dejavu-core): the plots are drawn without text");
    }
    let dir = tempfile::tempdir().expect("a temporary directory");
    let config = DemoConfig {
        out: dir.path().join("demo-out"),
        ..DemoConfig::default()
    };
    println!(
        "fapstream demo, default programme, {} frames/s, {runs} runs:",
        config.rate
    );
    let mut totals = Vec::new();
    for run in 1..=runs {
        let mut clock = StageClock::default();
        let start = Instant::now();
        let report = fapstream::demo::run(&config, Extra::none(), &mut clock).expect("the demo");
        let total = start.elapsed();
        let floor = report.frames as f64 / f64::from(config.rate);
        let lengths = clock.lengths(Instant::now());
        let streaming = (lengths.iter())
            .find(|(what, _)| what.starts_with("streaming"))
            .map_or(0.0, |(_, d)| d.as_secs_f64());
        println!(
            "run {run}: {:.2} s in all (the issue's limit: 60 s); streaming {streaming:.2} s for {floor:.2} s of programme (the real-time floor, ratio {:.3}); everything else {:.2} s",
            total.as_secs_f64(),
            streaming / floor,
            total.as_secs_f64() - streaming
        );
        for (what, d) in &lengths {
            println!("    {:>7.3} s  {what}", d.as_secs_f64());
        }
        totals.push(total.as_secs_f64());
    }
    totals.sort_by(f64::total_cmp);
    println!(
        "demo: median {:.2} s, worst {:.2} s, of a 60 s budget",
        totals[totals.len() / 2],
        totals[totals.len() - 1]
    );
}
