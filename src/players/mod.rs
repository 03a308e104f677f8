//! Relays to and from external MPEG-4 FAP players (issue 24), each a sink or a source
//! chosen by address like any other:
//!
//! - [`xface`]: `xface://HOST:50011`, the Xface player over its TCP task protocol
//!   ([`xface_task`]): windows of frames uploaded with `UPLOAD_FAP`, started with
//!   `RESUME_PLAYBACK`.
//! - [`vaps`]: `vaps://0.0.0.0:4150`, a VREng VAPS server (TCP control, one UDP datagram
//!   per frame) ([`vaps_wire`] has the message formats); [`vaps_source`]: `vaps://HOST`
//!   as a source, fapstream as the VAPS client.
//! - [`fba_sink`]: `fba+tcp://` and `fba+udp://`, the `.fba` bitstream frame by frame
//!   ([`fba_stream`] cuts and reads it); [`fba_source`]: the same schemes as sources.
//! - the sources share their start-up and I/O thread (`source_io`): the hand-over to the
//!   clock and a jitter buffer sized from the stream's own timing (`delay_ms=`, `late_ms=`).
//! - [`greta`]: Greta's ActiveMQ topic `greta.FAP`, both ways (`greta+stomp://HOST:61613`),
//!   over [`stomp`], a small STOMP 1.2 client (ActiveMQ's text protocol).
//!
//! The layer sits above [`crate::sink`], [`crate::source`], [`crate::fap`] and
//! [`crate::link`] (for its back-off) and below [`crate::registry`].

pub mod fba_sink;
pub mod fba_source;
pub mod fba_stream;
pub mod greta;
pub mod source_io;
pub mod stomp;
pub mod vaps;
pub mod vaps_source;
pub mod vaps_wire;
pub mod xface;
pub mod xface_task;

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::Duration;

use tokio::net::TcpStream;

use crate::sink::Address;

pub(crate) use source_io::{
    JITTER_KEYS, JitterParams, SourceIo, io_error, is_timeout, start_source,
};

/// The address's `HOST[:PORT]` target resolved to one socket address (`port` when the
/// target names none).
pub(crate) fn resolve(
    address: &Address,
    port: u16,
) -> Result<SocketAddr, crate::sink::AddressError> {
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
        .ok_or_else(|| address.bad_value("target", target, "expected HOST[:PORT], e.g. 127.0.0.1"))
}

/// Connects to `target` within `timeout` (the error as text, for a sink's figures).
pub(crate) async fn tcp_connect(
    target: SocketAddr,
    timeout: Duration,
) -> Result<TcpStream, String> {
    match tokio::time::timeout(timeout, TcpStream::connect(target)).await {
        Ok(Ok(s)) => {
            let _ = s.set_nodelay(true);
            Ok(s)
        }
        Ok(Err(e)) => Err(format!("connecting to {target}: {e}")),
        Err(_) => Err(format!(
            "connecting to {target}: no answer within {timeout:?}"
        )),
    }
}

/// The masked-FAP policy `masked=` of a sink's `address` ([`crate::fap::masked`]; `none`
/// when absent: frames written as given, the player fills the rest its own way).
pub(crate) fn masked_policy(
    address: &Address,
) -> Result<crate::fap::masked::MaskedPolicy, crate::sink::AddressError> {
    match address.raw_param("masked") {
        None => Ok(crate::fap::masked::MaskedPolicy::default()),
        Some(p) => p
            .parse()
            .map_err(|e: crate::fap::masked::MaskedPolicyError| {
                address.bad_value("masked", p, &e.reason)
            }),
    }
}

/// Parameter `key` of `address` (`default` when absent), refused outside `range` with an
/// error naming the key and the range (`unit` after it, e.g. "ms").
pub(crate) fn ranged<T>(
    address: &Address,
    key: &str,
    default: T,
    range: std::ops::RangeInclusive<T>,
    unit: &str,
) -> Result<T, crate::sink::AddressError>
where
    T: std::str::FromStr + PartialOrd + std::fmt::Display + Copy,
    T::Err: std::fmt::Display,
{
    let v = address.param::<T>(key)?.unwrap_or(default);
    if !range.contains(&v) {
        return Err(address.bad_value(
            key,
            &v.to_string(),
            &format!("expected {}..={} {unit}", range.start(), range.end()),
        ));
    }
    Ok(v)
}
