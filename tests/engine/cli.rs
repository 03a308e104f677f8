//! The real binary: `stream` to UDP counted and timed by an independent receiver (a Python
//! script with the socket module), `play` of a real `.fap` file, and `demo`.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};

use crate::cli_support::{fapstream, fapstream_ok, stderr};

/// Counts FapFrame datagrams (type byte 0x10) and their arrival times until 1.5 s of
/// silence after the first one; prints its port first, a JSON report at the end.
const RECEIVER: &str = r#"
import json, socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
s.settimeout(60.0)
times, others = [], 0
while True:
    try:
        data, _ = s.recvfrom(2048)
    except socket.timeout:
        break
    now = time.monotonic()
    if len(data) >= 16 and data[0] == 1 and data[1] == 0x10:
        times.append(now)
    else:
        others += 1
    s.settimeout(1.5)
gaps = sorted(b - a for a, b in zip(times, times[1:]))
def q(p):
    return gaps[min(len(gaps) - 1, int(p * len(gaps)))] if gaps else None
print(json.dumps({"frames": len(times), "others": others,
                  "span": times[-1] - times[0] if times else 0,
                  "gap_p50": q(0.5), "gap_p95": q(0.95), "gap_max": gaps[-1] if gaps else None}))
"#;

fn python() -> Option<&'static str> {
    ["python3", "python"].into_iter().find(|p| {
        Command::new(p)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

#[test]
fn stream_delivers_evenly_spaced_datagrams_to_another_programs_receiver() {
    let Some(py) = python() else {
        println!("SKIPPED: python3 not found");
        return;
    };
    let mut receiver = Command::new(py)
        .args(["-c", RECEIVER])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the python receiver");
    let mut out = BufReader::new(receiver.stdout.take().unwrap());
    let mut port = String::new();
    out.read_line(&mut port).unwrap();
    let port = port.trim().to_string();
    let to = format!("udp://127.0.0.1:{port}?hb=0");
    let run = fapstream(&[
        "stream",
        "--people",
        "3",
        "--duration",
        "2s",
        "--fps",
        "100",
        "--to",
        &to,
        "--play",
        "smile:ms=1500",
        "--no-realtime",
        "--json",
        // A plain receiver never answers.
        "--one-way",
    ]);
    let mut report = String::new();
    out.read_to_string(&mut report).unwrap();
    let _ = receiver.wait();
    assert!(run.status.success(), "stream failed:\n{}", stderr(&run));
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).expect("--json summary");
    let report: serde_json::Value = serde_json::from_str(report.trim()).expect("receiver report");
    let frames = report["frames"].as_u64().unwrap();
    // 2 s at 100 Hz: 200 frames, plus the neutral frame the session sends at shutdown.
    assert!(
        (190..=202).contains(&frames),
        "the receiver counted {frames} frames: {report}"
    );
    let sent = summary["sinks"][0]["sent"].as_u64().unwrap();
    assert!(
        frames >= sent.saturating_sub(2),
        "sent {sent}, received {frames}"
    );
    let span = report["span"].as_f64().unwrap();
    assert!((1.8..2.6).contains(&span), "frames spread over {span} s");
    let p50 = report["gap_p50"].as_f64().unwrap();
    let p95 = report["gap_p95"].as_f64().unwrap();
    assert!(
        (0.008..0.012).contains(&p50),
        "median gap {p50} s: {report}"
    );
    assert!(p95 < 0.03, "95th percentile gap {p95} s: {report}");
    assert_eq!(summary["clock"]["rate_hz"], 100.0);
    assert!(summary["clock"]["lateness"]["p50_us"].as_f64().unwrap() < 5000.0);
    assert_eq!(summary["performer"]["playing"], serde_json::Value::Null);
}

#[test]
fn play_relays_a_real_fap_file() {
    let Some(input) = crate::cli_support::fap_sample("vreng_joy.fap") else {
        return;
    };
    let input = input.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("relayed.fap");
    let to = format!("file://{}", out_path.display());
    let t = std::time::Instant::now();
    let run = fapstream_ok(&["play", input, "--to", &to, "--no-realtime", "--json"]);
    let elapsed = t.elapsed().as_secs_f64();
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).expect("--json summary");
    // 20 frames at 10 fps: relayed at the file's own rate, so about 2 s.
    assert_eq!(summary["clock"]["rate_hz"], 10.0);
    assert_eq!(summary["clock"]["ticks"], 20, "{summary}");
    assert!(elapsed >= 1.9, "relayed in {elapsed} s");
    let original = fapstream::fap::text::read_fap_file(std::path::Path::new(input)).unwrap();
    let relayed = fapstream::fap::text::read_fap_file(&out_path).unwrap();
    let want = original.file.held();
    let got: Vec<_> = relayed.file.frames.iter().map(|f| f.values).collect();
    assert!(got.len() >= want.len(), "{} frames recorded", got.len());
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        for n in w.mask.iter().filter(|&n| n >= 3) {
            assert_eq!(g.get(n), w.get(n), "frame {i}, FAP {n}");
        }
    }
}

#[test]
fn play_names_a_missing_file() {
    let run = fapstream(&["play", "/nonexistent/x.fap", "--to", "loopback"]);
    assert!(!run.status.success());
    assert!(
        stderr(&run).contains("/nonexistent/x.fap"),
        "{}",
        stderr(&run)
    );
}

#[test]
fn demo_streams_through_the_link_layer() {
    // The demo keeps what it writes: into a temporary --out, not the working directory.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let run = fapstream_ok(&[
        "demo", "--people", "4", "--frames", "30", "--rate", "100", "--out", out,
    ]);
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(text.contains("decoded equal by the receiver"), "{text}");
    assert!(text.contains("read back equal"), "{text}");
    assert!(text.contains("simulated head"), "{text}");
}

#[test]
fn ctrl_c_fades_to_neutral_and_closes_the_recording_complete() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("interrupted.fap");
    let to = format!("file://{}", out_path.display());
    let mut child = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(["stream", "--to", &to, "--fps", "100", "--duration", "60s"])
        .args(["--play", "smile:ms=20000", "--no-realtime"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until frames are being recorded (the built-in face is fitted first).
    let started = std::time::Instant::now();
    while std::fs::metadata(&out_path).map_or(true, |m| m.len() < 2000) {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(60),
            "no frames recorded"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "exit {status:?}: {err}");
    // The file is complete (it parses to the end) and its last frame is the neutral face.
    let read = fapstream::fap::text::read_fap_file(&out_path).unwrap();
    let frames = &read.file.frames;
    assert!(frames.len() > 20, "{} frames recorded", frames.len());
    let peak = frames
        .iter()
        .flat_map(|f| (3..=68).filter_map(|n| f.values.get(n)).map(i32::abs))
        .max()
        .unwrap();
    assert!(peak > 0, "the smile moved some FAP");
    let last = &frames[frames.len() - 1].values;
    for n in last.mask.iter().filter(|&n| n >= 3) {
        let v = last.get(n).unwrap_or(0);
        assert!(v.abs() <= 1, "FAP {n} = {v} at the end");
    }
}
