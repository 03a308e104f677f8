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
        use std::io::BufRead;
        use std::process::Stdio;
        let mut child = Command::new(fapstream_bin())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start fapstream");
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
