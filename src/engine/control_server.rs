//! [`ControlServer`]: newline-delimited JSON over TCP in front of a [`Controller`].
//!
//! One request per line, one reply line per request (`docs/engine.md` documents every
//! command and reply). The server owns its threads: one accepting, one per client (at most
//! [`MAX_CLIENTS`]); they end when the server is shut down or dropped. Protection of the
//! clock: each client's commands go through a [`Controller`] with a queue of its own
//! ([`Controller::with_own_queue`]: [`CLIENT_QUEUE_DEPTH`](super::CLIENT_QUEUE_DEPTH) commands, taken one per tick, a
//! command that does not fit is answered `busy`), so that a flooding client cannot delay
//! another's; `estop`, `neutral` and `resume` do not queue at all ([`Controller::operator`]);
//! a client is served at most [`MAX_REQUESTS_PER_SECOND`] requests per second (beyond that its
//! reads wait, so a flood costs little CPU); a line longer than [`MAX_LINE`] is answered
//! with an error and skipped up to its newline;
//! replies are written with a [`WRITE_TIMEOUT`], and a client that does not read them is
//! disconnected. None of this can delay a tick.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::{Map, Value, json};

use super::clip::ClipSpec;
use super::control::{ControlError, Controller, DEFAULT_FADE};
use super::operator::{OperatorCommand, RESUME_FADE};
use super::performer::StyleChange;

/// Longest request line accepted, bytes.
pub const MAX_LINE: usize = 64 * 1024;
/// Clients served at once; more are told so and closed.
pub const MAX_CLIENTS: usize = 16;
/// A reply that cannot be written within this time disconnects the client.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(1);
/// Requests one client may have answered per second; a faster client is read more slowly
/// (TCP pushes back on it), so flooding the port costs the host little CPU.
pub const MAX_REQUESTS_PER_SECOND: u32 = 200;
/// How long `estop`, `neutral` and `resume` wait for the devices' answers by default before
/// replying (a request's `wait_ms` changes it).
pub const DEFAULT_ANSWER_WAIT: Duration = Duration::from_millis(250);
/// The longest `wait_ms` a request may ask for.
const MAX_ANSWER_WAIT_MS: u64 = 5_000;
/// How often blocked reads and the accept loop look at the shutdown flag.
const POLL: Duration = Duration::from_millis(50);

/// Commands a program adds to the control port (e.g. `fapstream say`'s `say`): given a
/// command name the built-in ones do not take and the request's other fields, `None` when it
/// is not one of these either, else the reply's fields or the error's message.
pub type ExtraCommands =
    Arc<dyn Fn(&str, Map<String, Value>) -> Option<Result<Value, String>> + Send + Sync>;

/// A running control port.
pub struct ControlServer {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    accept: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for ControlServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControlServer")
            .field("addr", &self.addr)
            .finish()
    }
}

impl ControlServer {
    /// Listens on `addr` (give `127.0.0.1:PORT` unless other hosts must reach it; port 0
    /// picks a free one) and serves `controller`.
    pub fn bind(addr: SocketAddr, controller: Controller) -> std::io::Result<ControlServer> {
        Self::serve(addr, controller, None)
    }

    /// As [`ControlServer::bind`], with `extra` answering the commands the port does not know.
    pub fn bind_with(
        addr: SocketAddr,
        controller: Controller,
        extra: ExtraCommands,
    ) -> std::io::Result<ControlServer> {
        Self::serve(addr, controller, Some(extra))
    }

    fn serve(
        addr: SocketAddr,
        controller: Controller,
        extra: Option<ExtraCommands>,
    ) -> std::io::Result<ControlServer> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let accept_stop = stop.clone();
        let accept = std::thread::Builder::new()
            .name("fapstream-ctl".into())
            .spawn(move || accept_loop(listener, controller, extra, &accept_stop))?;
        Ok(ControlServer {
            addr,
            stop,
            accept: Some(accept),
        })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops accepting, disconnects every client and waits for the threads.
    pub fn shutdown(mut self) {
        self.close();
    }

