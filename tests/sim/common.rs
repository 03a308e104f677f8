//! Shared helpers: the example profiles, a frame source that moves every channel, and a
//! host sink streaming to a simulated head over the in-process loopback link.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crossbeam_channel::Sender;
use fapstream::fap::FapValues;
use fapstream::head::{HeadOptions, Profile};
use fapstream::link::keyfile::{self, LinkKey};
use fapstream::link::loopback::LoopbackHub;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::loopback::{LoopbackSim, attach_with};
use fapstream::sink::{OutFrame, SinkHandle, StreamInfo};

/// Path of an example head profile.
pub fn head_path(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/heads")).join(name)
}

/// FAP names as profiles use them.
pub fn by_name(name: &str) -> Option<u8> {
    fapstream::fap::by_name(name).map(|f| f.number)
}

/// Loads `examples/heads/NAME`.
pub fn head(name: &str) -> Profile {
    Profile::load(&head_path(name), &by_name).expect("example profile loads")
}

/// A smile that comes and goes every 2 s, with brows, eyes and head turning too, so every
/// channel of the example heads moves (values in FAPU and 1e-5 rad).
pub fn moving_face(t_us: u64) -> Result<FapValues, String> {
    let t = t_us as f64 / 1e6;
    let phase = std::f64::consts::TAU * t / 2.0;
    let k = (0.5 - 0.5 * phase.cos()) as f32;
    let mut v = fapstream_protocol::samples::smile(k);
    let wave = |amp: f64, f: f64| (amp * (std::f64::consts::TAU * f * t).sin()).round() as i32;
    for fap in [31, 32, 35, 36] {
        v.set(fap, wave(250.0, 0.7));
    }
    for fap in [23, 24] {
        v.set(fap, wave(30_000.0, 0.4));
    }
    for fap in [25, 26] {
        v.set(fap, wave(15_000.0, 0.3));
    }
    v.set(49, wave(40_000.0, 0.25));
    Ok(v)
}

/// A host sink streaming to a simulated head (head3) over one loopback endpoint.
pub struct Rig {
    /// The head's profile.
    pub profile: Profile,
    /// The simulated head and its link.
    pub sim: LoopbackSim,
    /// The host side, opened through the real sink registry.
    pub handle: SinkHandle,
    /// Where the test puts frames.
    pub tx: Sender<OutFrame>,
    /// The stream the host side was told about.
    pub stream: StreamInfo,
}

/// Attaches head3 behind the simulated link `spec` (seeded) with `options` to a fresh hub's
/// `endpoint`, and opens the host side at `rate_hz` (signing with `host_key` if given).
pub fn start_rig(
    endpoint: &str,
    spec: &str,
    seed: u64,
    options: HeadOptions,
    host_key: Option<&Path>,
    rate_hz: f64,
) -> Rig {
    let profile = head("head3.toml");
    let hub = LoopbackHub::new();
    let spec = LinkSpec::parse(spec).expect("link spec");
    let sim = attach_with(&hub, endpoint, profile.clone(), spec, seed, options)
        .expect("attach the simulated head");
    let stream = StreamInfo {
        rate_hz,
        name: endpoint.to_string(),
        origin: Instant::now(),
    };
    let mut address = format!("loopback://{endpoint}?head={}", profile.head_id);
    if let Some(k) = host_key {
        address.push_str(&format!("&keyfile={}", k.display()));
    }
    let (tx, frames) = crossbeam_channel::bounded(16);
    let handle = fapstream::registry::sinks_with_loopback(hub)
        .spawn(&address, frames, stream.clone())
        .expect("open the host side");
    Rig {
        profile,
        sim,
        handle,
        tx,
        stream,
    }
}

/// Key files in a private directory (mode 0600, as `keyfile::generate` writes them): the
/// head's, and another key under the same key id.
pub struct Keys {
    _dir: tempfile::TempDir,
    /// The key file of the key the head holds.
    pub head: PathBuf,
    /// Another key under the same id.
    pub other: PathBuf,
    /// The head's key.
    pub key: LinkKey,
}

/// Writes the two key files (key id 9, for head3's identity).
pub fn keys() -> Keys {
    let dir = tempfile::tempdir().expect("a temp dir");
    let head = dir.path().join("head.key");
    let other = dir.path().join("other.key");
    // Both name the simulated head3's identity (`keygen --device`), so the host signs for
    // it from its first message (PROTOCOL.md §10.4 P5).
    // The profile is compiled in: the CAN VM's guest runs this too, without the checkout.
    let head3 = Profile::parse(
        include_str!("../../examples/heads/head3.toml"),
        "examples/heads/head3.toml",
        &by_name,
    )
    .expect("head3 parses");
    let device = Some(fapstream::sim::head::sim_identity(&head3).unique_id);
    let key = keyfile::generate(&head, 9, device).expect("write a key file");
    let b = keyfile::generate(&other, 9, device).expect("write a key file");
    assert_ne!(key.secret, b.secret);
    Keys {
        _dir: dir,
        head,
        other,
        key,
    }
}
