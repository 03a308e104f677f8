//! Engine figures, printed (release mode: `cargo bench --bench engine`):
//!
//! 1. Clock lateness (wake-up minus deadline `t0 + n*T`) at 100 Hz and 1 kHz, alone and
//!    beside a busy thread: p50 / p99 / max, ticks later than 1 ms and skipped ticks, with
//!    the clock configuration `fapstream stream` uses by default (`FAPSTREAM_BENCH_SPIN_US`
//!    overrides the final spin). 30 s each by default (`FAPSTREAM_BENCH_SECS` changes it).
//!    Beside each run: the vCPUs' steal time over it (`/proc/stat`: the hypervisor ran
//!    something else) and how long the clock thread waited on the guest kernel's run queue
//!    (`/proc/thread-self/schedstat`), to tell a late wake-up caused inside the machine from
//!    one caused outside it.
//! 2. Resident memory (VmRSS, VmHWM) of a real `fapstream stream` process with four sinks
//!    (udp, udp, file, loopback) and a clip playing, and of a real `fapstream play` of a
//!    30-minute `.fap` recording (180,000 frames at 100 Hz, written by `fap extract`) to UDP
//!    (`FAPSTREAM_BENCH_PLAY_MIN` changes its length), read from `/proc/PID/status`.
//! 3. With `FAPSTREAM_SOAK=1`: 10 minutes at 1 kHz (`FAPSTREAM_SOAK_SECS` changes it),
//!    showing no cumulative drift: the last tick's wake-up against `t0 + n*T`, and the mean
//!    lateness of the first and the last minute.
//!
//! Targets on the project's machine: at 100 Hz p50 under 100 µs and p99 under 1 ms; resident
//! memory under 50 MiB.

use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use fapstream::engine::{ClockConfig, LatencyHistogram, Ticker};
use fapstream::engine::{now_ns, prepare_clock_thread};
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::model::{FaceModel, FitConfig};

fn env_secs(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

struct ClockRun {
    lateness: LatencyHistogram,
    ticks: u64,
    skipped: u64,
    late_over_1ms: u64,
    fifo: bool,
    slack_ns: u64,
    /// Time the clock thread waited on the guest kernel's run queue (schedstat), ns.
    runqueue_wait_ns: Option<u64>,
    /// Steal time of all vCPUs during the run (the hypervisor running something else), ms.
    steal_ms: Option<u64>,
    secs: f64,
}

/// Steal time of all CPUs so far, ms (`/proc/stat`, field 8 of the `cpu` line, in ticks of
/// `sysconf(_SC_CLK_TCK)`).
fn steal_ms() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    let line = text.lines().find(|l| l.starts_with("cpu "))?;
    let steal: u64 = line.split_whitespace().nth(8)?.parse().ok()?;
    // SAFETY: sysconf with a valid name has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    let hz = u64::try_from(hz).ok().filter(|&h| h > 0)?;
    Some(steal * 1000 / hz)
}

/// The calling thread's wait on the run queue so far, ns (`/proc/thread-self/schedstat`,
/// second field).
fn runqueue_wait_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().nth(1)?.parse().ok()
}

/// Ticks at `rate` for `secs` on a fresh thread prepared as the engine prepares its clock
/// thread, with the clock configuration `fapstream stream` uses by default (plus `spin`).
fn clock_run(rate: f64, secs: f64, busy: bool, spin: Duration) -> ClockRun {
    let stop = Arc::new(AtomicBool::new(false));
    let spinner = busy.then(|| {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut x = 1u64;
            while !stop.load(Ordering::Relaxed) {
                for _ in 0..10_000 {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                std::hint::black_box(x);
            }
        })
    });
    let steal_before = steal_ms();
    let mut run = std::thread::spawn(move || {
        let cfg = ClockConfig {
            spin,
            ..ClockConfig::at(rate)
        };
        let setup = prepare_clock_thread(cfg.realtime, cfg.fifo_priority);
        let wait_before = runqueue_wait_ns();
        let mut ticker = Ticker::start_now(&cfg);
        let end = (secs * rate) as u64;
        let lateness = LatencyHistogram::new();
        let (mut ticks, mut skipped, mut late) = (0, 0, 0);
        loop {
            let t = ticker.wait();
            lateness.record(t.lateness_ns);
            ticks += 1;
            skipped += t.skipped;
            late += u64::from(t.lateness_ns > 1_000_000);
            if t.index + 1 >= end {
                break;
            }
        }
        let runqueue_wait_ns = runqueue_wait_ns()
            .zip(wait_before)
            .map(|(a, b)| a.saturating_sub(b));
        ClockRun {
            lateness,
            ticks,
            skipped,
            late_over_1ms: late,
            fifo: setup.fifo,
            slack_ns: setup.timer_slack_ns,
            runqueue_wait_ns,
            steal_ms: None,
            secs,
        }
    })
    .join()
    .expect("clock thread");
    run.steal_ms = steal_ms()
        .zip(steal_before)
        .map(|(a, b)| a.saturating_sub(b));
    stop.store(true, Ordering::Relaxed);
    if let Some(s) = spinner {
        let _ = s.join();
    }
    run
}

