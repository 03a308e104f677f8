//! The protocol's own signing end to end over Zenoh (`PROTOCOL.md` §10): a keyed host and a
//! keyed head (`sim --listen zenoh://.. --keyfile K`) exchange only verified messages; a host
//! under another key is refused by the head, and the host says so; a keyed recorder
//! (`relay --from zenoh://..?keyfile=K --to file://x.fap`) writes every verified frame.

use std::path::{Path, PathBuf};

use fapstream::head::Profile;
use fapstream::link::keyfile;

use crate::cli_support::{Finished, assert_fails_signatures, host_auth_total, relay_until_idle};
use crate::common::{MIN_FRAMES, NEUTRAL_FRAMES, endpoint, host, n, start, stream_args};

/// Two key files under key id 9 for the simulated head3's identity (so the host signs from
/// its first message, `PROTOCOL.md` §10.4 P5): the head's and another.
struct Keys {
    _dir: tempfile::TempDir,
    head: PathBuf,
    other: PathBuf,
}

fn keys() -> Keys {
    let dir = tempfile::tempdir().expect("a temp dir");
    let head3 = Profile::parse(
        include_str!("../../examples/heads/head3.toml"),
        "examples/heads/head3.toml",
        &|name: &str| fapstream::fap::by_name(name).map(|f| f.number),
    )
    .expect("head3 parses");
    let device = Some(fapstream::sim::head::sim_identity(&head3).unique_id);
    let head = dir.path().join("head.key");
    let other = dir.path().join("other.key");
    keyfile::generate(&head, 9, device).expect("write a key file");
    keyfile::generate(&other, 9, device).expect("write a key file");
    Keys {
        _dir: dir,
        head,
        other,
    }
}

fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

/// `sim --listen zenoh://fapstream/head3/frames?listen=E --keyfile HEAD` against `stream --to
/// zenoh://..?connect=E&keyfile=HOST`, both finished.
fn signed_run(head_key: &Path, host_key: &Path) -> (Finished, Finished) {
    let e = endpoint();
    let listen = format!("zenoh://fapstream/head3/frames?listen={e}");
    let sim = start(
        &[
            "sim",
            "--listen",
            &listen,
            "--keyfile",
            path(head_key),
            "--json",
        ]
        .map(String::from),
        "listening on",
    );
    let to = format!(
        "zenoh://fapstream/head3/frames?connect={e}&head=3&keyfile={}",
        path(host_key)
    );
    (host(&stream_args(&[&to], 2, &[])), sim.interrupt())
}

#[test]
fn a_signed_stream_over_zenoh_is_verified_end_to_end_and_another_key_is_refused() {
    let k = keys();
    let (host, sim) = signed_run(&k.head, &k.head);
    let h = host.json("signed stream --to zenoh://");
    let s = sim.json("signed sim --listen zenoh://");
    let ctx = format!("host: {h:#}\nsim: {s:#}");
    let sink = &h["sinks"][0];
    let sent = n(sink, "/sent");
    assert!(sent >= MIN_FRAMES, "{ctx}");
    assert_eq!(n(&s, "/frames_applied"), sent + NEUTRAL_FRAMES, "{ctx}");
    assert_eq!(n(&s, "/auth_rejected"), 0, "{ctx}");
    let device = &sink["device"];
    assert_eq!(host_auth_total(device), 0, "{ctx}");
    assert!(n(device, "/telemetry/frames_applied") > 0, "{ctx}");

    // Another key under the same id: the head applies nothing and refuses every frame; the
    // host fails, saying the head fails its signatures.
    let (host, sim) = signed_run(&k.head, &k.other);
    let h = assert_fails_signatures(&host);
    let s = sim.json("sim --listen zenoh:// (wrong key)");
    let ctx = format!("host: {h:#}\nsim: {s:#}");
    let sent = n(&h["sinks"][0], "/sent");
    assert_eq!(n(&s, "/frames_applied"), 0, "{ctx}");
    assert!(n(&s, "/auth_rejected") >= sent, "{ctx}");
    println!("zenoh signed: right key {sent} frames all verified; wrong key refused");
}

#[test]
fn a_keyed_recorder_writes_every_verified_frame_off_the_bus() {
    let k = keys();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("recorded.fap");
    let e = endpoint();
    let mut recorder = relay_until_idle(
        &format!(
            "zenoh://fapstream/head3/frames?listen={e}&head=3&keyfile={}",
            path(&k.head)
        ),
        &[&format!("file://{}", out.display())],
        "1s",
        &[],
    );
    let to = format!(
        "zenoh://fapstream/head3/frames?connect={e}&head=3&keyfile={}",
        path(&k.head)
    );
    let h = host(&stream_args(&[&to], 2, &[])).json("stream --to zenoh:// (keyed)");
    let r = recorder.finish().json("relay --from zenoh:// --to file://");
    let ctx = format!("host: {h:#}\nrecorder: {r:#}");
    let sink = &h["sinks"][0];
    let sent = n(sink, "/sent");
    assert!(sent >= MIN_FRAMES, "{ctx}");
    let src = &r["source"];
    assert_eq!(n(src, "/frames"), sent + NEUTRAL_FRAMES, "{ctx}");
    assert_eq!(n(src, "/rejected/unauthenticated"), 0, "{ctx}");
    assert_eq!(host_auth_total(&sink["device"]), 0, "{ctx}");
    // The recording is a valid .fap file with about as many frames as came off the bus
    // (the recorder's own clock paces what it writes).
    let text = std::fs::read(&out).expect("the recording exists");
    let file = fapstream::fap::text::read_fap(&text).expect("the recording parses");
    let frames = file.file.frames.len() as u64;
    assert!(
        frames >= sent * 8 / 10,
        "{frames} frames recorded of {sent}; {ctx}"
    );
    println!("zenoh recorder: host sent {sent} signed frames, {frames} recorded");
}
