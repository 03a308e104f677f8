//! The demo's streaming stage: the frames paced by the engine's clock into three sinks by
//! address (a UDP link to a device end on 127.0.0.1, an in-process loopback link, a `.fap`
//! recording), what each receiver got, and the checks that it is exactly what was sent.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use fapstream_protocol::FapValues;
use fapstream_protocol::message::Message;

use super::{DemoError, check, frame_values};
use crate::engine::{ClockConfig, EngineConfig, EngineStatus, FileSource, Pipeline};
use crate::fap::text::read_fap_file;
use crate::link::Incoming;
use crate::link::listen::{DeviceEnd, ListenAddress};
use crate::link::loopback::LoopbackHub;

/// The device end of a UDP link on 127.0.0.1 ([`crate::link::listen::DeviceEnd`], the one
/// UDP receiver), on a thread of its own that keeps every message until told to stop
/// ([`UdpReceiver::finish`], or dropping it: the thread never outlives the receiver).
pub struct UdpReceiver {
    /// Where it listens.
    pub port: u16,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<Vec<Message>, DemoError>>>,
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
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            runtime.block_on(async move {
                let mut got = Vec::new();
                while !flag.load(Ordering::Relaxed) {
                    // `recv` is cancel-safe: a timeout loses nothing.
                    let Ok(arrival) =
                        tokio::time::timeout(Duration::from_millis(20), end.recv()).await
                    else {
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
        Ok(UdpReceiver {
            port,
            stop,
            thread: Some(thread),
        })
    }

    /// Stops after the datagrams in flight and returns every message decoded, in order.
    pub fn finish(mut self) -> Result<Vec<Message>, DemoError> {
        self.stop.store(true, Ordering::Relaxed);
        let thread = self
            .thread
            .take()
            .expect("the thread is only taken here or on drop");
        thread
            .join()
            .map_err(|_| DemoError::Check("the UDP receiver panicked".into()))?
    }
}

impl Drop for UdpReceiver {
    /// Stops the thread when the receiver is dropped unfinished (an error on the way).
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// What streaming the frames through the engine produced.
pub struct Streamed {
    /// Every message the UDP receiver decoded (Hello, heartbeats, frames), in order.
    pub udp: Vec<Message>,
    /// Every message the in-process loopback peer received, in order.
    pub loopback: Vec<Message>,
    /// The frames the `.fap` recording holds.
    pub recorded: Vec<FapValues>,
    /// The engine's figures.
    pub status: EngineStatus,
}

/// Streams `frames` at `rate` Hz through the engine to a UDP receiver on 127.0.0.1 and an
/// in-process loopback peer (both addressed to `head_id`) and to a `.fap` recording in a
/// temporary directory (removed afterwards).
pub fn stream_frames(frames: &[FapValues], rate: u16, head_id: u8) -> Result<Streamed, DemoError> {
    let receiver = UdpReceiver::start()?;
    let dir: PathBuf = std::env::temp_dir().join(format!("fapstream-demo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(DemoError::io(format!("creating {}", dir.display())))?;
    let recording = dir.join("demo.fap");
    let hub = LoopbackHub::new();
    let peer = hub.attach("default")?;
    let registry = crate::registry::sinks_with_loopback(hub);
    let addresses = vec![
        format!("udp://127.0.0.1:{}?head={head_id}&hb=0", receiver.port),
        format!("loopback?head={head_id}&hb=0"),
        format!("file://{}", recording.display()),
    ];
    let cfg = EngineConfig {
        clock: ClockConfig::at(f64::from(rate)),
        name: "demo".into(),
        // The demo checks that every frame arrives, so each sink's channel holds a second of
        // frames: on a loaded machine a sink thread held off the CPU for longer than the
        // default 4 frames would otherwise lose the oldest ones (as designed for a live
        // stream; 597 of 600 arrived in a run at load average 12).
        queue_depth: usize::from(rate).max(EngineConfig::default().queue_depth),
        ..EngineConfig::default()
    };
    let source = FileSource::new(frames.to_vec(), f64::from(rate))?;
    let result = (|| {
        let pipeline = Pipeline::start(Box::new(source), &registry, &addresses, &cfg)?;
        let status = pipeline.wait();
        // Let the last datagrams arrive before the receiver stops.
        std::thread::sleep(Duration::from_millis(50));
        let udp = receiver.finish()?;
        let mut loopback = Vec::new();
        while let Some(m) = peer.recv_message_timeout(Duration::from_millis(1)) {
            loopback.push(m.map_err(|source| DemoError::Protocol {
                what: "loopback message".into(),
                source,
            })?);
        }
        let recorded = read_fap_file(&recording)
            .map_err(|source| DemoError::FapRead {
                what: recording.display().to_string(),
                source,
            })?
            .file
            .frames
            .iter()
            .map(|f| f.values)
            .collect();
        Ok(Streamed {
            udp,
            loopback,
            recorded,
            status,
        })
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// Checks that each receiver got exactly `sent`, in order (then only neutral frames, the
/// session's shutdown), and reports the clock and each sink's counters, one line each.
pub fn check_and_report(streamed: &Streamed, sent: &[FapValues]) -> Result<Vec<String>, DemoError> {
    let n = sent.len();
    let udp_frames = frame_values(&streamed.udp);
    check(udp_frames.len() >= n && udp_frames[..n] == sent[..], || {
        format!(
            "UDP: the receiver decoded {} frames, not the {n} sent in order",
            udp_frames.len()
        )
    })?;
    // After the stream, the session's shutdown sends the head to neutral.
    check(
        udp_frames[n..]
            .iter()
            .all(|v| v.values.iter().all(|&x| x == 0)),
        || "UDP: a frame after the stream was not neutral".into(),
    )?;
    let loop_frames = frame_values(&streamed.loopback);
    check(
        loop_frames.len() >= n && loop_frames[..n] == sent[..],
        || {
            format!(
                "loopback: the peer received {} frames, not the {n} sent in order",
                loop_frames.len()
            )
        },
    )?;
    let recorded = &streamed.recorded;
    check(recorded.len() >= n && recorded[..n] == sent[..], || {
        format!(
            ".fap recording: {} frames read back, not the {n} sent",
            recorded.len()
        )
    })?;
    let c = &streamed.status.clock;
    let mut lines = vec![format!(
        "  clock                  {} ticks at {} Hz, {} skipped; lateness p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        c.ticks, c.rate_hz, c.skipped, c.lateness.p50_us, c.lateness.p99_us, c.lateness.max_us
    )];
    let others = streamed.udp.len() - udp_frames.len();
    for k in &streamed.status.sinks {
        let what = if k.address.starts_with("udp") {
            format!(
                "{n} frames decoded equal by the receiver, then {} neutral at shutdown (+{others} Hello/heartbeat)",
                udp_frames.len() - n
            )
        } else if k.address.starts_with("loopback") {
            format!(
                "{n} frames received equal by the in-process peer, {} neutral at shutdown",
                loop_frames.len() - n
            )
        } else {
            format!("{} frames read back equal", recorded.len())
        };
        lines.push(format!(
            "  {:<22} {what}; {} bytes, {} key frames, {} dropped",
            k.address.split('?').next().unwrap_or(&k.address),
            k.bytes,
            k.key_frames,
            k.drops()
        ));
    }
    Ok(lines)
}
