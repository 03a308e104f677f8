//! A `fapstream stream` with `--view 127.0.0.1:0`, and a small HTTP/1.1 client.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use crate::cli_support::Running;

/// The head profile the streams drive (a simulated head on the loopback link).
pub const PROFILE: &str = "examples/heads/head3.toml";

/// How long a stream may take to come up (the built-in model is fitted first; the machine
/// is shared).
pub const START: Duration = Duration::from_secs(120);

/// A running `fapstream` with a view, and the view's address.
pub struct Viewed {
    /// The process.
    pub run: Running,
    /// Where the view listens.
    pub addr: SocketAddr,
}

/// Starts `fapstream ARGS --view 127.0.0.1:0` and waits for the view's address.
pub fn start_viewed(args: &[&str]) -> Viewed {
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--view", "127.0.0.1:0"]);
    let run = Running::start(&all);
    let line = run
        .stderr_line("view: http://", START)
        .unwrap_or_else(|| panic!("fapstream {all:?} printed no view address"));
    let addr = line
        .trim()
        .trim_start_matches("view: http://")
        .trim_end_matches('/')
        .parse()
        .unwrap_or_else(|e| panic!("view address in {line:?}: {e}"));
    Viewed { run, addr }
}

/// Starts `fapstream stream` to a simulated head on the loopback link with a view.
pub fn start_stream(extra: &[&str]) -> Viewed {
    let to = format!("loopback?profile={PROFILE}");
    let mut args = vec!["stream", "--to", to.as_str(), "--people", "3"];
    args.extend_from_slice(extra);
    // `to` lives until start_viewed has copied the arguments into the command.
    start_viewed(&args)
}

/// An HTTP response: status code, content type and body.
#[derive(Debug)]
pub struct Response {
    /// The status code.
    pub status: u16,
    /// The Content-Type header.
    pub content_type: String,
    /// The body.
    pub body: Vec<u8>,
}

impl Response {
    /// The body as JSON.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
}

/// One HTTP/1.1 request over a new connection (`Connection: close`).
pub fn http(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> Response {
    let mut s = TcpStream::connect(addr).expect("connect to the view");
    s.set_read_timeout(Some(Duration::from_secs(20))).ok();
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).expect("write request");
    s.write_all(body).expect("write body");
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).expect("read response");
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a response head");
    let head = String::from_utf8_lossy(&raw[..split]).to_string();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .expect("a status code");
    let content_type = head
        .lines()
        .find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.eq_ignore_ascii_case("content-type")
                .then(|| v.trim().to_string())
        })
        .unwrap_or_default();
    Response {
        status,
        content_type,
        body: raw[split + 4..].to_vec(),
    }
}

/// `GET path`.
pub fn get(addr: SocketAddr, path: &str) -> Response {
    http(addr, "GET", path, b"")
}
