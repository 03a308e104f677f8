//! `fapstream relay` through the real binaries: a `fapstream stream` in another process
//! relayed over UDP to a simulated head and a recording, and a sample recording relayed.

use std::path::Path;
use std::time::Duration;

use fapstream::fap::text::read_fap_file;
use fapstream_protocol::FapValues;
use serde_json::Value;

use fapstream_protocol::message::{Body, Command, CommandKind};

use crate::cli_support::{
    assert_nothing_rejected, fap_sample, fapstream, free_udp_port, n, relay_until_idle,
    smile_summary, stderr,
};
use crate::udp::Host;

/// Link-level neutral frames a host session sends when it shuts down, after the clock's.
const NEUTRAL_FRAMES: u64 = 2;

/// The low-level FAPs (3..=68) of a frame (what every profile of the `.fap` writer keeps),
/// an absent FAP as 0: a key frame sends absent FAPs to neutral (`PROTOCOL.md` §5.3), so
/// the relay's full frames list them at 0.
fn low(v: &FapValues) -> Vec<i32> {
    (3..=68).map(|f| v.get(f).unwrap_or(0)).collect()
}

fn held_frames(path: &Path) -> Vec<Vec<i32>> {
    let file = read_fap_file(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .file;
    file.held().iter().map(low).collect()
}

/// Every frame of `got` is a frame of `want`, in order (repeats and skips allowed: two
/// clocks at the same nominal rate).
fn assert_in_order_within(got: &[Vec<i32>], want: &[Vec<i32>]) {
    let mut i = 0;
    for (k, g) in got.iter().enumerate() {
        while i < want.len() && &want[i] != g {
            i += 1;
        }
        assert!(
            i < want.len(),
            "relayed frame {k} of {} is not a sent frame after the previous one: {g:?}",
            got.len()
        );
    }
}

#[test]
fn relay_relays_a_stream_from_another_process_through_its_jitter_buffer() {
    let dir = tempfile::tempdir().unwrap();
    let sent_file = dir.path().join("sent.fap");
    let relayed_file = dir.path().join("relayed.fap");
    let port = free_udp_port();
    let from = format!("udp://127.0.0.1:{port}?delay_ms=60");
    let head = "loopback?profile=examples/heads/head3.toml";
    let relayed_to = format!("file://{}", relayed_file.display());
    let mut relay = relay_until_idle(&from, &[head, &relayed_to], "1s", &[]);
    let to = format!("udp://127.0.0.1:{port}");
    let sent_to = format!("file://{}", sent_file.display());
    let host = smile_summary(&[&to, &sent_to], "2s");
    let r = relay.finish().json("relay");

    // The host's Hello was answered by the source, as by a head with no channels.
    let udp = &host["sinks"][0];
    assert_eq!(n(udp, "/device/hello/channels"), 0, "{udp:#}");
    let sent = n(udp, "/sent");
    assert!(sent >= 150, "{udp:#}");

    // What arrived: every frame the host sent (and its closing neutral frames), nothing
    // rejected.
    let s = &r["source"];
    assert!(
        s["sender"].as_str().unwrap().starts_with("127.0.0.1:"),
        "{s:#}"
    );
    let frames = n(s, "/frames");
    assert_eq!(frames, sent + NEUTRAL_FRAMES, "{s:#}");
    assert_nothing_rejected(s, &format!("{s:#}"));
    // The jitter buffer took every frame and held back all but the late ones; it holds
    // nothing at the end, and every frame it took left it or was cleared.
    let j = &s["jitter"];
    assert_eq!(n(j, "/queued"), frames, "{s:#}");
    assert_eq!(n(s, "/held") + n(j, "/late_released"), frames, "{s:#}");
    assert!(n(s, "/held") >= frames * 9 / 10, "{s:#}");
    assert_eq!(n(j, "/holding"), 0);
    assert_eq!(n(j, "/released") + n(j, "/cleared"), frames, "{s:#}");
    // Upstream silence after the stream sent the face to neutral, once.
    assert_eq!(n(s, "/watchdog_neutral"), 1, "{s:#}");
    assert_eq!(
        n(s, "/handed_over"),
        n(j, "/released") + n(s, "/watchdog_neutral"),
        "{s:#}"
    );
    // Each frame handed over was taken by the clock or replaced by a newer one first.
    assert_eq!(
        n(s, "/taken") + n(s, "/overwritten"),
        n(s, "/handed_over"),
        "{s:#}"
    );
    assert!(n(s, "/taken") >= frames * 3 / 4, "{s:#}");

    // What was applied: the clock's frames reached the simulated head, which applied them.
    let ticks = n(&r, "/clock/ticks");
    let sim = r["sinks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k.get("sim_head").is_some())
        .expect("the simulated head's sink");
    // (A loaded machine may replace a queued frame by a newer one: counted.)
    assert_eq!(n(sim, "/offered"), ticks, "{sim:#}");
    let delivered = n(sim, "/sent");
    assert!(delivered + n(sim, "/replaced_oldest") >= ticks, "{sim:#}");
    assert!(delivered >= ticks * 9 / 10, "{sim:#}");
    assert!(n(sim, "/sim_head/frames_applied") >= delivered, "{sim:#}");
    assert_eq!(n(sim, "/sim_head/frames_corrupted_applied"), 0);

    // The values crossed intact: every frame relayed (after the first arrival) is one the
    // host recorded, in order.
    let want = held_frames(&sent_file);
    let got: Vec<_> = held_frames(&relayed_file)
        .into_iter()
        .filter(|f| f.iter().any(|&v| v != 0))
        .collect();
    assert!(
        got.len() as u64 >= n(s, "/taken") / 2,
        "{} frames",
        got.len()
    );
    assert_in_order_within(&got, &want);
    println!(
        "relay: host sent {sent}, {frames} arrived, {} held back, {} late, {} taken, {} overwritten, head applied {}",
        n(s, "/held"),
        n(s, "/late"),
        n(s, "/taken"),
        n(s, "/overwritten"),
        n(sim, "/sim_head/frames_applied")
    );
}

#[test]
fn relay_plays_a_sample_recording_from_a_file_source() {
    let Some(input) = fap_sample("xface-new_joy.fap") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.fap");
    let from = format!("file://{}", input.display());
    let to = format!("file://{}", out.display());
    let run = fapstream(&[
        "relay",
        "--from",
        &from,
        "--to",
        &to,
        "--no-realtime",
        "--json",
    ]);
    assert!(run.status.success(), "relay: {}", stderr(&run));
    let r: Value = serde_json::from_slice(&run.stdout).unwrap();
    let want = held_frames(&input);
    let s = &r["source"];
    assert_eq!(n(s, "/frames"), want.len() as u64, "{s:#}");
    assert_eq!(n(s, "/rejected/malformed"), 0);
    // At the file's own rate every frame is shown once (a late clock skips, never bursts).
    let ticks = n(&r, "/clock/ticks");
    assert_eq!(ticks + n(&r, "/clock/skipped"), want.len() as u64, "{r:#}");
    assert_eq!(n(s, "/taken"), ticks, "{s:#}");
    assert_eq!(n(s, "/repeated_ticks"), 0);
    let got = held_frames(&out);
    assert_eq!(got.len() as u64, ticks);
    assert_in_order_within(&got, &want);
}

/// An emergency stop sent upstream (crafted bytes on a real socket) stops the relaying and
/// is forwarded to the relay's own head, where it latches: frames after it are counted and
/// not relayed, and the head ends the run still stopped (Resume is never forwarded).
#[test]
fn an_upstream_emergency_stop_reaches_the_relayed_head_and_latches() {
    let port = free_udp_port();
    let from = format!("udp://127.0.0.1:{port}?delay_ms=20");
    let mut relay = relay_until_idle(
        &from,
        &["loopback?profile=examples/heads/head3.toml"],
        "700ms",
        &[],
    );
    let mut host = Host::to(port);
    let session = 0x5eed;
    host.hello(session);
    assert!(host.hello_reply().is_some());
    let pace = |host: &mut Host, seqs: std::ops::RangeInclusive<u16>| {
        for seq in seqs {
            let f = host.frame(255, seq, 200 + i32::from(seq));
            host.send(&f);
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    pace(&mut host, 1..=40);
    let stop = host.bytes(
        255,
        1,
        Body::Command(Command::new(CommandKind::EmergencyStop, session)),
    );
    host.send(&stop);
    std::thread::sleep(Duration::from_millis(50));
    pace(&mut host, 41..=60);
    let done = relay.finish();
    let r = done.json("relay");
    let s = &r["source"];
    assert_eq!(n(s, "/frames"), 40, "{s:#}");
    assert_eq!(n(s, "/rejected/stopped"), 20, "{s:#}");
    assert_eq!(s["mode"], "emergency_stop", "{s:#}");
    assert_eq!(n(&r, "/stops_forwarded"), 1, "{r:#}");
    assert!(
        done.stderr.contains("EmergencyStop forwarded to loopback"),
        "{}",
        done.stderr
    );
    let sim = &r["sinks"][0];
    assert_eq!(
        n(sim, "/sim_head/mode"),
        4,
        "the head is still stopped: {sim:#}"
    );
}

/// Signed end to end (`PROTOCOL.md` §10): `stream --to udp://..?keyfile=K` and `relay --from
/// udp://..?keyfile=K` with one key file (made by `fapstream keygen`): every frame arrives
/// verified, and the host accepts every signed reply of the relay's source.
#[test]
fn a_signed_stream_is_relayed_with_every_message_verified_both_ways() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("link.key");
    let made = fapstream(&["keygen", key.to_str().unwrap()]);
    assert!(made.status.success(), "keygen: {}", stderr(&made));
    let port = free_udp_port();
    let from = format!("udp://127.0.0.1:{port}?keyfile={}", key.display());
    let mut relay = relay_until_idle(&from, &["loopback"], "700ms", &["--one-way"]);
    let to = format!("udp://127.0.0.1:{port}?keyfile={}", key.display());
    let host = smile_summary(&[&to], "1s");
    let r = relay.finish().json("relay");
    let s = &r["source"];
    let udp = &host["sinks"][0];
    assert_eq!(n(s, "/frames"), n(udp, "/sent") + NEUTRAL_FRAMES, "{s:#}");
    assert_eq!(n(s, "/rejected/unauthenticated"), 0, "{s:#}");
    assert!(n(s, "/replies_sent") > 0, "{s:#}");
    assert_eq!(n(udp, "/device/rejected"), 0, "{udp:#}");
    for reason in [
        "unsigned",
        "unknown_key",
        "replayed",
        "bad_tag",
        "unverifiable",
    ] {
        assert_eq!(
            n(udp, &format!("/device/auth/{reason}")),
            0,
            "{reason}: {udp:#}"
        );
    }
    assert!(n(udp, "/device/messages") > 0, "{udp:#}");
}

/// A relay's device that never answers is said, and fails the run, as for `stream`;
/// `--one-way` accepts it.
#[test]
fn a_relay_to_a_silent_device_fails_unless_one_way() {
    let Some(input) = fap_sample("xface-new_joy.fap") else {
        return;
    };
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = format!("udp://{}?hb=0", silent.local_addr().unwrap());
    let from = format!("file://{}", input.display());
    let args = ["relay", "--from", &from, "--to", &to, "--no-realtime"];
    let run = fapstream(&args);
    assert!(!run.status.success(), "a silent device fails the relay");
    let err = stderr(&run);
    assert!(
        err.contains("without a verified answer") && err.contains(&to),
        "the error names the silent link: {err}"
    );
    let mut one_way = args.to_vec();
    one_way.push("--one-way");
    let run = fapstream(&one_way);
    assert!(run.status.success(), "--one-way: {}", stderr(&run));
}
