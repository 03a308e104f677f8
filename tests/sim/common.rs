//! Shared helpers: the example profiles and a frame source that moves every channel.

use std::path::PathBuf;

use fapstream::fap::FapValues;
use fapstream::sim::Profile;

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
