//! Running the `fapstream` binary from the CLI tests.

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
    let relay = Running::start(&["relay", "--from", &from, "--to", to, "--json"]);
    assert!(
        relay.wait_for_stderr("relay: from", std::time::Duration::from_secs(30)),
        "the relay did not start"
    );
    let performer = perform_smile(&from, &[]);
    (relay, performer)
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
        Running::start_program(&fapstream_bin(), args)
    }

    /// Starts `program args...` (another product's binary, e.g. a router).
    pub fn start_program(program: &std::path::Path, args: &[&str]) -> Running {
        use std::io::BufRead;
        use std::process::Stdio;
        let mut child = Command::new(program)
            .args(args)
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
    let mut args = vec!["stream".to_string()];
    for t in to {
        args.extend(["--to".to_string(), t.to_string()]);
    }
    args.extend(
        [
            "--fps",
            "100",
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

/// Runs [`smile_args`] and returns its JSON summary, failing the test with its stderr
/// unless it succeeds.
pub fn smile_summary(to: &[&str], duration: &str) -> serde_json::Value {
    let args = smile_args(to, duration);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = fapstream_ok(&args);
    serde_json::from_slice(&out.stdout).expect("the stream's JSON summary")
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

/// Waits until `cond` holds, up to `timeout`.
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

/// `fapstream relay --from FROM --to TO... --until-idle 1s --duration 120s --no-realtime
/// --json`, started and its source ready.
pub fn start_relay(from: &str, to: &[&str]) -> Running {
    let mut args = vec!["relay", "--from", from];
    for t in to {
        args.extend(["--to", t]);
    }
    args.extend([
        "--until-idle",
        "1s",
        "--duration",
        "120s",
        "--no-realtime",
        "--json",
    ]);
    let relay = Running::start(&args);
    assert!(
        relay.wait_for_stderr("relay: from", std::time::Duration::from_secs(60)),
        "the relay did not start: {args:?}"
    );
    relay
}

/// Asserts that a relay's source (`"source"` of its summary) rejected no frame for any
/// reason.
pub fn assert_nothing_rejected(source: &serde_json::Value, ctx: &str) {
    for reason in [
        "malformed",
        "unauthenticated",
        "stale",
        "duplicate",
        "stopped",
    ] {
        assert_eq!(
            n(source, &format!("/rejected/{reason}")),
            0,
            "{reason}: {ctx}"
        );
    }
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
