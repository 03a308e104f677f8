//! One way to say things on the command line (issue #17 item 9), through the real binary:
//! one duration grammar, one `--fps`, host names resolved, addresses checked before the
//! model is fitted, and each cause of an error printed once.

#[path = "../cli_support/mod.rs"]
mod cli_support;

use std::net::UdpSocket;
use std::time::Duration;

use cli_support::{Running, fapstream, free_udp_port, stderr};

/// The message of every refused bare number, wherever a duration is expected.
const NO_UNIT: &str = "give a unit (us, ms, s, m or h), e.g. 10s or 500ms";

const HEAD3: &str = "examples/heads/head3.toml";

/// Runs `args`, which must fail, and gives its stderr (checked for panics).
fn refused(args: &[&str]) -> String {
    let out = fapstream(args);
    let err = stderr(&out);
    assert!(
        !out.status.success(),
        "fapstream {args:?} succeeded:\n{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn every_duration_takes_the_same_grammar_and_refuses_a_bare_number() {
    let listen = format!("udp://127.0.0.1:{}", free_udp_port());
    for args in [
        vec!["stream", "--to", "loopback", "--duration", "10"],
        vec!["trial", "--profile", HEAD3, "--duration", "10"],
        vec!["sim", "--listen", &listen, "--duration", "10"],
    ] {
        let err = refused(&args);
        assert!(
            err.contains("'10' for '--duration <DURATION>'") && err.contains(NO_UNIT),
            "{args:?}: {err}"
        );
    }
    // The same grammar inside a link spec (trial --link, sim --link) and a clip spec.
    let err = refused(&["trial", "--profile", HEAD3, "--link", "drop_at=5"]);
    assert!(err.contains(&format!("drop_at=5: {NO_UNIT}")), "{err}");
    let err = refused(&["sim", "--listen", &listen, "--link", "latency=5"]);
    assert!(err.contains(&format!("latency=5: {NO_UNIT}")), "{err}");
    let err = refused(&["stream", "--to", "loopback", "--play", "smile:hold=600"]);
    assert!(err.contains(&format!("hold=600: {NO_UNIT}")), "{err}");
    // Negative and zero durations, both spellings of the option.
    for args in [
        ["stream", "--to", "loopback", "--duration", "-5s"],
        ["stream", "--to", "loopback", "--duration=-5s", "--json"],
    ] {
        let err = refused(&args);
        assert!(err.contains("a duration cannot be negative"), "{err}");
    }
    let err = refused(&["trial", "--profile", HEAD3, "--duration", "0ms"]);
    assert!(err.contains("the duration must be above 0"), "{err}");
}

#[test]
fn a_duration_with_a_unit_runs_in_any_unit() {
    // 0.4 s written as minutes: the listener runs and ends by itself.
    let port = free_udp_port();
    let out = fapstream(&[
        "sim",
        "--listen",
        &format!("udp://127.0.0.1:{port}"),
        "--duration",
        "0.00667m",
        "--link",
        "latency=1500us,jitter=0.5ms",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn fps_is_one_type_with_one_range_and_one_message_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let out_fap = dir.path().join("x.fap");
    let out_dir = dir.path().join("data");
    let (out_fap, out_dir) = (out_fap.to_str().unwrap(), out_dir.to_str().unwrap());
    let commands: Vec<Vec<&str>> = vec![
        vec!["stream", "--to", "loopback"],
        vec!["play", "examples/none.fap", "--to", "loopback"],
        vec!["trial", "--profile", HEAD3],
        vec!["demo"],
        vec!["fap", "extract", "--out", out_fap],
        vec!["dataset", "builtin", "--out", out_dir],
        vec![
            "dataset",
            "from-model",
            "sfm",
            "--source",
            out_dir,
            "--out",
            out_dir,
        ],
    ];
    for cmd in &commands {
        for (value, says) in [
            ("-5", "frames per second must be 1..=10000"),
            ("0", "frames per second must be 1..=10000"),
            ("10001", "frames per second must be 1..=10000"),
            (
                "29.97",
                "frames per second must be a whole number, 1..=10000",
            ),
            (
                "fast",
                "expected a whole number of frames per second, 1..=10000",
            ),
        ] {
            let mut split = cmd.clone();
            split.extend(["--fps", value]);
            let joined_flag = format!("--fps={value}");
            let mut joined = cmd.clone();
            joined.push(&joined_flag);
            let (a, b) = (refused(&split), refused(&joined));
            assert_eq!(a, b, "{cmd:?} --fps {value} and --fps={value} differ");
            assert!(
                a.contains(&format!(
                    "invalid value '{value}' for '--fps <FPS>': {says}"
                )),
                "{cmd:?} --fps {value}: {a}"
            );
        }
    }
    // demo's former --rate is the same option.
    let err = refused(&["demo", "--rate", "-5"]);
    assert!(err.contains("frames per second must be 1..=10000"), "{err}");
}

#[test]
fn localhost_is_accepted_where_a_host_is() {
    // stream: a sink at udp://localhost and the control port at localhost, both resolved.
    let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
    receiver
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let port = receiver.local_addr().unwrap().port();
    let control = free_udp_port();
    let to = format!("udp://localhost:{port}?hb=0");
    let control_arg = format!("localhost:{control}");
    let out = fapstream(&[
        "stream",
        "--to",
        &to,
        "--control",
        &control_arg,
        "--duration",
        "300ms",
        "--people",
        "2",
        "--no-realtime",
        // A plain receiver never answers: a one-way destination.
        "--one-way",
    ]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(&format!("control: listening on 127.0.0.1:{control}")),
        "{err}"
    );
    let mut buf = [0u8; 2048];
    let (n, _) = receiver
        .recv_from(&mut buf)
        .expect("a datagram from stream --to udp://localhost");
    assert!(n > 0);

    // sim --listen udp://localhost:PORT binds what localhost resolves to (127.0.0.1 here).
    let port = free_udp_port();
    let listen = format!("udp://localhost:{port}");
    let sim = Running::start(&["sim", "--listen", &listen, "--duration", "3s"]);
    assert!(
        sim.wait_for_stderr("listening on", Duration::from_secs(30)),
        "sim --listen {listen} did not start"
    );
    let taken = UdpSocket::bind(("127.0.0.1", port));
    assert!(
        taken.is_err(),
        "sim --listen {listen} did not bind 127.0.0.1:{port}"
    );
}

#[test]
fn address_errors_come_before_the_model_is_fitted() {
    for (to, says) in [
        ("udp://nope", "expected HOST:PORT"),
        (
            "udp://nope.invalid:9000",
            "cannot resolve the host \"nope.invalid\"",
        ),
        ("udp://localhost:0", "port must be 1..=65535"),
        ("tcp://x", "unknown"),
        (
            "file:///nonexistent-dir/x.fap",
            "the recording's directory /nonexistent-dir does not exist",
        ),
    ] {
        let out = fapstream(&["stream", "--to", to, "--people", "2"]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{to}: {err}");
        assert!(
            err.contains(&format!("--to {to}")) && err.contains(says),
            "{to}: {err}"
        );
        // The fit prints "built-in face: ..." when it starts: it never did.
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            !text.contains("built-in face"),
            "{to}: fitted first:\n{text}"
        );
    }
    let err = refused(&[
        "stream",
        "--to",
        "loopback",
        "--control",
        "nope.invalid:7878",
    ]);
    assert!(
        err.contains("'nope.invalid:7878' for '--control <CONTROL>'")
            && err.contains("cannot resolve the host"),
        "{err}"
    );
    // play checks its sinks before it reads the recording.
    let err = refused(&["play", "missing.fap", "--to", "udp://nope.invalid:9000"]);
    assert!(
        err.contains("--to udp://nope.invalid:9000") && !err.contains("missing.fap"),
        "{err}"
    );
}

#[test]
fn keygen_over_an_existing_file_names_the_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lab.key");
    let p = path.to_str().unwrap();
    assert!(fapstream(&["keygen", p]).status.success());
    let err = refused(&["keygen", p]);
    assert_eq!(err.matches("File exists").count(), 1, "{err}");
    assert_eq!(err.matches(p).count(), 1, "{err}");
    assert!(
        err.contains(&format!("key file {p}: File exists (os error 17)")),
        "{err}"
    );
    // A cause from the library's file errors, once too.
    let err = refused(&[
        "sim",
        "--listen",
        "udp://127.0.0.1:1",
        "--keyfile",
        "/nonexistent/k",
    ]);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
}

#[test]
fn typed_parse_errors_say_what_is_wrong() {
    let err = refused(&["keygen", "/tmp/unused.key", "--device", "00zz"]);
    assert!(
        err.contains("'00zz' for '--device <DEVICE>': `z` is not a hex digit (at character 3)"),
        "{err}"
    );
    let err = refused(&["stream", "--to", "loopback", "--geometry", "p0"]);
    assert!(err.contains("\"p0\": expected PERSON=WEIGHT"), "{err}");
    let err = refused(&[
        "stream",
        "--to",
        "loopback",
        "--play",
        "smile:ms=100,hold=200ms",
    ]);
    assert!(err.contains("longer than the clip"), "{err}");
}
