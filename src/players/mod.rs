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
//! - [`greta`]: Greta's ActiveMQ topic `greta.FAP`, both ways (`greta+stomp://HOST:61613`),
//!   over [`stomp`], a small STOMP 1.2 client (ActiveMQ's text protocol).
//!
//! The layer sits above [`crate::sink`], [`crate::source`], [`crate::fap`] and
//! [`crate::link`] (for its back-off) and below [`crate::registry`].

pub mod fba_sink;
pub mod fba_source;
pub mod fba_stream;
pub mod greta;
pub mod stomp;
pub mod vaps;
pub mod vaps_source;
pub mod vaps_wire;
pub mod xface;
pub mod xface_task;

use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::Duration;

use fapstream_protocol::FapValues;
use tokio::net::TcpStream;

use crate::sink::Address;
use crate::source::{HandoverWriter, Opened, SourceCounters, SourceError, SourceHandle};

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

/// What a player source's I/O thread works with: the hand-over to the clock, its counters
/// and its stop flag.
pub(crate) struct SourceIo {
    writer: HandoverWriter,
    /// The source's counters.
    pub(crate) counters: Arc<SourceCounters>,
    stop: Arc<AtomicBool>,
}

impl SourceIo {
    /// Whether the source was asked to stop.
    pub(crate) fn stopped(&self) -> bool {
        self.stop.load(Relaxed)
    }

    /// Hands `values` over as an accepted frame.
    pub(crate) fn frame(&mut self, values: &FapValues) {
        self.counters.frames.fetch_add(1, Relaxed);
        self.counters
            .last_frame_ns
            .store(crate::engine::clock::now_ns(), Relaxed);
        self.writer.publish(values);
    }
}

/// Starts a player source's I/O thread running `run`; the stream ends (the clock's feed
/// says so) when `run` returns.
pub(crate) fn start_source(
    address: &str,
    thread_name: &str,
    rate_hz: Option<f64>,
    run: impl FnOnce(SourceIo) + Send + 'static,
) -> Result<Opened, SourceError> {
    let counters = Arc::new(SourceCounters::default());
    counters.running.store(true, Relaxed);
    let (writer, feed) = crate::source::handover(counters.clone());
    let stop = Arc::new(AtomicBool::new(false));
    let io = SourceIo {
        writer,
        counters: counters.clone(),
        stop: stop.clone(),
    };
    let done = counters.clone();
    let thread = std::thread::Builder::new()
        .name(thread_name.to_string())
        .spawn(move || {
            run(io);
            done.running.store(false, Relaxed);
        })
        .map_err(|source| SourceError::Thread {
            address: address.to_string(),
            source,
        })?;
    Ok(Opened {
        feed: Box::new(feed),
        handle: SourceHandle::new(address, counters, stop, Some(thread)),
        rate_hz,
    })
}