    fn close(&mut self) {
        self.stop.store(true, Relaxed);
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

impl Drop for ControlServer {
    fn drop(&mut self) {
        self.close();
    }
}

fn accept_loop(
    listener: TcpListener,
    controller: Controller,
    extra: Option<ExtraCommands>,
    stop: &Arc<AtomicBool>,
) {
    let clients = Arc::new(AtomicUsize::new(0));
    let mut threads: Vec<JoinHandle<()>> = Vec::new();
    while !stop.load(Relaxed) {
        threads.retain(|t| !t.is_finished());
        match listener.accept() {
            Ok((mut stream, _)) => {
                let _ = stream.set_nonblocking(false);
                let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
                if clients.load(Relaxed) >= MAX_CLIENTS {
                    let _ = write_reply(
                        &mut stream,
                        &error_reply(None, None, "too many control clients"),
                    );
                    continue;
                }
                let own = match controller.with_own_queue() {
                    Ok(c) => c,
                    Err(e) => {
                        let _ = write_reply(&mut stream, &error_reply(None, None, &e.to_string()));
                        continue;
                    }
                };
                clients.fetch_add(1, Relaxed);
                let (c, s, n, x) = (own, stop.clone(), clients.clone(), extra.clone());
                let spawned = std::thread::Builder::new()
                    .name("fapstream-ctl-c".into())
                    .spawn(move || {
                        serve_client(stream, &c, x.as_ref(), &s);
                        n.fetch_sub(1, Relaxed);
                    });
                match spawned {
                    Ok(t) => threads.push(t),
                    Err(_) => {
                        clients.fetch_sub(1, Relaxed);
                    }
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(_) => std::thread::sleep(POLL),
        }
    }
    for t in threads {
        let _ = t.join();
    }
}

fn write_reply(stream: &mut TcpStream, reply: &Value) -> std::io::Result<()> {
    let mut line = serde_json::to_vec(reply).unwrap_or_else(|_| b"{\"ok\":false}".to_vec());
    line.push(b'\n');
    stream.write_all(&line)
}

fn serve_client(
    mut stream: TcpStream,
    controller: &Controller,
    extra: Option<&ExtraCommands>,
    stop: &AtomicBool,
) {
    if stream.set_read_timeout(Some(POLL)).is_err() {
        return;
    }
    let mut line: Vec<u8> = Vec::new();
    let mut discarding = false;
    let mut limiter = RateLimit::new(MAX_REQUESTS_PER_SECOND);
    let mut chunk = [0u8; 4096];
    while !stop.load(Relaxed) {
        let n = match stream.read(&mut chunk) {
            Ok(0) => return,
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => return,
        };
        for &b in &chunk[..n] {
            if b == b'\n' {
                if discarding {
                    discarding = false;
                } else {
                    limiter.wait_turn();
                    let reply = answer_line(controller, extra, &line);
                    if write_reply(&mut stream, &reply).is_err() {
                        return; // not reading its replies (write timeout) or gone
                    }
                }
                line.clear();
            } else if !discarding {
                if line.len() >= MAX_LINE {
                    let reply = error_reply(
                        None,
                        None,
                        &format!("line longer than {MAX_LINE} bytes; ignored up to its newline"),
                    );
                    if write_reply(&mut stream, &reply).is_err() {
                        return;
                    }
                    line.clear();
                    discarding = true;
                } else {
                    line.push(b);
                }
            }
        }
    }
}

/// At most `per_second` turns per second, in windows of 100 ms.
struct RateLimit {
    per_window: u32,
    used: u32,
    window: std::time::Instant,
}

impl RateLimit {
    fn new(per_second: u32) -> Self {
        RateLimit {
            per_window: (per_second / 10).max(1),
            used: 0,
            window: std::time::Instant::now(),
        }
    }

    fn wait_turn(&mut self) {
        const WINDOW: Duration = Duration::from_millis(100);
        let elapsed = self.window.elapsed();
        if elapsed >= WINDOW {
            self.window = std::time::Instant::now();
            self.used = 0;
        } else if self.used >= self.per_window {
            std::thread::sleep(WINDOW - elapsed);
            self.window = std::time::Instant::now();
            self.used = 0;
        }
        self.used += 1;
    }
}

/// Why a request was refused: the message, and whether it is a `busy` refusal (the client's
/// queue is full; the same request may succeed later).
struct Refusal {
    message: String,
    busy: bool,
}

impl From<String> for Refusal {
    fn from(message: String) -> Self {
        Refusal {
            message,
            busy: false,
        }
    }
}

impl From<&str> for Refusal {
    fn from(message: &str) -> Self {
        Refusal::from(message.to_string())
    }
}

impl From<ControlError> for Refusal {
    /// The error with its causes, each once; busy when the queue had no room.
    fn from(e: ControlError) -> Self {
        Refusal {
            busy: matches!(e, ControlError::Busy(_) | ControlError::NoQueue),
            message: crate::error_text::chain(&e),
        }
    }
}

fn error_reply(id: Option<&Value>, cmd: Option<&str>, message: &str) -> Value {
    let mut m = Map::new();
    m.insert("ok".into(), Value::Bool(false));
    if let Some(cmd) = cmd {
        m.insert("cmd".into(), Value::String(cmd.into()));
    }
    if let Some(id) = id {
        m.insert("id".into(), id.clone());
    }
    m.insert("error".into(), Value::String(message.into()));
    Value::Object(m)
}

fn ok_reply(id: Option<&Value>, cmd: &str, extra: Value) -> Value {
    let mut m = Map::new();
    m.insert("ok".into(), Value::Bool(true));
    m.insert("cmd".into(), Value::String(cmd.into()));
    if let Some(id) = id {
        m.insert("id".into(), id.clone());
    }
    if let Value::Object(extra) = extra {
        m.extend(extra);
    }
    Value::Object(m)
}

/// Answers one request line (without its newline): the reply object.
pub fn handle_line(controller: &Controller, line: &[u8]) -> Value {
    answer_line(controller, None, line)
}

fn answer_line(controller: &Controller, extra: Option<&ExtraCommands>, line: &[u8]) -> Value {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let mut obj = match serde_json::from_slice::<Value>(line) {
        Ok(Value::Object(m)) => m,
        Ok(_) => return error_reply(None, None, "expected a JSON object"),
        Err(e) => return error_reply(None, None, &format!("malformed JSON: {e}")),
    };
    let id = obj.remove("id");
    let cmd = match obj.remove("cmd") {
        Some(Value::String(c)) => c,
        Some(_) => return error_reply(id.as_ref(), None, "\"cmd\" must be a string"),
        None => return error_reply(id.as_ref(), None, "missing \"cmd\""),
    };
    match run_command(controller, extra, &cmd, obj) {
        Ok(extra) => ok_reply(id.as_ref(), &cmd, extra),
        Err(e) => {
            let mut reply = error_reply(id.as_ref(), Some(&cmd), &e.message);
            if e.busy
                && let Value::Object(m) = &mut reply
            {
                m.insert("busy".into(), Value::Bool(true));
            }
            reply
        }
    }
}

fn take_ms(obj: &mut Map<String, Value>) -> Result<Option<Duration>, String> {
    match obj.remove("ms") {
        None => Ok(None),
        Some(v) => v
            .as_u64()
            .filter(|&ms| ms <= 60_000)
            .map(|ms| Some(Duration::from_millis(ms)))
            .ok_or_else(|| "\"ms\" must be whole milliseconds, 0..=60000".into()),
    }
}

fn take_wait(obj: &mut Map<String, Value>) -> Result<Duration, String> {
    match obj.remove("wait_ms") {
        None => Ok(DEFAULT_ANSWER_WAIT),
        Some(v) => v
            .as_u64()
            .filter(|&ms| ms <= MAX_ANSWER_WAIT_MS)
            .map(Duration::from_millis)
            .ok_or_else(|| {
                format!("\"wait_ms\" must be whole milliseconds, 0..={MAX_ANSWER_WAIT_MS}")
            }),
    }
}

/// What an operator command does to the performer, for its reply.
fn performer_effect(command: OperatorCommand) -> &'static str {
    match command {
        OperatorCommand::EmergencyStop => {
            "frozen on its pose; clip and queue dropped; plays refused until resume"
        }
        OperatorCommand::Neutral { .. } => {
            "fading to the neutral face and holding it; clip and queue dropped; plays refused until resume"
        }
        OperatorCommand::Resume { .. } => {
            "released: fading from the pose held to the neutral face; plays taken again"
        }
    }
}

/// Carries out `estop`, `neutral` or `resume` (never queued) and reports per sink.
fn run_operator(
    controller: &Controller,
    cmd: &str,
    obj: &mut Map<String, Value>,
) -> Result<Value, Refusal> {
    let command = match cmd {
        "estop" => OperatorCommand::EmergencyStop,
        "neutral" => OperatorCommand::Neutral {
            fade: take_ms(obj)?.unwrap_or(DEFAULT_FADE),
        },
        _ => OperatorCommand::Resume {
            fade: take_ms(obj)?.unwrap_or(RESUME_FADE),
        },
    };
    let wait = take_wait(obj)?;
    no_fields(obj, cmd)?;
    let report = controller.operator(command, wait)?;
    let mut extra = json!({
        "performer": performer_effect(command),
        "sinks": serde_json::to_value(&report.sinks).map_err(|e| e.to_string())?,
    });
    if let (
        OperatorCommand::Neutral { fade } | OperatorCommand::Resume { fade },
        Value::Object(m),
    ) = (command, &mut extra)
    {
        m.insert("ms".into(), json!(fade.as_millis() as u64));
    }
    Ok(extra)
}

fn no_fields(obj: &Map<String, Value>, cmd: &str) -> Result<(), String> {
    match obj.keys().next() {
        Some(k) => Err(format!("{cmd} takes no field {k:?}")),
        None => Ok(()),
    }
}

fn run_command(
    controller: &Controller,
    extra: Option<&ExtraCommands>,
    cmd: &str,
    mut obj: Map<String, Value>,
) -> Result<Value, Refusal> {
    match cmd {
        "estop" | "neutral" | "resume" => run_operator(controller, cmd, &mut obj),
        "play" => {
            let queue = match obj.remove("queue") {
                None => false,
                Some(Value::Bool(b)) => b,
                Some(_) => return Err("\"queue\" must be true or false".into()),
            };
            let clips: Vec<ClipSpec> = if let Some(list) = obj.remove("clips") {
                no_fields(&obj, "play with \"clips\"")?;
                serde_json::from_value(list).map_err(|e| format!("clips: {e}"))?
            } else if let Some(clip) = obj.remove("clip") {
                no_fields(&obj, "play with \"clip\"")?;
                vec![serde_json::from_value(clip).map_err(|e| format!("clip: {e}"))?]
            } else {
                vec![serde_json::from_value(Value::Object(obj)).map_err(|e| format!("clip: {e}"))?]
            };
            let n = clips.len();
            if queue {
                controller.enqueue(&clips)
            } else {
                controller.play(&clips)
            }?;
            Ok(json!({ "clips": n, "queued": queue }))
        }
        "stop" => {
            no_fields(&obj, cmd)?;
            controller.stop();
            Ok(json!({}))
        }
        "set" => {
            let fade = take_ms(&mut obj)?.unwrap_or(DEFAULT_FADE);
            let change: StyleChange =
                serde_json::from_value(Value::Object(obj)).map_err(|e| format!("set: {e}"))?;
            let style = controller.set(&change, fade)?;
            Ok(json!({ "gamma": style.gamma, "tau": style.tau, "ms": fade.as_millis() as u64 }))
        }
        "status" => {
            no_fields(&obj, cmd)?;
            let status = controller.status();
            Ok(json!({
                "status": serde_json::to_value(status).map_err(|e| e.to_string())?,
                "expressions": controller.expressions(),
            }))
        }
        other => match extra.and_then(|x| x(other, obj)) {
            Some(reply) => reply.map_err(Refusal::from),
            None => Err(format!(
                "unknown command {other:?} (play, set, status, stop, estop, neutral, resume)"
            )
            .into()),
        },
    }
}
