//! The client end of the control port ([`super::ControlServer`]): one request line sent to
//! a running stream's `--control` address and its reply line read (`fapstream control`).

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

use serde_json::Value;

/// How long connecting and sending may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);

/// Why a control request got no reply.
#[derive(Debug, thiserror::Error)]
pub enum ControlClientError {
    /// The address is not `HOST:PORT` or resolves to nothing.
    #[error("--control {0}: expected HOST:PORT")]
    Address(String, #[source] Option<std::io::Error>),
    /// Connecting, sending or reading failed.
    #[error("{what} {addr}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The control port.
        addr: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
    /// The port closed the connection without a reply.
    #[error("{0} closed the connection without a reply")]
    NoReply(SocketAddr),
    /// The reply is not JSON.
    #[error("reply from {addr}: {reply:?}")]
    BadReply {
        /// The control port.
        addr: SocketAddr,
        /// The reply line.
        reply: String,
        /// The parser's error.
        source: serde_json::Error,
    },
}

/// Sends `request` as one line to the control port at `control` (`HOST:PORT`) and returns
/// the reply line parsed, waiting up to `wait` for it.
pub fn ask(control: &str, request: &Value, wait: Duration) -> Result<Value, ControlClientError> {
    let addr = control
        .to_socket_addrs()
        .map_err(|e| ControlClientError::Address(control.into(), Some(e)))?
        .next()
        .ok_or_else(|| ControlClientError::Address(control.into(), None))?;
    let io = |what| move |source| ControlClientError::Io { what, addr, source };
    let mut stream = TcpStream::connect_timeout(&addr, CONNECT_TIMEOUT)
        .map_err(io("connecting to the control port"))?;
    stream
        .set_read_timeout(Some(wait))
        .and_then(|()| stream.set_write_timeout(Some(CONNECT_TIMEOUT)))
        .map_err(io("setting timeouts on"))?;
    let mut line = request.to_string().into_bytes();
    line.push(b'\n');
    stream.write_all(&line).map_err(io("sending to"))?;
    let mut reply = String::new();
    BufReader::new(&stream)
        .read_line(&mut reply)
        .map_err(io("reading the reply from"))?;
    if reply.is_empty() {
        return Err(ControlClientError::NoReply(addr));
    }
    serde_json::from_str(&reply).map_err(|source| ControlClientError::BadReply {
        addr,
        reply,
        source,
    })
}
