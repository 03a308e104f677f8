//! The programs in examples/ run, as their doc comments say: the example binaries cargo built
//! beside this test (`cargo test` builds every example; alone, `cargo build --examples`
//! first). The ones that need nothing run here to success; `talking_head` needs espeak-ng and
//! `greta_relay` an ActiveMQ broker with STOMP on 127.0.0.1:61613: each runs where that is
//! present and says SKIPPED, with the reason, where it is not.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// The example `name` as cargo built it: target/<profile>/examples/<name>.
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("this test's path");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps");
    let path = dir.join("examples").join(name);
    assert!(
        path.is_file(),
        "{} was not built: `cargo test` builds the examples (alone: `cargo build --examples`)",
        path.display()
    );
    path
}

/// Runs examples/`name`.rs to its end (killed after `limit`) and returns its stdout, failing
/// the test with both outputs unless it succeeds.
fn run(name: &str, limit: Duration) -> String {
    let mut child = Command::new(example(name))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start the example");
    let until = Instant::now() + limit;
    while child.try_wait().expect("poll").is_none() {
        if Instant::now() > until {
            let _ = child.kill();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("the example's output");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(
        out.status.success(),
        "examples/{name}.rs failed ({}):\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    println!("examples/{name}.rs:\n{stdout}");
    stdout
}

const LIMIT: Duration = Duration::from_secs(120);

#[test]
fn train_and_synth_writes_a_model_and_a_fap_file() {
    let out = run("train_and_synth", LIMIT);
    assert!(
        out.contains("saved to") && out.contains("smile.fap"),
        "{out}"
    );
}

#[test]
fn stream_udp_is_received_and_decoded() {
    let out = run("stream_udp", LIMIT);
    assert!(out.contains("the receiver decoded"), "{out}");
}

#[test]
fn custom_sink_takes_the_frames() {
    let out = run("custom_sink", LIMIT);
    assert!(
        out.contains("open_jaw") && out.contains("frames the sink took"),
        "{out}"
    );
}

#[test]
fn hil_trial_prints_what_the_head_did() {
    let out = run("hil_trial", LIMIT);
    assert!(out.contains("trial of head12"), "{out}");
}

#[test]
fn stream_smile_prints_the_serial_bytes() {
    let out = run("stream_smile", LIMIT);
    assert_eq!(
        out.lines().filter(|l| l.starts_with("frame")).count(),
        25,
        "{out}"
    );
}

#[test]
fn talking_head_records_a_sentence_where_espeak_ng_is_installed() {
    if !std::path::Path::new("/usr/bin/espeak-ng").exists() {
        println!("SKIPPED: espeak-ng is not installed (apt-get install espeak-ng)");
        return;
    }
    let out = run("talking_head", LIMIT);
    assert!(
        out.contains("phones over") && out.contains("talk.fap"),
        "{out}"
    );
}

#[test]
fn greta_relay_runs_where_a_broker_listens() {
    let addr = "127.0.0.1:61613".parse().expect("an address");
    if std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(300)).is_err() {
        println!(
            "SKIPPED: no STOMP broker on 127.0.0.1:61613 (tests/players_b runs the same relay against a broker it starts)"
        );
        return;
    }
    let out = run("greta_relay", LIMIT);
    assert!(out.contains("frames written"), "{out}");
}
