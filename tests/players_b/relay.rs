//! Greta both ways through the real binary and a real ActiveMQ broker:
//! - `fapstream relay --from greta+stomp://... --to udp://...` moves frames a stand-in Greta
//!   publishes (as `FAPSender` does) to a UDP receiver that decodes the protocol's
//!   datagrams;
//! - `fapstream stream --to greta+stomp://...` publishes messages a stand-in `FAPReceiver`
//!   reads as Greta would: TextMessages (no `content-length`), `FAPSender`'s properties,
//!   68 mask tokens, no FAP 1/2, Greta frame numbers 40 ms apart.

use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

use fapstream::protocol::message::Body;
use fapstream::protocol::udp::decode_datagram;
use serde_json::Value;

use crate::broker::broker_or_skip;
use crate::cli_support::{fapstream, relay_until_idle, stderr};
use crate::greta_peer::{Frame, Peer, greta_reads};

fn n(v: &Value, path: &str) -> u64 {
    v.pointer(path)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("{path} missing in {v:#}"))
}

/// Greta frame `i` of the test's utterance: the eyelids and the jaw move with `i`.
fn greta_frame(i: i32) -> Frame {
    let mut values = BTreeMap::new();
    values.insert(3, 10 * i);
    values.insert(19, 500 - 7 * i);
    values.insert(20, 500 - 7 * i);
    if i % 5 == 0 {
        values.insert(31, -3 * i);
    }
    Frame {
        number: 4000 + i,
        values,
    }
}

/// The values of FAP 3 in every FAP frame received on `rx` until it has been quiet for
/// `quiet` after the first one, leaving out the neutral frames (every FAP at 0) a sink sends
/// its head when it shuts down.
fn receive_fap3(rx: &UdpSocket, quiet: Duration, limit: Duration) -> Vec<i32> {
    rx.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let mut got = Vec::new();
    let begun = Instant::now();
    let mut last = Instant::now();
    let mut buf = [0u8; 2048];
    while begun.elapsed() < limit && (got.is_empty() || last.elapsed() < quiet) {
        let Ok((len, _)) = rx.recv_from(&mut buf) else {
            continue;
        };
        let m = decode_datagram(&buf[..len]).expect("every datagram decodes");
        let Body::FapFrame(f) = m.body else {
            continue;
        };
        let v = f.values;
        if v.mask.iter().all(|n| v.get(n) == Some(0)) {
            continue;
        }
        if let Some(x) = v.get(3) {
            got.push(x);
            last = Instant::now();
        }
    }
    got
}

