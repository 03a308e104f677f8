//! The demo's streaming stage: the programme paced by the engine's clock, in real time, into
//! the demo's sinks by address — the 12-channel example head on the loopback simulator
//! (its positions traced), a UDP device end, a player relay (`fba+udp` into an in-process
//! FBA decoder), the `.fap` recording, on Unix an emulated Maestro and an emulated Dynamixel
//! chain on pseudo-terminals ([`super::boards`]) — and the caller's [`Extra`] ones (`--to`,
//! the view).

use std::path::{Path, PathBuf};
use std::time::Duration;

use fapstream_protocol::FapValues;
use fapstream_protocol::message::Message;

use super::receivers::{FbaReceived, FbaReceiver, UdpReceiver};
use super::{DemoError, Observer};
use crate::engine::{ClockConfig, EngineConfig, EngineStatus, FileSource, Pipeline};
use crate::fap::text::read_fap_file;
use crate::head::Profile;
use crate::link::loopback::LoopbackHub;
use crate::sim::link::LinkSpec;
use crate::sim::loopback::attach_traced;
use crate::sim::realtime::RealTimeSummary;
use crate::sim::trial::Trace;
use crate::sink::SinkRegistry;

/// The example head, built in (`examples/heads/head12.toml`).
const HEAD_PROFILE: &str = include_str!("../../examples/heads/head12.toml");
/// Where the profile comes from, as reports name it.
pub(super) const HEAD_PROFILE_NAME: &str = "examples/heads/head12.toml (built in)";
/// The loopback endpoint the demo's simulated head serves.
pub(super) const HEAD_ENDPOINT: &str = "demo-head12";
/// How often the head's positions are sampled, µs of its clock.
const TRACE_EVERY_US: u64 = 10_000;
/// The recording's file name in the output directory.
pub(super) const RECORDING: &str = "demo.fap";

/// The 12-channel example head's profile (jaw, lip corners, upper lip, four brows,
/// eyelids, eye yaw and pitch, neck pan and tilt; Maestro pulse widths in µs), answering to
/// `head_id` (`None`: its own, 1).
pub(super) fn head_profile(head_id: Option<u8>) -> Result<Profile, DemoError> {
    let mut profile = Profile::parse(HEAD_PROFILE, HEAD_PROFILE_NAME, &crate::fap::number_by_name)?;
    if let Some(id) = head_id {
        profile.head_id = id;
    }
    Ok(profile)
}

/// `path` as it goes into an address ([`crate::sink::percent_encode`]), so that an output
/// directory with `&`, `#`, `%` or spaces in its name still names its files.
pub(super) fn in_address(path: &Path) -> String {
    crate::sink::percent_encode(path.as_os_str().as_encoded_bytes())
}

/// Destinations the caller adds to the demo's own: a registry (whose `loopback` addresses
/// connect to `hub`, where the demo attaches its head too) and addresses to open with it.
pub struct Extra {
    /// The sink registry, the loopback link's bound to `hub`.
    pub registry: SinkRegistry,
    /// The loopback hub.
    pub hub: LoopbackHub,
    /// The caller's addresses (`--to`, the view's), opened after the demo's.
    pub addresses: Vec<String>,
}

impl Extra {
    /// No destinations beyond the demo's own.
    pub fn none() -> Extra {
        let hub = LoopbackHub::new();
        Extra {
            registry: crate::registry::sinks_with_loopback(hub.clone()),
            hub,
            addresses: Vec::new(),
        }
    }
}

/// What streaming the programme produced.
pub struct Streamed {
    /// Every message the UDP device end decoded (frames; no heartbeats), in order.
    pub udp: Vec<Message>,
    /// What the FBA relay's receiver decoded.
    pub fba: FbaReceived,
    /// The recording and the frames it holds.
    pub recording: (PathBuf, Vec<FapValues>),
    /// The simulated head's final figures.
    pub head: RealTimeSummary,
    /// The head's commanded and actual positions over the stream.
    pub trace: Trace,
    /// The engine's figures (every sink, the demo's first).
    pub status: EngineStatus,
    /// The demo's own sink addresses, in the order of `status.sinks`.
    pub own: Vec<String>,
    /// What the servo boards recorded.
    #[cfg(unix)]
    pub(super) boards: super::boards::Recorded,
}

/// Streams `frames` at `rate` Hz to `profile`'s head behind a link behaving as `spec`, the
/// UDP and FBA receivers, the recording in `out` and `extra`'s destinations, saying the
/// ticks done to `observer` as it goes.
pub(super) fn stream_programme(
    frames: &[FapValues],
    rate: u16,
    profile: &Profile,
    spec: &LinkSpec,
    out: &Path,
    extra: Extra,
    observer: &mut dyn Observer,
) -> Result<Streamed, DemoError> {
    let udp = UdpReceiver::start()?;
    let fba = FbaReceiver::start()?;
    let recording = out.join(RECORDING);
    let id = profile.head_id;
    // Unix adds the servo boards' addresses below.
    #[cfg_attr(not(unix), allow(unused_mut))]
    let mut own = vec![
        format!("loopback://{HEAD_ENDPOINT}?head={id}"),
        format!("udp://127.0.0.1:{}?head={id}&hb=0", udp.port),
        format!("fba+udp://127.0.0.1:{}", fba.port),
        // The xface profile keeps FAP 1 (the visemes of the sentence); `safe` drops it.
        format!("file://{}?profile=xface", in_address(&recording)),
    ];
    // The boards start last: the Maestro's serial timeout counts from its power-up.
    #[cfg(unix)]
    let boards = super::boards::Boards::start(out)?;
    #[cfg(unix)]
    own.extend(boards.addresses());
    let mut addresses = own.clone();
    addresses.extend(extra.addresses.iter().cloned());
    let cfg = EngineConfig {
        clock: ClockConfig::at(f64::from(rate)),
        name: "fapstream demo".into(),
        // Every receiver is checked to get every frame, so each sink's channel holds a
        // second of frames: a sink thread held off the CPU of a loaded machine for longer
        // than the default 4 frames would otherwise lose the oldest (as designed live).
        queue_depth: usize::from(rate).max(EngineConfig::default().queue_depth),
        ..EngineConfig::default()
    };
    let source = FileSource::new(frames.to_vec(), f64::from(rate))?;
    // The head's clock starts just before the links open.
    let sim = attach_traced(
        &extra.hub,
        HEAD_ENDPOINT,
        profile.clone(),
        HEAD_PROFILE_NAME.into(),
        spec.clone(),
        1,
        TRACE_EVERY_US,
    )?;
    let pipeline = Pipeline::start(Box::new(source), &extra.registry, &addresses, &cfg)?;
    observer.streaming(&pipeline);
    let stop = pipeline.stop_handle();
    while pipeline.is_running() {
        std::thread::sleep(Duration::from_millis(50));
        observer.advance(pipeline.status().clock.ticks);
        if observer.stop_requested() && !stop.is_stopping() {
            stop.stop();
        }
    }
    let status = pipeline.wait();
    // Let the last datagrams arrive before the receivers stop.
    std::thread::sleep(Duration::from_millis(50));
    let trace = sim.trace().unwrap_or_default();
    let head = sim.stop();
    #[cfg(unix)]
    let boards = boards.stop(out)?;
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
        udp: udp.finish()?,
        fba: fba.finish()?,
        recording: (recording, recorded),
        head,
        trace,
        status,
        own,
        #[cfg(unix)]
        boards,
    })
}
