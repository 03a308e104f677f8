//! Signed operation end to end (`PROTOCOL.md` §10, §11.1): a host link with a key file
//! streams to a simulated head that holds the key (`HeadOptions::key`), over the in-process
//! loopback and over a real UDP socket pair; a host with the wrong key or none is refused and
//! the head stays neutral; a head with time sync holds a clock mapping through the host.
//!
//! Everything runs the real code paths: the host's `ProtocolSink` and `Session` sign and
//! verify, the bytes cross the simulated link, the firmware's `Device::receive` verifies.

use std::net::UdpSocket;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use fapstream::head::{HeadOptions, Profile};
use fapstream::link::keyfile::LinkKey;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::realtime::{RealTimeSim, RealTimeSummary};
use fapstream::sink::{DeviceReport, HeadCommand, OutFrame, SinkHandle, StreamInfo};
use fapstream_protocol::message::AckResult;

use super::common::{Rig, head, keys, moving_face, start_rig};

const RATE_HZ: f64 = 50.0;
/// 0.6 s of frames.
const FRAMES: u64 = 30;
/// How long to wait for an answer on a loaded machine.
const PATIENCE: Duration = Duration::from_secs(5);

fn options(key: Option<&LinkKey>, time_sync: bool) -> HeadOptions {
    HeadOptions {
        key: key.map(LinkKey::signing_key),
        time_sync,
        floor_file: None,
        unique_id: None,
    }
}

fn start(endpoint: &str, head_options: HeadOptions, host_key: Option<&Path>) -> Rig {
    start_rig(endpoint, "latency=1ms", 3, head_options, host_key, RATE_HZ)
}

fn stream_frames(tx: &Sender<OutFrame>, rate_hz: f64) {
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let start = Instant::now();
    for i in 0..FRAMES {
        if let Some(wait) = (start + period * i as u32).checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let ts = (i as f64 * 1e6 / rate_hz) as u64;
        tx.send(OutFrame::new(moving_face(ts).unwrap(), i, ts))
            .expect("sink worker alive");
    }
}

