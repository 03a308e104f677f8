//! What the live view costs a 100 Hz stream, printed (release mode: `cargo bench --bench
//! view`): the CPU time of a real `fapstream stream` process (a simulated head on the
//! loopback link, a smile playing) over a steady window, without `--view` and with it and
//! one page taking every vertex frame (a WebSocket client here, acknowledging each as the
//! page does). Target: the view adds no more than a few per cent of one core.
//! `FAPSTREAM_BENCH_SECS` sets the window (default 10 s).

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use tokio_tungstenite::tungstenite::{self, Message};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// CPU time (user + system) of process `pid` so far, s.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("/proc/PID/stat");
    // Fields after the command's closing parenthesis: state is field 3; utime 14, stime 15.
    let rest = &stat[stat.rfind(')').expect("a stat line") + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    // SAFETY: sysconf with a valid name has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    ticks / hz
}

/// Waits until the control port answers `status` (the pipeline runs).
fn wait_running(control: SocketAddr) {
    let until = Instant::now() + Duration::from_secs(180);
    while Instant::now() < until {
        if let Ok(mut s) = TcpStream::connect(control) {
            let _ = s.write_all(b"{\"cmd\":\"status\"}\n");
            let mut line = String::new();
            if BufReader::new(s).read_line(&mut line).is_ok() && line.contains("\"ok\":true") {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    panic!("the stream did not start");
}

struct Run {
    cpu_percent: f64,
    frames_taken: u64,
}

fn run(view: bool, secs: f64) -> Run {
    let control: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let view_addr: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let (control_s, view_s) = (control.to_string(), view_addr.to_string());
    let mut args = vec![
        "stream",
        "--to",
        "loopback?profile=examples/heads/head3.toml",
        "--people",
        "3",
        "--fps",
        "100",
        "--play",
        "smile:ms=600000",
        "--control",
        &control_s,
        "--duration",
        "600s",
    ];
    if view {
        args.extend(["--view", &view_s]);
    }
    let mut child: Child = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start fapstream");
    wait_running(control);
    let stop = Arc::new(AtomicBool::new(false));
    let taken = Arc::new(AtomicU64::new(0));
    let page = view.then(|| {
        let (stop, taken) = (stop.clone(), taken.clone());
        std::thread::spawn(move || {
            let (mut ws, _) =
                tungstenite::connect(format!("ws://{view_addr}/ws")).expect("the view's socket");
            while !stop.load(Ordering::Relaxed) {
                let Ok(m) = ws.read() else { break };
                if m.is_binary() {
                    taken.fetch_add(1, Ordering::Relaxed);
                }
                if (m.is_binary() || m.is_text()) && ws.send(Message::text("a")).is_err() {
                    break;
                }
            }
        })
    });
    std::thread::sleep(Duration::from_secs(1));
    let (c0, t0, f0) = (
        cpu_s(child.id()),
        Instant::now(),
        taken.load(Ordering::Relaxed),
    );
    std::thread::sleep(Duration::from_secs_f64(secs));
    let (c1, wall) = (cpu_s(child.id()), t0.elapsed().as_secs_f64());
    let frames_taken = taken.load(Ordering::Relaxed) - f0;
    let _ = child.kill();
    let _ = child.wait();
    stop.store(true, Ordering::Relaxed);
    if let Some(p) = page {
        let _ = p.join();
    }
    Run {
        cpu_percent: 100.0 * (c1 - c0) / wall,
        frames_taken,
    }
}

fn main() {
    let secs = std::env::var("FAPSTREAM_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let without = run(false, secs);
    let with = run(true, secs);
    println!(
        "view cost at 100 Hz over {secs:.0} s: without --view {:.2} % of one core, with --view and one page {:.2} % ({} frames taken, {:.1}/s): the view adds {:.2} % of one core",
        without.cpu_percent,
        with.cpu_percent,
        with.frames_taken,
        with.frames_taken as f64 / secs,
        with.cpu_percent - without.cpu_percent
    );
}