fn print_clock(label: &str, r: &ClockRun) {
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "  {label:<34} p50 {:7.1} µs  p99 {:7.1} µs  max {:8.1} µs  ticks {:6}  >1 ms {:4}  skipped {:3}  ({}, slack {} ns)",
        us(r.lateness.percentile(0.5)),
        us(r.lateness.percentile(0.99)),
        us(r.lateness.max()),
        r.ticks,
        r.late_over_1ms,
        r.skipped,
        if r.fifo {
            "SCHED_FIFO"
        } else {
            "normal priority"
        },
        r.slack_ns
    );
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let show = |v: Option<u64>, f: &dyn Fn(u64) -> String| v.map_or("?".to_string(), f);
    println!(
        "  {:<34} steal {} of {:.0} vCPU-s ({}); the clock thread waited {} on the guest run queue",
        "",
        show(r.steal_ms, &|ms| format!("{ms} ms")),
        r.secs * cpus,
        show(r.steal_ms, &|ms| format!(
            "{:.2} %",
            ms as f64 / 10.0 / (r.secs * cpus)
        )),
        show(r.runqueue_wait_ns, &|ns| format!(
            "{:.1} ms",
            ns as f64 / 1e6
        )),
    );
}

fn proc_status_kib(pid: u32, field: &str) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    text.lines()
        .find(|l| l.starts_with(field))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn memory_of_a_stream() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let model_path = dir.path().join("builtin.fsm");
    let data = builtin::try_dataset(&BuiltinOptions {
        people: 6,
        ..Default::default()
    })?;
    FaceModel::fit(&data, &FitConfig::default())?.save(&model_path)?;
    let sink_a = UdpSocket::bind("127.0.0.1:0")?;
    let sink_b = UdpSocket::bind("127.0.0.1:0")?;
    let recording = dir.path().join("stream.fap");
    let args = [
        "stream".to_string(),
        "--model".into(),
        model_path.display().to_string(),
        "--fps".into(),
        "100".into(),
        "--duration".into(),
        "6s".into(),
        "--play".into(),
        "smile:ms=2000".into(),
        "--play".into(),
        "surprise:ms=2000".into(),
        "--to".into(),
        format!("udp://{}", sink_a.local_addr()?),
        "--to".into(),
        format!("udp://{}", sink_b.local_addr()?),
        "--to".into(),
        format!("file://{}", recording.display()),
        "--to".into(),
        "loopback".into(),
        "--json".into(),
    ];
    let child = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()?;
    std::thread::sleep(Duration::from_secs(4));
    let rss = proc_status_kib(child.id(), "VmRSS:");
    let hwm = proc_status_kib(child.id(), "VmHWM:");
    let out = child.wait_with_output()?;
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
    let mib =
        |k: Option<u64>| k.map_or("?".to_string(), |k| format!("{:.1} MiB", k as f64 / 1024.0));
    println!(
        "  fapstream stream, 4 sinks (udp, udp, file, loopback) at 100 Hz, after 4 s: VmRSS {}, VmHWM {}",
        mib(rss),
        mib(hwm)
    );
    if let Some(sinks) = summary["sinks"].as_array() {
        for s in sinks {
            println!(
                "    {:<40} sent {}  dropped {}",
                s["address"].as_str().unwrap_or("?"),
                s["sent"],
                s["dropped_at_sender"]
            );
        }
    }
    println!(
        "    clock: lateness p50 {} µs, p99 {} µs; work per tick p50 {} µs",
        summary["clock"]["lateness"]["p50_us"],
        summary["clock"]["lateness"]["p99_us"],
        summary["clock"]["work"]["p50_us"]
    );
    Ok(())
}