/// Waits until `cond` holds of the host's device info (or `PATIENCE` passed).
fn until_device(handle: &SinkHandle, cond: impl Fn(&DeviceReport) -> bool) -> DeviceReport {
    let from = Instant::now();
    loop {
        let d = handle.device().unwrap_or_default();
        if cond(&d) || from.elapsed() > PATIENCE {
            return d;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn neutral_everywhere(profile: &Profile, s: &RealTimeSummary) -> bool {
    s.commanded
        .iter()
        .zip(&profile.channels)
        .all(|(c, ch)| (c - ch.config.range.neutral).abs() < 1e-3)
}

#[test]
fn a_keyed_host_drives_a_keyed_head_and_its_commands_are_acknowledged() {
    let k = keys();
    let rig = start("signed", options(Some(&k.key), false), Some(&k.head));
    stream_frames(&rig.tx, rig.stream.rate_hz);
    let d = until_device(&rig.handle, |d| d.hello.is_some() && d.telemetry.is_some());
    let s = rig.sim.summary();
    assert!(
        s.frames_applied >= FRAMES * 8 / 10,
        "signed frames are applied: {s:?}"
    );
    assert!(s.hellos_answered >= 1, "{s:?}");
    assert_eq!(s.auth_rejected, 0, "{s:?}");
    assert!(
        !neutral_everywhere(&rig.profile, &s),
        "the head moved: {s:?}"
    );
    assert!(d.hello.is_some(), "the head's signed Hello verified: {d:?}");
    let t = d.telemetry.as_ref().expect("signed Telemetry verified");
    assert_eq!(t.counters.auth_rejected, 0, "{t:?}");
    assert_eq!(d.auth.total(), 0, "{d:?}");

    // An emergency stop and a resume, each signed and acknowledged.
    for (command, code, mode) in [
        (HeadCommand::EmergencyStop, 2, 4),
        (HeadCommand::Resume, 3, 1),
    ] {
        rig.handle.command(command).unwrap();
        let d = until_device(&rig.handle, |d| d.last_ack.is_some_and(|a| a.code == code));
        let ack = d
            .last_ack
            .unwrap_or_else(|| panic!("no ack for {command:?}: {d:?}"));
        assert_eq!(
            (ack.code, ack.result, ack.mode),
            (code, AckResult::Accepted, mode)
        );
        assert_eq!(d.unauthenticated_acks, 0, "{d:?}");
    }
    let stats = rig.handle.shutdown();
    let s = rig.sim.stop();
    assert_eq!(s.auth_rejected, 0, "{s:?}");
    assert_eq!(stats.frames_in, FRAMES);
    eprintln!(
        "signed loopback: {} of {} frames applied, {} messages to the host, latency {:?}",
        s.frames_applied, s.frames_in, s.messages_out, s.latency_ms
    );
}

/// A host that does not hold the head's key: nothing it sends is acted on (`command` is
/// refused too: not an emergency stop from a keyless host, which the head would carry out,
/// PROTOCOL.md §10.3 D2).
fn refused(
    endpoint: &str,
    host_key: Option<&Path>,
    command: HeadCommand,
) -> (RealTimeSummary, DeviceReport) {
    let k = keys();
    let rig = start(endpoint, options(Some(&k.key), false), host_key);
    stream_frames(&rig.tx, rig.stream.rate_hz);
    // (Commands overtake queued frames: let the last frames reach the head first.)
    let from = Instant::now();
    while rig.sim.summary().frames_offered < FRAMES && from.elapsed() < PATIENCE {
        std::thread::sleep(Duration::from_millis(10));
    }
    rig.handle.command(command).unwrap();
    let d = until_device(&rig.handle, |d| d.unauthenticated_acks > 0);
    let s = rig.sim.summary();
    assert_eq!(s.frames_applied, 0, "{s:?}");
    assert!(s.frames_offered >= FRAMES * 9 / 10, "{s:?}");
    assert!(
        s.auth_rejected >= s.frames_offered,
        "every frame rejected and counted by the device: {s:?}"
    );
    assert_eq!(s.hellos_answered, 0, "{s:?}");
    assert_eq!(
        s.mode, 0,
        "idle: not even the command is carried out: {s:?}"
    );
    assert!(neutral_everywhere(&rig.profile, &s), "{s:?}");
    assert!(
        d.unauthenticated_acks >= 1,
        "the host reports the Unauthenticated answer: {d:?}"
    );
    let stats = rig.handle.shutdown();
    assert!(
        stats.last_error.as_deref().is_some_and(|e| !e.is_empty()),
        "{stats:?}"
    );
    let s = rig.sim.stop();
    assert_eq!(s.frames_applied, 0, "{s:?}");
    (s, d)
}

#[test]
fn a_host_with_the_wrong_key_is_refused_and_the_head_stays_neutral() {
    let k = keys();
    let (s, d) = refused("wrong", Some(&k.other), HeadCommand::EmergencyStop);
    // The head's own messages are signed with its key: the host rejects them (same id,
    // another key: bad tag) and acts on none; the unsigned refusal is reported, not acted on.
    assert!(d.auth.bad_tag > 0, "{d:?}");
    assert!(d.hello.is_none() && d.last_ack.is_none(), "{d:?}");
    eprintln!(
        "wrong key: device rejected {}, host rejected {:?}, {} Unauthenticated acks",
        s.auth_rejected, d.auth, d.unauthenticated_acks
    );
}

#[test]
fn a_host_without_a_key_is_refused_and_rejects_the_heads_signed_messages() {
    let (s, d) = refused("nokey", None, HeadCommand::Neutral);
    assert!(
        d.auth.unknown_key > 0,
        "signed replies to a keyless host: {d:?}"
    );
    assert_eq!(
        d.last_ack.map(|a| a.result),
        Some(AckResult::Unauthenticated),
        "{d:?}"
    );
    eprintln!(
        "no key: device rejected {}, host rejected {:?}, {} Unauthenticated acks",
        s.auth_rejected, d.auth, d.unauthenticated_acks
    );
}

/// Device minus host clock as the head's mapping says, against the truth: the host's header
/// clock counts from the stream origin, the head's from its start.
fn check_clock(rig: &Rig) -> (i64, u32) {
    let from = Instant::now();
    let mut s = rig.sim.summary();
    while s.clock_offset_us.is_none() && from.elapsed() < PATIENCE {
        std::thread::sleep(Duration::from_millis(10));
        s = rig.sim.summary();
    }
    let (offset, rtt) = match (s.clock_offset_us, s.clock_rtt_us) {
        (Some(o), Some(r)) => (o, r),
        _ => panic!("no clock mapping within {PATIENCE:?}: {s:?}"),
    };
    let truth = rig
        .stream
        .origin
        .duration_since(rig.sim.started_at())
        .as_micros() as u32;
    let error = i64::from(offset.wrapping_sub(truth) as i32);
    assert!(
        error.unsigned_abs() <= u64::from(rtt / 2) + 2,
        "offset {offset} µs, truth {truth} µs, error {error} µs, round trip {rtt} µs"
    );
    // A 2 ms exchange; a loaded machine may hold either side off for a while.
    assert!(rtt < 1_000_000, "loopback round trip {rtt} µs");
    assert_eq!(s.auth_rejected, 0, "{s:?}");
    (error, rtt)
}

#[test]
fn a_time_synced_head_maps_the_hosts_clock_signed_and_unsigned() {
    let k = keys();
    for (name, key, host_key) in [
        ("sync-signed", Some(&k.key), Some(k.head.as_path())),
        ("sync-plain", None, None),
    ] {
        let rig = start(name, options(key, true), host_key);
        let (error, rtt) = check_clock(&rig);
        let d = rig.handle.device().unwrap_or_default();
        assert_eq!(d.auth.total(), 0, "{d:?}");
        rig.handle.shutdown();
        rig.sim.stop();
        eprintln!("{name}: clock offset error {error} µs, round trip {rtt} µs");
    }
}

/// The `sim --listen` loop on a real UDP socket: datagrams from the host cross to the head
/// as bytes, the head's (signed) messages go back to the sender.
fn udp_head(
    key: &LinkKey,
) -> (
    u16,
    Arc<AtomicBool>,
    std::thread::JoinHandle<RealTimeSummary>,
) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(1)))
        .unwrap();
    let port = socket.local_addr().unwrap().port();
    let stop = Arc::new(AtomicBool::new(false));
    let mut sim = RealTimeSim::with_options(
        head("head3.toml"),
        LinkSpec::parse("").unwrap(),
        9,
        options(Some(key), false),
    )
    .unwrap();
    let flag = stop.clone();
    let thread = std::thread::spawn(move || {
        let mut peer = None;
        let mut buf = [0u8; 1500];
        let mut out = Vec::new();
        while !flag.load(Ordering::Acquire) {
            if let Ok((n, from)) = socket.recv_from(&mut buf) {
                peer = Some(from);
                let _ = sim.send_bytes_to_head(&buf[..n]);
            }
            out.clear();
            sim.poll_bytes(&mut out);
            if let Some(p) = peer {
                for m in &out {
                    let _ = socket.send_to(m, p);
                }
            }
        }
        sim.summary()
    });
    (port, stop, thread)
}

