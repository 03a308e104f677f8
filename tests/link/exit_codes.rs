//! The host tells the truth, through the real binary (issue #17 item 8): `stream` and `play`
//! say per device link whether the device answered (its identity), is silent (what was
//! seen), refuses (why) or fails our signatures, in the summary and its JSON, and exit
//! non-zero when a device link never answered or refused for the whole run; `--one-way`
//! excuses silence only.

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use fapstream_protocol::message::{AckResult, Body, CommandAck, Header, Message};
use fapstream_protocol::udp;

use crate::cli_support::{fapstream, free_udp_port, stderr};

fn stream_to(to: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "stream",
        "--to",
        to,
        "--fps",
        "50",
        "--duration",
        "1s",
        "--people",
        "3",
        "--no-realtime",
        "--json",
    ];
    args.extend_from_slice(extra);
    fapstream(&args)
}

/// The `device_state` of the first sink in a run's JSON summary.
fn state(out: &std::process::Output) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "no JSON summary ({e}):\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            stderr(out)
        )
    });
    v["sinks"][0]["device_state"].clone()
}

#[test]
fn stream_to_a_silent_udp_port_says_so_and_fails_unless_one_way() {
    let to = format!("udp://127.0.0.1:{}?hb=0", free_udp_port());
    let out = stream_to(&to, &[]);
    let s = state(&out);
    assert!(!out.status.success(), "exit 0 to a silent port: {s}");
    assert_eq!(s["state"], "silent", "{s}");
    assert_eq!(s["seen"], "port_unreachable", "{s}");
    assert!(s["count"].as_u64().unwrap() > 0, "{s}");
    let err = stderr(&out);
    assert!(
        err.contains(&to) && err.contains("ICMP port unreachable") && err.contains("--one-way"),
        "{err}"
    );
    let out = stream_to(&to, &["--one-way"]);
    assert!(out.status.success(), "--one-way: {}", stderr(&out));
    assert_eq!(state(&out)["state"], "silent");
}

#[test]
fn stream_to_a_loopback_link_with_nothing_attached_says_how_to_attach_a_head() {
    let out = stream_to("loopback", &[]);
    let s = state(&out);
    assert!(!out.status.success(), "exit 0 with nothing attached: {s}");
    assert_eq!(s["state"], "silent", "{s}");
    assert_eq!(s["seen"], "no_peer", "{s}");
    assert!(s["dropped"].as_u64().unwrap() > 0, "{s}");
    let err = stderr(&out);
    assert!(
        err.contains("nothing is attached to the loopback link")
            && err.contains("loopback?profile=FILE"),
        "{err}"
    );
}

/// A scripted head on a UDP socket that answers every message with an (unsigned, on an
/// unkeyed link therefore believed) CommandAck refusing as Unauthenticated.
fn refusing_head() -> (u16, Arc<AtomicBool>, std::thread::JoinHandle<u64>) {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let port = sock.local_addr().unwrap().port();
    let stop = Arc::new(AtomicBool::new(false));
    let done = stop.clone();
    let t = std::thread::spawn(move || {
        let mut buf = [0u8; 512];
        let mut out = [0u8; 512];
        let mut answered = 0u64;
        while !done.load(Ordering::Relaxed) {
            let Ok((n, from)) = sock.recv_from(&mut buf) else {
                continue;
            };
            let Ok(m) = udp::decode_datagram(&buf[..n]) else {
                continue;
            };
            let session = match &m.body {
                Body::Hello(h) => h.session,
                Body::Command(c) => c.session,
                _ => continue,
            };
            let ack = Message::new(
                Header {
                    head_id: 3,
                    seq: answered as u16,
                    timestamp_us: 1,
                    from_device: true,
                },
                Body::CommandAck(CommandAck {
                    code: 3,
                    result: AckResult::Unauthenticated,
                    mode: 0,
                    command_seq: m.header.seq,
                    session,
                    watchdog_timeout_ms: 500,
                    stop_id: 1,
                }),
            );
            let n = udp::encode_datagram(&ack, &mut out).unwrap();
            let _ = sock.send_to(&out[..n], from);
            answered += 1;
        }
        answered
    });
    (port, stop, t)
}

#[test]
fn stream_to_a_refusing_head_says_why_and_fails_even_one_way() {
    let (port, stop, head) = refusing_head();
    let to = format!("udp://127.0.0.1:{port}?hb=0");
    let plain = stream_to(&to, &[]);
    let one_way = stream_to(&to, &["--one-way"]);
    stop.store(true, Ordering::Relaxed);
    assert!(head.join().unwrap() > 0, "the scripted head heard nothing");
    for out in [plain, one_way] {
        let s = state(&out);
        assert!(!out.status.success(), "exit 0 from a refusing head: {s}");
        assert_eq!(s["state"], "refused", "{s}");
        assert_eq!(s["reason"], "command", "{s}");
        assert_eq!(s["result"], "unauthenticated", "{s}");
        assert!(stderr(&out).contains("REFUSED"), "{}", stderr(&out));
    }
}

#[test]
fn stream_to_a_healthy_head_names_it_and_exits_zero() {
    let to = concat!(
        "loopback?profile=",
        env!("CARGO_MANIFEST_DIR"),
        "/examples/heads/head3.toml"
    );
    let out = stream_to(to, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let s = state(&out);
    assert_eq!(s["state"], "answered", "{s}");
    assert_eq!(s["identity"]["head_id"], 3, "{s}");
    assert_eq!(
        s["identity"]["unique_id"].as_str().unwrap().len(),
        16,
        "{s}"
    );
}

#[test]
fn play_to_a_silent_udp_port_fails_and_a_file_does_not() {
    let Some(input) = crate::cli_support::fap_sample("vreng_joy.fap") else {
        return;
    };
    let input = input.to_str().unwrap();
    let udp = format!("udp://127.0.0.1:{}?hb=0", free_udp_port());
    let dir = tempfile::tempdir().unwrap();
    let file = format!("file://{}", dir.path().join("copy.fap").display());
    let args = ["play", input, "--fps", "40", "--no-realtime", "--json"];
    let out = fapstream(&[&args[..], &["--to", &file, "--to", &udp]].concat());
    assert!(!out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["sinks"][0]["device_state"].is_null(), "a file has none");
    assert_eq!(v["sinks"][1]["device_state"]["state"], "silent");
    let out = fapstream(&[&args[..], &["--to", &file]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
}
