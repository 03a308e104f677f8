//! Running the `fapstream` binary from the CLI tests, and the waits those tests share.

#![allow(dead_code)]

use std::process::{Command, Output};

/// Runs `fapstream` with `args` and returns what it did, success or not.
pub fn fapstream(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(args)
        .output()
        .expect("run fapstream")
}

/// Runs `fapstream` with `args`, failing the test with its stderr unless it succeeds.
pub fn fapstream_ok(args: &[&str]) -> Output {
    let out = fapstream(args);
    assert!(
        out.status.success(),
        "fapstream {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The stderr of a run, as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The `fapstream` binary: `FAPSTREAM_BIN` when set (inside the CAN VM, where the binary is
/// copied in), else the one Cargo built for this test.
pub fn fapstream_bin() -> std::path::PathBuf {
    std::env::var_os("FAPSTREAM_BIN")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| env!("CARGO_BIN_EXE_fapstream").into())
}

/// Waits until `cond` holds, looking every 5 ms for up to `timeout`; whether it held.
pub fn wait_for(timeout: std::time::Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = std::time::Instant::now() + timeout;
    while std::time::Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    cond()
}

/// A port no socket on 127.0.0.1 had a moment ago (for a process to bind).
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free UDP port on 127.0.0.1")
        .port()
}

/// `fapstream stream --to TO --play smile --duration 120s --people 3 --no-realtime` and
/// `extra`, running: a performance a test stops (Ctrl-C, SIGKILL) when it has seen enough.
pub fn perform_smile(to: &str, extra: &[&str]) -> Running {
    let mut args = vec![
        "stream",
        "--to",
        to,
        "--play",
        "smile",
        "--duration",
        "120s",
        "--people",
        "3",
        "--no-realtime",
    ];
    args.extend_from_slice(extra);
    Running::start(&args)
}

/// `fapstream relay --from udp://127.0.0.1:P --to TO --json` started (its source ready),
/// and an upstream `fapstream stream --to udp://127.0.0.1:P --play smile` performing into
/// it: a performer a test can stop mid-run (SIGKILL the second) while the relay lives on.
pub fn relay_with_performer(to: &str) -> (Running, Running) {
    let from = format!("udp://127.0.0.1:{}", free_udp_port());
    let relay = start_relay(&["--from", &from, "--to", to, "--json"]);
    let performer = perform_smile(&from, &[]);
    (relay, performer)
}

/// Starts `fapstream relay ARGS...` and waits (up to 30 s) until its source is ready.
pub fn start_relay(args: &[&str]) -> Running {
    let mut all = vec!["relay"];
    all.extend_from_slice(args);
    let relay = Running::start(&all);
    assert!(
        relay.wait_for_stderr("relay: from", std::time::Duration::from_secs(60)),
        "the relay did not start: fapstream {all:?}"
    );
    relay
}

/// [`start_relay`] with `--from FROM`, `--to` each of `to`, `--until-idle IDLE --duration
/// 120s --no-realtime --json` and `extra`: a relay that ends on its own once its source has
/// been silent for `idle`, with its summary as JSON on stdout.
pub fn relay_until_idle(from: &str, to: &[&str], idle: &str, extra: &[&str]) -> Running {
    let mut args = vec!["--from", from];
    for t in to {
        args.extend(["--to", t]);
    }
    args.extend([
        "--until-idle",
        idle,
        "--duration",
        "120s",
        "--no-realtime",
        "--json",
    ]);
    args.extend_from_slice(extra);
    start_relay(&args)
}

/// What a finished process printed.
#[derive(Debug)]
pub struct Finished {
    /// Its exit status.
    pub status: std::process::ExitStatus,
    /// Its stdout.
    pub stdout: String,
    /// Its stderr.
    pub stderr: String,
}

impl Finished {
    /// The stdout as JSON, failing the test with both outputs unless it succeeded and parses.
    pub fn json(&self, what: &str) -> serde_json::Value {
        assert!(
            self.status.success(),
            "{what} failed ({}):\n{}",
            self.status,
            self.stderr
        );
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!(
                "{what}: stdout is not JSON ({e}):\n{}\nstderr:\n{}",
                self.stdout, self.stderr
            )
        })
    }
}

/// A `fapstream` process running in the background, its stdout and stderr read as they come.
pub struct Running {
    child: std::process::Child,
    lines: crossbeam_channel::Receiver<String>,
    readers: Vec<std::thread::JoinHandle<String>>,
}

impl Running {
    /// Starts `fapstream args...` ([`fapstream_bin`]).
    pub fn start(args: &[&str]) -> Running {
        Running::start_in(args, std::path::Path::new("."))
    }

    /// Starts `fapstream args...` ([`fapstream_bin`]) in the directory `dir`.
    pub fn start_in(args: &[&str], dir: &std::path::Path) -> Running {
        Running::start_program_in(&fapstream_bin(), args, dir)
    }

    /// Starts `program args...` (another product's binary, e.g. a router).
    pub fn start_program(program: &std::path::Path, args: &[&str]) -> Running {
        Running::start_program_in(program, args, std::path::Path::new("."))
    }