#[test]
fn signed_operation_works_over_a_real_udp_socket_pair() {
    let k = keys();
    let (port, stop, thread) = udp_head(&k.key);
    let stream = StreamInfo {
        rate_hz: RATE_HZ,
        name: "signing-udp".to_string(),
        origin: Instant::now(),
    };
    let (tx, frames) = crossbeam_channel::bounded(16);
    let handle = fapstream::registry::sinks()
        .spawn(
            &format!("udp://127.0.0.1:{port}?keyfile={}", k.head.display()),
            frames,
            stream,
        )
        .unwrap();
    stream_frames(&tx, RATE_HZ);
    handle.command(HeadCommand::Neutral).unwrap();
    let d = until_device(&handle, |d| d.last_ack.is_some() && d.telemetry.is_some());
    let ack = d.last_ack.expect("the signed command was acknowledged");
    assert_eq!((ack.code, ack.result), (1, AckResult::Accepted), "{d:?}");
    assert_eq!(d.auth.total(), 0, "{d:?}");
    assert!(d.hello.is_some(), "{d:?}");
    handle.shutdown();
    stop.store(true, Ordering::Release);
    let s = thread.join().unwrap();
    assert!(s.frames_applied >= FRAMES * 8 / 10, "{s:?}");
    assert_eq!(s.auth_rejected, 0, "{s:?}");
    assert_eq!(s.mode, 3, "parked by the signed command: {s:?}");
    eprintln!(
        "signed UDP: {} of {} frames applied, ack {:?}",
        s.frames_applied, s.frames_in, ack.result
    );
}
