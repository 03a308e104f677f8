//! Running one command of the docs by its [`Plan`].

use std::collections::HashMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serialport::SerialPort;

use crate::cli_support::Running;
use crate::extract::words;
use crate::plans::{Entry, Plan, Setup};

/// The simulated head3's unique id (its Hello's), which a key file names with `--device`.
const HEAD3_ID: &str = "8b29214672c2b590";

/// Ready lines and pages are waited for this long.
const READY: Duration = Duration::from_secs(60);

/// The scratch directory and the free ports given so far, by the port the docs write.
pub struct Ctx {
    dir: PathBuf,
    ports: HashMap<u16, u16>,
}

/// What a finished run left.
struct Done {
    ok: bool,
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Ctx {
    /// Commands run in `dir`.
    pub fn new(dir: &Path) -> Ctx {
        Ctx {
            dir: dir.to_path_buf(),
            ports: HashMap::new(),
        }
    }

    /// Runs `cmd` by `entry`'s plan; says what was checked, or why it failed.
    pub fn perform(&mut self, cmd: &str, entry: &Entry) -> Result<String, String> {
        for s in entry.setup {
            self.setup(s)?;
        }
        match &entry.plan {
            Plan::Ok(secs) => self.expect_ok(cmd, *secs).map(|_| "ran".into()),
            Plan::Espeak => {
                if !Path::new("/usr/bin/espeak-ng").exists() {
                    return Ok(
                        "SKIPPED: espeak-ng is not installed (apt-get install espeak-ng)".into(),
                    );
                }
                self.expect_ok(cmd, 180).map(|_| "ran (espeak-ng)".into())
            }
            Plan::Refused { device, says } => {
                if Path::new(device).exists() {
                    return Ok(format!(
                        "SKIPPED: {device} exists here, and the test drives no real hardware"
                    ));
                }
                let d = self.run(cmd, 60)?;
                if d.ok || !d.stderr.contains(says) {
                    return Err(format!(
                        "expected a refusal saying {says:?}; {}",
                        d.describe()
                    ));
                }
                Ok(format!(
                    "refused: {}",
                    d.stderr.trim().lines().last().unwrap_or("")
                ))
            }
            Plan::Serves(ready) => {
                let argv = self.argv(cmd)?;
                self.serve(&argv, ready)
                    .map(|_| format!("served ({ready:?})"))
            }
            Plan::ListenPty => {
                let (_master, slave) = serialport::TTYPort::pair()
                    .map_err(|e| format!("no pseudo-terminal pair: {e}"))?;
                let path = slave.name().ok_or("a pty without a name")?;
                let argv = self.argv(&cmd.replace("/dev/pts/3", &path))?;
                self.serve(&argv, "listening on")
                    .map(|_| format!("served on {path}"))
            }
            Plan::Peer { peer, ready } => {
                let argv = self.argv(peer)?;
                let peer_run = self.start(&argv);
                if !peer_run.wait_for_stderr(ready, READY) {
                    return Err(format!("the peer `{peer}` never printed {ready:?}"));
                }
                let d = self.run(cmd, 120);
                stop(peer_run, peer)?;
                let d = d?;
                if !d.ok {
                    return Err(d.describe());
                }
                Ok(format!("ran against `{peer}`"))
            }
            Plan::SerialHead => self.serial_head(cmd),
            Plan::Control => self.control(cmd),
            Plan::View => self.view(cmd),
            Plan::Covered(file, needles) => covered(file, needles),
            Plan::Cargo => self.cargo(cmd),
        }
    }

    /// A free port for the docs' `port` (the same one all run long).
    fn port(&mut self, port: u16) -> u16 {
        *self.ports.entry(port).or_insert_with(free_port)
    }

    /// `cmd`'s arguments after `fapstream`, every local port substituted.
    fn argv(&mut self, cmd: &str) -> Result<Vec<String>, String> {
        let w = words(cmd);
        if w.first().map(String::as_str) != Some("fapstream") {
            return Err(format!("`{cmd}` is not a fapstream command"));
        }
        Ok(w[1..].iter().map(|a| self.substitute(a)).collect())
    }

    /// `arg` with each `127.0.0.1:PORT` and `0.0.0.0:PORT` on a free port.
    fn substitute(&mut self, arg: &str) -> String {
        let mut out = arg.to_string();
        for host in ["127.0.0.1:", "0.0.0.0:"] {
            let mut from = 0;
            while let Some(i) = out[from..].find(host).map(|i| i + from) {
                let start = i + host.len();
                let end = out[start..]
                    .find(|c: char| !c.is_ascii_digit())
                    .map_or(out.len(), |j| start + j);
                let Ok(p) = out[start..end].parse::<u16>() else {
                    from = start;
                    continue;
                };
                let q = self.port(p).to_string();
                out.replace_range(start..end, &q);
                from = start + q.len();
            }
        }
        out
    }

    fn start(&self, argv: &[String]) -> Running {
        let args: Vec<&str> = argv.iter().map(String::as_str).collect();
        Running::start_in(&args, &self.dir)
    }

    /// Runs `cmd` to its end, killed after `secs`.
    fn run(&mut self, cmd: &str, secs: u64) -> Result<Done, String> {
        let argv = self.argv(cmd)?;
        let mut child = Command::new(env!("CARGO_BIN_EXE_fapstream"))
            .args(&argv)
            .current_dir(&self.dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("start: {e}"))?;
        let mut out = child.stdout.take().expect("piped");
        let mut err = child.stderr.take().expect("piped");
        let o = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        let r = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        });
        let until = Instant::now() + Duration::from_secs(secs);
        let status = loop {
            if let Some(s) = child.try_wait().map_err(|e| e.to_string())? {
                break Some(s);
            }
            if Instant::now() > until {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let done = Done {
            ok: status.is_some_and(|s| s.success()),
            code: status.and_then(|s| s.code()),
            stdout: o.join().unwrap_or_default(),
            stderr: r.join().unwrap_or_default(),
        };
        if status.is_none() {
            return Err(format!("still running after {secs} s; {}", done.describe()));
        }
        Ok(done)
    }

    fn expect_ok(&mut self, cmd: &str, secs: u64) -> Result<(), String> {
        let d = self.run(cmd, secs)?;
        if d.ok { Ok(()) } else { Err(d.describe()) }
    }

    /// Starts `argv`, waits for `ready` on its stderr, stops it with SIGINT.
    fn serve(&self, argv: &[String], ready: &str) -> Result<(), String> {
        let r = self.start(argv);
        if !r.wait_for_stderr(ready, READY) {
            let f = r.interrupt();
            return Err(format!("never printed {ready:?}; stderr:\n{}", f.stderr));
        }
        stop(r, &argv.join(" "))
    }

    /// `/dev/ttyACM0` as a pty whose far end a `sim --listen serial://` serves.
    fn serial_head(&mut self, cmd: &str) -> Result<String, String> {
        let pair = || serialport::TTYPort::pair().map_err(|e| format!("no pty pair: {e}"));
        let ((sim_master, sim_slave), (host_master, host_slave)) = (pair()?, pair()?);
        let modem = NullModem::join(sim_master, host_master)?;
        let sim_path = sim_slave.name().ok_or("pty name")?;
        let host_path = host_slave.name().ok_or("pty name")?;
        let sim = self.start(&[
            "sim".into(),
            "--listen".into(),
            format!("serial://{sim_path}?baud=115200"),
        ]);
        if !sim.wait_for_stderr("listening on", READY) {
            return Err("the simulated head never listened".into());
        }
        let d = self.run(&cmd.replace("/dev/ttyACM0", &host_path), 120);
        stop(sim, "sim --listen serial://")?;
        drop(modem);
        let d = d?;
        if !d.ok {
            return Err(d.describe());
        }
        Ok(format!(
            "ran on {host_path}, served by sim --listen serial://{sim_path}"
        ))
    }

    /// A `control` command against a stream this test runs with `--control`.
    fn control(&mut self, cmd: &str) -> Result<String, String> {
        let addr = words(cmd)
            .windows(2)
            .find(|w| w[0] == "--control")
            .map(|w| self.substitute(&w[1]))
            .ok_or("a control command without --control")?;
        let stream = self.start(&[
            "stream".into(),
            "--to".into(),
            "loopback?profile=examples/heads/head3.toml".into(),
            "--play".into(),
            "smile".into(),
            "--duration".into(),
            "60s".into(),
            "--people".into(),
            "3".into(),
            "--no-realtime".into(),
            "--control".into(),
            addr,
        ]);
        if !stream.wait_for_stderr("control: listening", READY) {
            return Err("the stream's control port never listened".into());
        }
        let d = self.run(cmd, 60);
        drop(stream.interrupt());
        let d = d?;
        if !d.ok {
            return Err(d.describe());
        }
        Ok(format!(
            "answered: {}",
            d.stdout.trim().lines().next().unwrap_or("")
        ))
    }

    /// A `--view` stream: its page is fetched while it runs.
    fn view(&mut self, cmd: &str) -> Result<String, String> {
        let argv = self.argv(cmd)?;
        let addr = argv
            .windows(2)
            .find(|w| w[0] == "--view")
            .map(|w| w[1].clone())
            .ok_or("no --view")?;
        let r = self.start(&argv);
        let until = Instant::now() + READY;
        let page = loop {
            if let Some(p) = get_page(&addr) {
                break p;
            }
            if Instant::now() > until {
                let f = r.interrupt();
                return Err(format!("no page at http://{addr}/; stderr:\n{}", f.stderr));
            }
            std::thread::sleep(Duration::from_millis(200));
        };
        stop(r, cmd)?;
        if !page.starts_with("HTTP/1.1 200") || !page.to_lowercase().contains("<html") {
            return Err(format!("http://{addr}/ answered:\n{page}"));
        }
        Ok(format!("page served at http://{addr}/"))
    }

    fn cargo(&mut self, cmd: &str) -> Result<String, String> {
        let w: Vec<String> = words(cmd)
            .into_iter()
            .skip_while(|w| w.contains('='))
            .collect();
        let root = crate::root();
        let arg = |flag: &str| w.windows(2).find(|p| p[0] == flag).map(|p| p[1].clone());
        let base = if arg("-p").as_deref() == Some("fapstream-protocol") {
            root.join("firmware-protocol")
        } else {
            root.clone()
        };
        match w.get(1).map(String::as_str) {
            Some("run") if w.ends_with(&["--".into(), "demo".into()]) => {
                self.expect_ok("fapstream demo", 300)?;
                // The README promises the pictures' page in demo-out/ (issue #23 item 1).
                let index = self.dir.join("demo-out/index.html");
                if self.dir.join("demo-out").exists() && !index.is_file() {
                    return Err("demo-out/ has no index.html".into());
                }
                Ok("ran `fapstream demo`".into())
            }
            Some("run") => match arg("--example") {
                Some(x) if crate::root().join(format!("examples/{x}.rs")).is_file() => {
                    covered("tests/docs_examples.rs", &[&format!("run(\"{x}\"")])
                }
                Some(x) => Err(format!("there is no examples/{x}.rs")),
                None => Err("a cargo run this test does not know".into()),
            },
            Some("test") if w.contains(&"--workspace".into()) => {
                let ci =
                    std::fs::read_to_string(root.join(".ci/run")).map_err(|e| e.to_string())?;
                let last = ci
                    .lines()
                    .rev()
                    .find(|l| l.starts_with("cargo test"))
                    .unwrap_or("");
                if last.trim() == cmd {
                    Ok("the same as .ci/run's test step".into())
                } else {
                    Err(format!(".ci/run's test step is `{last}`"))
                }
            }
            Some("test") => {
                let t = arg("--test").ok_or("cargo test without --test")?;
                let (file, dir) = (
                    base.join(format!("tests/{t}.rs")),
                    base.join(format!("tests/{t}/main.rs")),
                );
                if file.exists() || dir.exists() {
                    Ok(format!("test target {t} exists"))
                } else {
                    Err(format!("no test target {t} under {}", crate::shown(&base)))
                }
            }
            Some("bench") => {
                let b = arg("--bench").ok_or("cargo bench without --bench")?;
                let file = base.join(format!("benches/{b}.rs"));
                if file.exists() {
                    Ok(format!(
                        "bench {b} exists (benches are run by hand, in release)"
                    ))
                } else {
                    Err(format!("no bench {}", crate::shown(&file)))
                }
            }
            _ => Err("a cargo command this test does not know".into()),
        }
    }

    fn setup(&mut self, s: &Setup) -> Result<(), String> {
        let at = |name: &str| self.dir.join(name);
        let write = |name: &str, bytes: &[u8]| {
            std::fs::write(at(name), bytes).map_err(|e| format!("{name}: {e}"))
        };
        match s {
            Setup::Absent(name) => {
                let _ = std::fs::remove_file(at(name));
                Ok(())
            }
            Setup::Key(name) if at(name).exists() => Ok(()),
            Setup::Key(name) => {
                self.expect_ok(&format!("fapstream keygen {name} --device {HEAD3_ID}"), 30)
            }
            Setup::Recording(name) => self.expect_ok(
                &format!("fapstream fap extract --expression smile --seconds 1 --out {name}"),
                120,
            ),
            Setup::Pho(name) => write(
                name,
                b"_ 100\nh 60\n@ 80 50 120\nl 70\n@U 180 50 110\n_ 100\n",
            ),
            Setup::Cues(name) => write(name, b"0.00\tX\n0.10\tC\n0.25\tB\n0.40\tF\n0.60\tX\n"),
            Setup::Wav(name) => {
                // One second of silence at 22,050 Hz, through the speech layer's WAV writer.
                let quiet = fapstream::speech::wav::Audio {
                    rate: 22_050,
                    samples: vec![0; 22_050],
                };
                write(name, &quiet.to_wav_bytes())
            }
        }
    }
}

impl Done {
    fn describe(&self) -> String {
        format!(
            "exit {:?}\nstdout:\n{}\nstderr:\n{}",
            self.code,
            tail(&self.stdout),
            tail(&self.stderr)
        )
    }
}

/// The last 40 lines of `s`.
fn tail(s: &str) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(40)..].join("\n")
}

