//! The demo's in-process receivers, each on a thread of its own that keeps what arrives
//! until told to stop (`finish`, or dropping it: the thread never outlives the receiver):
//! [`UdpReceiver`], the device end of a UDP link; [`FbaReceiver`], a player's end of an
//! `fba+udp` stream, decoded by the FAP layer's FBA decoder.

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use fapstream_protocol::FapValues;
use fapstream_protocol::message::Message;

use super::DemoError;
use crate::link::Incoming;
use crate::link::listen::{DeviceEnd, ListenAddress};
use crate::players::fba_stream::FbaReader;

/// A receiving thread that runs until told to stop, then hands over what it kept.
struct Worker<T: Send + 'static> {
    what: &'static str,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<T, DemoError>>>,
}

impl<T: Send + 'static> Worker<T> {
    /// Runs `work` on a new thread; it should return soon after the flag it is given is set.
    fn spawn(
        what: &'static str,
        work: impl FnOnce(&AtomicBool) -> Result<T, DemoError> + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || work(&flag));
        Worker {
            what,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops the thread and returns its result.
    fn finish(mut self) -> Result<T, DemoError> {
        self.stop.store(true, Ordering::Relaxed);
        let thread = self
            .thread
            .take()
            .expect("the thread is only taken here or on drop");
        thread
            .join()
            .map_err(|_| DemoError::Check(format!("the {} panicked", self.what)))?
    }
}

impl<T: Send + 'static> Drop for Worker<T> {
    /// Stops the thread when dropped unfinished (an error on the way).
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The device end of a UDP link on 127.0.0.1 ([`crate::link::listen::DeviceEnd`], the one
/// UDP receiver), keeping every message it decodes. It does not answer: a one-way
/// receiver.
pub struct UdpReceiver {
    /// Where it listens.
    pub port: u16,
    worker: Worker<Vec<Message>>,
}

impl UdpReceiver {
    /// Binds a free port and starts the receiving thread.
    pub fn start() -> Result<UdpReceiver, DemoError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(DemoError::io("starting the UDP receiver's runtime"))?;
        let address = ListenAddress::Udp("127.0.0.1:0".into());
        let mut end = runtime.block_on(DeviceEnd::open(&address))?;
        let port = end.udp_local_addr().map_or(0, |a| a.port());
        let worker = Worker::spawn("UDP receiver", move |stop| {
            runtime.block_on(async move {
                let mut got = Vec::new();
                loop {
                    // `recv` is cancel-safe: a timeout loses nothing. Once told to stop,
                    // the first quiet 20 ms ends it (what was in flight is kept).
                    let Ok(arrival) =
                        tokio::time::timeout(Duration::from_millis(20), end.recv()).await
                    else {
                        if stop.load(Ordering::Relaxed) {
                            break;
                        }
                        continue;
                    };
                    // A socket error (none is expected on a receive-only socket) is retried,
                    // as a timeout is.
                    let Ok(arrival) = arrival else { continue };
                    match arrival.incoming {
                        Incoming::Message(m) | Incoming::Received(m, _) => got.push(m),
                        Incoming::Rejected(e) => {
                            return Err(DemoError::Check(format!("datagram {}: {e}", got.len())));
                        }
                        Incoming::Notice(_) => {}
                    }
                }
                Ok(got)
            })
        });
        Ok(UdpReceiver { port, worker })
    }

    /// Stops after the datagrams in flight and returns every message decoded, in order.
    pub fn finish(self) -> Result<Vec<Message>, DemoError> {
        self.worker.finish()
    }
}

/// What the FBA receiver decoded.
#[derive(Clone, Debug, Default)]
pub struct FbaReceived {
    /// Every frame decoded, in order.
    pub frames: Vec<FapValues>,
    /// Datagrams received.
    pub datagrams: u64,
    /// Chunks the decoder skipped (before a header, or after a decoding error).
    pub skipped: u64,
    /// Whether the stream's end code arrived.
    pub ended: bool,
}

/// A player's end of an `fba+udp://` stream on 127.0.0.1: every datagram fed to
/// [`FbaReader`] (the FAP layer's FBA decoder), the frames kept.
pub struct FbaReceiver {
    /// Where it listens.
    pub port: u16,
    worker: Worker<Vec<Vec<u8>>>,
}

impl FbaReceiver {
    /// Binds a free port and starts the receiving thread.
    pub fn start() -> Result<FbaReceiver, DemoError> {
        let socket = UdpSocket::bind("127.0.0.1:0")
            .map_err(DemoError::io("binding the FBA receiver's socket"))?;
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .map_err(DemoError::io("setting the FBA receiver's timeout"))?;
        let port = socket
            .local_addr()
            .map_err(DemoError::io("the FBA receiver's address"))?
            .port();
        // The thread only keeps the datagrams; they are decoded when it finishes.
        let worker = Worker::spawn("FBA receiver", move |stop| {
            let mut got = Vec::new();
            let mut buf = vec![0u8; 65_536];
            loop {
                match socket.recv(&mut buf) {
                    Ok(n) => got.push(buf[..n].to_vec()),
                    // Once told to stop, the first quiet 20 ms ends it.
                    Err(_) if stop.load(Ordering::Relaxed) => break,
                    Err(_) => {}
                }
            }
            Ok(got)
        });
        Ok(FbaReceiver { port, worker })
    }

    /// Stops after the datagrams in flight and decodes them in order with [`FbaReader`].
    pub fn finish(self) -> Result<FbaReceived, DemoError> {
        let datagrams = self.worker.finish()?;
        let mut reader = FbaReader::new();
        let mut got = FbaReceived {
            datagrams: datagrams.len() as u64,
            ..FbaReceived::default()
        };
        for (i, d) in datagrams.iter().enumerate() {
            reader
                .push(d, &mut got.frames)
                .map_err(|e| DemoError::Check(format!("FBA datagram {i}: {e}")))?;
        }
        got.skipped = reader.skipped;
        got.ended = reader.ended;
        Ok(got)
    }
}