/// `fapstream play` of a long recording to UDP: what it keeps resident while it streams.
fn memory_of_a_play() -> anyhow::Result<()> {
    let minutes = env_secs("FAPSTREAM_BENCH_PLAY_MIN", 30.0);
    let dir = tempfile::tempdir()?;
    let recording = dir.path().join("long.fap");
    let extract = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args([
            "fap",
            "extract",
            "--expression",
            "smile",
            "--fps",
            "100",
            "--seconds",
        ])
        .arg(format!("{}", minutes * 60.0))
        .arg("--out")
        .arg(&recording)
        .stderr(Stdio::null())
        .status()?;
    anyhow::ensure!(extract.success(), "fap extract failed");
    let bytes = std::fs::metadata(&recording)?.len();
    let sink = UdpSocket::bind("127.0.0.1:0")?;
    let mut child = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .arg("play")
        .arg(&recording)
        .args(["--to", &format!("udp://{}", sink.local_addr()?), "--json"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()?;
    std::thread::sleep(Duration::from_secs(4));
    let rss = proc_status_kib(child.id(), "VmRSS:");
    let hwm = proc_status_kib(child.id(), "VmHWM:");
    let _ = child.kill();
    let _ = child.wait();
    let mib =
        |k: Option<u64>| k.map_or("?".to_string(), |k| format!("{:.1} MiB", k as f64 / 1024.0));
    println!(
        "  fapstream play, {minutes:.0}-minute recording ({:.0} MB of text) to UDP, after 4 s: VmRSS {}, VmHWM {}",
        bytes as f64 / 1e6,
        mib(rss),
        mib(hwm)
    );
    Ok(())
}

fn soak(secs: f64) {
    let rate = 1000.0;
    let cfg = ClockConfig::at(rate);
    let minute = 60.0_f64.min(secs / 2.0);
    let r = std::thread::spawn(move || {
        prepare_clock_thread(true, 10);
        let mut ticker = Ticker::start_now(&cfg);
        let t0 = ticker.t0();
        let end = (secs * rate) as u64;
        let per_minute = (minute * rate) as u64;
        let (mut first, mut first_n, mut last, mut last_n, mut skipped) =
            (0u64, 0u64, 0u64, 0u64, 0u64);
        loop {
            let t = ticker.wait();
            let woke = now_ns();
            skipped += t.skipped;
            if t.index < per_minute {
                first += t.lateness_ns;
                first_n += 1;
            } else if t.index >= end.saturating_sub(per_minute) {
                last += t.lateness_ns;
                last_n += 1;
            }
            if t.index + 1 >= end {
                // Tick n's deadline is t0 + n*T by construction; the offset of the wake-up
                // from it is what any drift would show up in.
                let ideal = t0 + (t.index as f64 * 1e9 / rate) as u64;
                return (
                    t.index,
                    woke as i64 - ideal as i64,
                    first / first_n.max(1),
                    last / last_n.max(1),
                    skipped,
                );
            }
        }
    })
    .join()
    .expect("soak thread");
    println!(
        "  soak 1 kHz for {secs:.0} s: last tick {} woke {:.1} µs after t0 + n*T; mean lateness first {minute:.0} s {:.1} µs, last {minute:.0} s {:.1} µs; {} skipped",
        r.0,
        r.1 as f64 / 1e3,
        r.2 as f64 / 1e3,
        r.3 as f64 / 1e3,
        r.4
    );
}

fn main() -> anyhow::Result<()> {
    // `cargo test --benches` runs bench binaries with --test-ish arguments: stay quick there.
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        println!("engine bench: run with `cargo bench --bench engine`");
        return Ok(());
    }
    let secs = env_secs("FAPSTREAM_BENCH_SECS", 30.0);
    let default_spin = ClockConfig::default().spin;
    let spin = std::env::var("FAPSTREAM_BENCH_SPIN_US")
        .ok()
        .and_then(|s| s.parse().ok())
        .map_or(default_spin, Duration::from_micros);
    println!(
        "clock lateness against t0 + n*T, {secs:.0} s per run, final spin {} µs{}:",
        spin.as_micros(),
        if spin == default_spin {
            " (the default)"
        } else {
            " (FAPSTREAM_BENCH_SPIN_US)"
        }
    );
    for rate in [100.0, 1000.0] {
        for busy in [false, true] {
            let r = clock_run(rate, secs, busy, spin);
            let label = format!(
                "{} Hz{}",
                rate,
                if busy {
                    ", beside a busy thread"
                } else {
                    ", alone"
                }
            );
            print_clock(&label, &r);
        }
    }
    println!("resident memory:");
    memory_of_a_stream()?;
    memory_of_a_play()?;
    if std::env::var("FAPSTREAM_SOAK").is_ok_and(|v| v == "1") {
        soak(env_secs("FAPSTREAM_SOAK_SECS", 600.0));
    } else {
        println!("  (soak: set FAPSTREAM_SOAK=1 for 10 minutes at 1 kHz)");
    }
    Ok(())
}