#[test]
fn relay_moves_frames_greta_publishes_to_a_udp_head() {
    let Some(b) = broker_or_skip("relay_moves_frames_greta_publishes_to_a_udp_head") else {
        return;
    };
    let topic = "greta.FAP.relaytest";
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = rx.local_addr().unwrap().port();
    let from = format!("greta+stomp://{}?topic={topic}", b.stomp);
    let to = format!("udp://127.0.0.1:{port}?hb=0");
    let mut relay = relay_until_idle(&from, &[&to], "1500ms", &["--one-way"]);
    let receiver = std::thread::spawn(move || {
        receive_fap3(&rx, Duration::from_secs(3), Duration::from_secs(40))
    });

    // Greta's realizer: frames one by one at 25 fps, then an utterance's 20 frames in one
    // message ahead of their time, then the stream's last frame.
    let mut greta = Peer::connect(&b.stomp);
    let sent: Vec<Frame> = (0..60).map(greta_frame).collect();
    for f in &sent[..30] {
        greta.publish(topic, std::slice::from_ref(f));
        std::thread::sleep(Duration::from_millis(40));
    }
    greta.publish(topic, &sent[30..50]);
    std::thread::sleep(Duration::from_millis(800));
    for f in &sent[50..] {
        greta.publish(topic, std::slice::from_ref(f));
        std::thread::sleep(Duration::from_millis(40));
    }
    let got = receiver.join().unwrap();
    let r = relay.finish().json("relay");
    let s = &r["source"];

    // Every message arrived and decoded; every frame was taken in, held back until its time
    // on Greta's clock and released; none was stale.
    assert_eq!(n(s, "/received"), 41, "{s:#}");
    assert_eq!(n(s, "/decoded"), 41, "{s:#}");
    assert_eq!(n(s, "/frames"), 60, "{s:#}");
    assert_eq!(n(s, "/rejected/malformed"), 0, "{s:#}");
    assert_eq!(n(s, "/rejected/stale"), 0, "{s:#}");
    let j = &s["jitter"];
    assert_eq!(n(j, "/queued"), 60, "{s:#}");
    assert_eq!(n(j, "/released"), 60, "{s:#}");
    assert_eq!(n(s, "/held"), 60, "{s:#}");
    assert_eq!(n(j, "/holding"), 0, "{s:#}");
    assert!(s["sender"].as_str().unwrap().contains("ActiveMQ"), "{s:#}");
    // The relay's clock ran at Greta's 25 fps.
    assert_eq!(r["clock"]["rate_hz"].as_f64(), Some(25.0), "{r:#}");

    // What the head received: frames of the sent utterance, in order, ending on its last.
    let want: Vec<i32> = sent.iter().map(|f| f.values[&3]).collect();
    assert!(!got.is_empty(), "no frame reached the UDP head");
    let mut k = 0;
    for v in &got {
        while k < want.len() && want[k] != *v {
            k += 1;
        }
        assert!(k < want.len(), "{v} is not a sent frame in order: {got:?}");
    }
    assert_eq!(got.last(), want.last(), "the last frame reached the head");
    let distinct: std::collections::BTreeSet<_> = got.iter().collect();
    assert!(
        distinct.len() >= 45,
        "{} of 60 frames reached the head: {got:?}",
        distinct.len()
    );
    let udp = r["sinks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["address"].as_str().is_some_and(|a| a.starts_with("udp")))
        .expect("the udp sink");
    assert!(n(udp, "/sent") >= got.len() as u64, "{udp:#}");
    println!(
        "relay from Greta: 41 messages, 60 frames arrived, {} held back, {} released, {} taken by the clock; the head got {} frames ({} distinct)",
        n(s, "/held"),
        n(j, "/released"),
        n(s, "/taken"),
        got.len(),
        distinct.len()
    );
}

#[test]
fn stream_publishes_what_greta_s_receiver_reads() {
    let Some(b) = broker_or_skip("stream_publishes_what_greta_s_receiver_reads") else {
        return;
    };
    let mut greta = Peer::connect(&b.stomp);
    greta.subscribe("greta.FAP");
    let to = format!("greta+stomp://{}?frame0=100", b.stomp);
    let out = fapstream(&[
        "stream",
        "--to",
        &to,
        "--fps",
        "50",
        "--duration",
        "1s",
        "--play",
        "smile",
        "--no-realtime",
        "--json",
    ]);
    assert!(out.status.success(), "stream: {}", stderr(&out));
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    let sink = &summary["sinks"][0];
    let g = &sink["greta"];

    let mut messages = Vec::new();
    while let Some(m) = greta.next(Duration::from_secs(2)) {
        assert_eq!(m.command, "MESSAGE", "{m:?}");
        messages.push(m);
    }
    assert_eq!(messages.len() as u64, n(g, "/messages"), "{g:#}");
    assert!(messages.len() >= 20, "{} messages", messages.len());
    // At 50 fps, every other stream frame shares a Greta frame with the one before.
    assert!(n(g, "/merged") >= 20, "{g:#}");
    let mut numbers = Vec::new();
    for m in &messages {
        let h = &m.headers;
        assert!(
            !h.contains_key("content-length"),
            "a TextMessage (Greta's TextReceiver reads nothing else): {h:?}"
        );
        for (k, v) in [
            ("content-type", "utterance"),
            ("datatype", "FAP"),
            ("event", "single"),
            ("source", "fapstream"),
        ] {
            assert_eq!(h.get(k).map(String::as_str), Some(v), "{k}: {h:?}");
        }
        for k in ["content-id", "usertime", "content-creation-time"] {
            assert!(h.contains_key(k), "{k}: {h:?}");
        }
        assert!(m.body.starts_with('\n'), "FAPSender's leading newline");
        let mask_line = m.body.lines().nth(1).unwrap();
        assert_eq!(mask_line.split_whitespace().count(), 68, "{mask_line:?}");
        let frames = greta_reads(&m.body);
        assert_eq!(frames.len(), 1);
        let f = &frames[0];
        assert!(
            !f.values.contains_key(&1) && !f.values.contains_key(&2),
            "{f:?}"
        );
        assert!(f.values.keys().all(|&k| (3..=68).contains(&k)));
        numbers.push(f.number);
    }
    // Greta's clock: frame0 + t × 25, one message per Greta frame.
    assert!((100..=102).contains(&numbers[0]), "{numbers:?}");
    assert!(numbers.windows(2).all(|w| w[1] > w[0]), "{numbers:?}");
    let span = numbers.last().unwrap() - numbers[0];
    // The stream runs `--duration` (1 s) and then fades the face to neutral over the
    // engine's stop fade (`EngineConfig::stop_fade`, 300 ms) and sends that last neutral
    // frame: 66 ticks at 50 fps (the JSON's `clock.ticks`), 1.3 s from the first to the
    // last, which is 32.5 Greta frames (40 ms each).
    let ticks = n(&summary, "/clock/ticks");
    assert!((64..=68).contains(&ticks), "{summary:#}");
    assert!(
        (31..=34).contains(&span),
        "1 s plus the 300 ms stop fade is about 33 Greta frames: {numbers:?}"
    );
    assert!(
        messages
            .iter()
            .any(|m| greta_reads(&m.body)[0].values.values().any(|&v| v != 0))
    );
}