    /// Starts `program args...` in the directory `dir`.
    fn start_program_in(
        program: &std::path::Path,
        args: &[&str],
        dir: &std::path::Path,
    ) -> Running {
        use std::io::BufRead;
        use std::process::Stdio;
        let mut child = Command::new(program)
            .args(args)
            .current_dir(dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("start {}: {e}", program.display()));
        let (tx, lines) = crossbeam_channel::unbounded();
        let err = child.stderr.take().expect("piped stderr");
        let out = child.stdout.take().expect("piped stdout");
        let readers = vec![
            std::thread::spawn(move || {
                let mut s = String::new();
                std::io::Read::read_to_string(&mut std::io::BufReader::new(out), &mut s).ok();
                s
            }),
            std::thread::spawn(move || {
                let mut all = String::new();
                for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                    let _ = tx.send(line.clone());
                    all.push_str(&line);
                    all.push('\n');
                }
                all
            }),
        ];
        Running {
            child,
            lines,
            readers,
        }
    }

    /// Waits up to `timeout` for a stderr line containing `needle`.
    pub fn wait_for_stderr(&self, needle: &str, timeout: std::time::Duration) -> bool {
        self.stderr_line(needle, timeout).is_some()
    }

    /// Waits up to `timeout` for a stderr line containing `needle`, and returns it.
    pub fn stderr_line(&self, needle: &str, timeout: std::time::Duration) -> Option<String> {
        let until = std::time::Instant::now() + timeout;
        while let Some(left) = until.checked_duration_since(std::time::Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(line) if line.contains(needle) => return Some(line),
                Ok(_) => {}
                Err(_) => return None,
            }
        }
        None
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends SIGINT (what Ctrl-C does) and waits for the process to end.
    pub fn interrupt(mut self) -> Finished {
        // SAFETY: signalling our own child, which has not been waited for yet.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
        self.finish()
    }

    /// Waits for the process to end on its own.
    pub fn finish(&mut self) -> Finished {
        let status = self.child.wait().expect("wait for fapstream");
        let mut texts = self.readers.drain(..).map(|r| r.join().unwrap_or_default());
        let stdout = texts.next().unwrap_or_default();
        let stderr = texts.next().unwrap_or_default();
        Finished {
            status,
            stdout,
            stderr,
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        // A test that failed half-way leaves no process behind.
        if self.readers.is_empty() {
            return;
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The arguments of a short `fapstream stream` run: a smile from the built-in face fitted
/// from 3 people, at 100 Hz for `duration`, to every address in `to`, without real-time
/// priority, with its summary as JSON on stdout.
pub fn smile_args(to: &[&str], duration: &str) -> Vec<String> {
    smile_args_at(to, "100", duration)
}

/// [`smile_args`] at `fps` frames a second.
pub fn smile_args_at(to: &[&str], fps: &str, duration: &str) -> Vec<String> {
    let mut args = vec!["stream".to_string()];
    for t in to {
        args.extend(["--to".to_string(), t.to_string()]);
    }
    args.extend(
        [
            "--fps",
            fps,
            "--duration",
            duration,
            "--play",
            "smile",
            "--people",
            "3",
            "--no-realtime",
            "--json",
        ]
        .map(String::from),
    );
    args
}

/// Runs [`smile_args`] and returns what it did, success or not.
pub fn smile_run(to: &[&str], duration: &str) -> Output {
    smile_run_at(to, "100", duration)
}

/// Runs [`smile_args_at`] and returns what it did, success or not.
pub fn smile_run_at(to: &[&str], fps: &str, duration: &str) -> Output {
    fapstream(&str_args(&smile_args_at(to, fps, duration)))
}

/// Starts [`smile_args`] in the background.
pub fn smile_start(to: &[&str], duration: &str) -> Running {
    Running::start(&str_args(&smile_args(to, duration)))
}

/// Runs [`smile_args`] and returns its JSON summary, failing the test with its stderr
/// unless it succeeds.
pub fn smile_summary(to: &[&str], duration: &str) -> serde_json::Value {
    let out = fapstream_ok(&str_args(&smile_args(to, duration)));
    serde_json::from_slice(&out.stdout).expect("the stream's JSON summary")
}

fn str_args(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Checks that a relay's source summary (`"source"` of its JSON) rejected no stream message
/// as malformed, unauthenticated, stale, duplicate or stopped; `ctx` goes with a failure.
pub fn assert_nothing_rejected(source: &serde_json::Value, ctx: &str) {
    for reason in [
        "malformed",
        "unauthenticated",
        "stale",
        "duplicate",
        "stopped",
    ] {
        let count = source
            .pointer(&format!("/rejected/{reason}"))
            .and_then(serde_json::Value::as_u64);
        assert_eq!(count, Some(0), "{reason}: {ctx}");
    }
}

/// A sample file written by another program (`../shared/data/fap-samples/NAME`, beside the
/// checkout), or None after printing why the test is SKIPPED.
pub fn fap_sample(name: &str) -> Option<std::path::PathBuf> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/fap-samples")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        println!("SKIPPED: ../shared/data/fap-samples/{name} not found");
        None
    }
}

/// The number at `path` in `v`, failing the test with `v` when absent.
pub fn n(v: &serde_json::Value, path: &str) -> u64 {
    v.pointer(path)
        .and_then(serde_json::Value::as_u64)
        .unwrap_or_else(|| panic!("{path} missing in {v:#}"))
}

/// Asserts that a host run failed saying its head fails the host's signature checks, and
/// returns its JSON summary.
pub fn assert_fails_signatures(host: &Finished) -> serde_json::Value {
    assert!(!host.status.success(), "{}", host.stderr);
    assert!(
        host.stderr.contains("FAILS OUR SIGNATURES"),
        "{}",
        host.stderr
    );
    serde_json::from_str(&host.stdout).expect("the JSON summary")
}

/// The sum of a host's signature rejections (`device.auth` of a sink in its JSON summary).
pub fn host_auth_total(device: &serde_json::Value) -> u64 {
    [
        "unsigned",
        "unknown_key",
        "replayed",
        "bad_tag",
        "unverifiable",
    ]
    .iter()
    .map(|k| n(device, &format!("/auth/{k}")))
    .sum()
}