/// Stops a command that runs until stopped; it must end cleanly (no panic, no signal).
fn stop(r: Running, what: &str) -> Result<(), String> {
    let f = r.interrupt();
    if f.stderr.contains("panicked") || f.status.code().is_none() {
        return Err(format!(
            "`{what}` did not stop cleanly ({}):\n{}",
            f.status,
            tail(&f.stderr)
        ));
    }
    Ok(())
}

/// The test file `file` exists and holds every one of `needles`.
fn covered(file: &str, needles: &[&str]) -> Result<String, String> {
    let text =
        std::fs::read_to_string(crate::root().join(file)).map_err(|e| format!("{file}: {e}"))?;
    let missing: Vec<&&str> = needles.iter().filter(|n| !text.contains(**n)).collect();
    if missing.is_empty() {
        Ok(format!("run by {file} ({})", needles.join(", ")))
    } else {
        Err(format!(
            "{file} no longer holds {missing:?}: which test runs this command now?"
        ))
    }
}

/// A port free for both TCP and UDP on 127.0.0.1 a moment ago.
fn free_port() -> u16 {
    loop {
        let t = std::net::TcpListener::bind("127.0.0.1:0").expect("a TCP port");
        let p = t.local_addr().expect("its address").port();
        if std::net::UdpSocket::bind(("127.0.0.1", p)).is_ok() {
            return p;
        }
    }
}

