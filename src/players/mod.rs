//! Relays to and from external MPEG-4 FAP players (issue 24), each a sink or a source
//! chosen by address like any other:
//!
//! - [`xface`]: `xface://HOST:50011`, the Xface player over its TCP task protocol
//!   ([`xface_task`]): windows of frames uploaded with `UPLOAD_FAP`, started with
//!   `RESUME_PLAYBACK`.
//! - [`vaps`]: `vaps://0.0.0.0:4150`, a VREng VAPS server (TCP control, one UDP datagram
//!   per frame) ([`vaps_wire`] has the message formats).
//! - [`fba_stream`]: `fba+tcp://` and `fba+udp://`, the `.fba` bitstream frame by frame.
//!
//! The layer sits above [`crate::sink`], [`crate::source`], [`crate::fap`] and
//! [`crate::link`] (for its back-off) and below [`crate::registry`].

pub mod fba_stream;
pub mod vaps;
pub mod vaps_wire;
pub mod xface;
pub mod xface_task;

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::Duration;

use tokio::net::TcpStream;

use crate::sink::{Address, SinkError};

/// The address's `HOST[:PORT]` target resolved to one socket address (`port` when the
/// target names none).
pub(crate) fn resolve(address: &Address, port: u16) -> Result<SocketAddr, SinkError> {
    let target = address.target();
    let with_port = if target.rsplit_once(':').is_some_and(|(h, p)| {
        !h.is_empty() && !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit())
    }) && !target.ends_with(']')
    {
        target.to_string()
    } else {
        format!("{target}:{port}")
    };
    with_port
        .to_socket_addrs()
        .ok()
        .and_then(|mut a| a.next())
        .ok_or_else(|| {
            address
                .bad_value("target", target, "expected HOST[:PORT], e.g. 127.0.0.1")
                .into()
        })
}

/// Connects to `target` within `timeout` (the error as text, for a sink's figures).
pub(crate) async fn tcp_connect(target: SocketAddr, timeout: Duration) -> Result<TcpStream, String> {
    match tokio::time::timeout(timeout, TcpStream::connect(target)).await {
        Ok(Ok(s)) => {
            let _ = s.set_nodelay(true);
            Ok(s)
        }
        Ok(Err(e)) => Err(format!("connecting to {target}: {e}")),
        Err(_) => Err(format!("connecting to {target}: no answer within {timeout:?}")),
    }
}