/// `GET /` from `addr`: the whole answer, or `None` when nothing answers yet.
fn get_page(addr: &str) -> Option<String> {
    let mut s = std::net::TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
    write!(
        s,
        "GET / HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .ok()?;
    let mut page = String::new();
    s.read_to_string(&mut page).ok()?;
    (!page.is_empty()).then_some(page)
}

/// Two pty masters joined as a null-modem cable: what one end's slave writes, the other's
/// slave reads.
struct NullModem {
    stop: Arc<AtomicBool>,
    pumps: Vec<std::thread::JoinHandle<()>>,
}

impl NullModem {
    fn join(a: serialport::TTYPort, b: serialport::TTYPort) -> Result<NullModem, String> {
        let stop = Arc::new(AtomicBool::new(false));
        let clone =
            |p: &serialport::TTYPort| p.try_clone_native().map_err(|e| format!("pty clone: {e}"));
        let (a2, b2) = (clone(&a)?, clone(&b)?);
        let pumps = [(a, b2), (b, a2)]
            .into_iter()
            .map(|(mut from, mut to)| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let _ = from.set_timeout(Duration::from_millis(20));
                    let mut buf = [0u8; 4096];
                    while !stop.load(Ordering::Relaxed) {
                        match from.read(&mut buf) {
                            Ok(n) if n > 0 => {
                                let _ = to.write_all(&buf[..n]);
                            }
                            Ok(_) => {}
                            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                            Err(_) => std::thread::sleep(Duration::from_millis(5)),
                        }
                    }
                })
            })
            .collect();
        Ok(NullModem { stop, pumps })
    }
}

impl Drop for NullModem {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for p in self.pumps.drain(..) {
            let _ = p.join();
        }
    }
}
