//! `fba+tcp://` and `fba+udp://`: the bitstream read back by the FAP layer's own decoder
//! (`fapstream::fap::fba::decode_fba`) over real sockets, from the start and by a player
//! that joins late; and the `fba+tcp`/`fba+udp` sources fed by those sinks.

use std::io::Read;
use std::net::{TcpStream, UdpSocket};
use std::thread;
use std::time::Duration;

use fapstream::fap::FapValues;
use fapstream::fap::fba::decode_fba;

use super::common::{
    assert_in_order, assert_suffix, free_tcp_port, pace, stream, values, wait_for,
};

/// Connects to `port` (retrying while the sink opens) and reads until the sink closes.
pub(super) fn player(port: u16) -> thread::JoinHandle<Vec<u8>> {
    thread::spawn(move || {
        let mut s = None;
        for _ in 0..500 {
            if let Ok(c) = TcpStream::connect(("127.0.0.1", port)) {
                s = Some(c);
                break;
            }
            thread::sleep(Duration::from_millis(20));
        }
        let mut bytes = Vec::new();
        s.expect("the sink listens")
            .read_to_end(&mut bytes)
            .unwrap();
        bytes
    })
}

/// Decodes a whole TCP stream with the FAP layer's decoder: complete, every frame.
pub(super) fn decode_all(bytes: &[u8], what: &str) -> Vec<FapValues> {
    let d = decode_fba(bytes).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(d.complete, "{what}: {:?}", d.error);
    assert_eq!(d.fps, 50.0, "{what}");
    assert!(d.frames[0].intra, "{what}: a player's first frame is intra");
    d.frames.iter().map(|f| f.values).collect()
}

#[test]
fn a_tcp_player_decodes_every_frame_and_a_late_one_decodes_from_its_first() {
    let port = free_tcp_port();
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let address = format!("fba+tcp://127.0.0.1:{port}?intra_every=1000");
    let handle = fapstream::registry::sinks()
        .spawn(&address, rx, s.clone())
        .unwrap();
    let early = player(port);
    assert!(wait_for(Duration::from_secs(5), || handle
        .stats()
        .own
        .is_some_and(|o| o.value["receivers"] == 1)));
    pace(&tx, 0..30, Duration::from_millis(10), &s);
    let late = player(port);
    assert!(wait_for(Duration::from_secs(5), || handle
        .stats()
        .own
        .is_some_and(|o| o.value["receivers"] == 2)));
    pace(&tx, 30..60, Duration::from_millis(10), &s);
    let status = handle.shutdown();
    let sent: Vec<FapValues> = (0..60).map(values).collect();
    let early = early.join().unwrap();
    assert_eq!(decode_all(&early, "early player"), sent);
    let late_frames = decode_all(&late.join().unwrap(), "late player");
    // With intra frames only every 1000 frames, the late player decodes from the intra
    // frame made when it connected: the 30 frames sent after it, or a few more when the
    // sink took the connection before the last frames already queued to it (a loaded
    // machine).
    let k = assert_suffix(&late_frames, &sent, 30, "late player");
    assert!(
        (20..=30).contains(&k),
        "the late player decoded from frame {k}"
    );
    let own = status.own.clone().expect("fba figures");
    assert_eq!(own.value["joined"], 2, "{}", own.value);
    // Intra frames: the first, one forced when the late player connected, and those the
    // encoder makes when a change is too large for an inter frame; the early player got all.
    let intra = decode_fba(&early)
        .unwrap()
        .frames
        .iter()
        .filter(|f| f.intra)
        .count();
    assert!(intra >= 2, "{}", own.value);
    assert_eq!(own.value["intra_frames"], intra, "{}", own.value);
    assert_eq!(status.sent, 60, "{status:?}");
}

/// Splits a receiver's datagrams at every header and decodes each piece with the FAP
/// layer's decoder (a piece has no end code: every frame but no `complete`).
fn decode_datagrams(datagrams: &[Vec<u8>], what: &str) -> Vec<FapValues> {
    let mut out = Vec::new();
    let mut piece: Vec<u8> = Vec::new();
    let flush = |piece: &mut Vec<u8>, out: &mut Vec<FapValues>| {
        if !piece.is_empty() {
            let d = decode_fba(piece).unwrap_or_else(|e| panic!("{what}: {e}"));
            out.extend(d.frames.iter().map(|f| f.values));
            piece.clear();
        }
    };
    for d in datagrams {
        if d.starts_with(&[0, 0, 1, 0xBA]) {
            flush(&mut piece, &mut out);
        } else if piece.is_empty() && d != &[0, 0, 1, 0xB1] {
            panic!("{what}: a frame datagram before any header");
        }
        piece.extend_from_slice(d);
    }
    flush(&mut piece, &mut out);
    out
}

/// Receives datagrams until the end code.
fn receive(socket: UdpSocket) -> thread::JoinHandle<Vec<Vec<u8>>> {
    thread::spawn(move || {
        socket
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let mut all = Vec::new();
        let mut buf = [0u8; 65536];
        while let Ok(n) = socket.recv(&mut buf) {
            all.push(buf[..n].to_vec());
            if buf[..n] == [0, 0, 1, 0xB1] {
                break;
            }
        }
        all
    })
}

#[test]
fn udp_receivers_decode_from_an_intra_datagram_including_one_that_joins() {
    let dest = UdpSocket::bind("127.0.0.1:0").unwrap();
    let dest_port = dest.local_addr().unwrap().port();
    let sink_port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let address =
        format!("fba+udp://127.0.0.1:{dest_port}?intra_every=20&bind=127.0.0.1:{sink_port}");
    let handle = fapstream::registry::sinks()
        .spawn(&address, rx, s.clone())
        .unwrap();
    let first = receive(dest);
    pace(&tx, 0..25, Duration::from_millis(10), &s);
    let joiner = UdpSocket::bind("127.0.0.1:0").unwrap();
    joiner.send_to(b"join", ("127.0.0.1", sink_port)).unwrap();
    assert!(wait_for(Duration::from_secs(5), || handle
        .stats()
        .own
        .is_some_and(|o| o.value["joined"] == 1)));
    let second = receive(joiner);
    pace(&tx, 25..60, Duration::from_millis(10), &s);
    let status = handle.shutdown();
    let sent: Vec<FapValues> = (0..60).map(values).collect();
    let got = first.join().unwrap();
    assert_eq!(got.last().unwrap(), &[0, 0, 1, 0xB1], "the end code last");
    assert_eq!(got.len(), 61, "one datagram per frame and the end");
    // Intra frames (the datagrams with a header, each starting with an intra frame): the
    // first, every 20th, one forced when the second receiver joined, and those the encoder
    // makes when a change is too large for an inter frame; as many as the sink counted.
    let intra_datagrams: Vec<&Vec<u8>> = got
        .iter()
        .filter(|d| d.starts_with(&[0, 0, 1, 0xBA]))
        .collect();
    let own = status.own.clone().expect("fba figures");
    assert_eq!(
        intra_datagrams.len() as u64,
        own.value["intra_frames"].as_u64().unwrap(),
        "{status:?}"
    );
    assert!(intra_datagrams.len() >= 4, "{status:?}");
    for d in &intra_datagrams {
        let one = decode_fba(d).unwrap();
        assert!(one.frames.len() == 1 && one.frames[0].intra, "{one:?}");
    }
    let inter = got.len() - 1 - intra_datagrams.len();
    assert!(
        got.iter()
            .filter(|d| d.starts_with(&[0, 0, 1, 0xBB]))
            .all(|d| d[4] & 0x80 == 0),
        "a datagram without a header is an inter frame ({inter} of them)"
    );
    assert_eq!(decode_datagrams(&got, "first receiver"), sent);
    let joined = decode_datagrams(&second.join().unwrap(), "joining receiver");
    let k = assert_suffix(&joined, &sent, 30, "joining receiver");
    // At the frame after the 25 sent before it joined, or a few before when the sink took
    // the join ahead of frames already queued to it (a loaded machine).
    assert!((20..=30).contains(&k), "joined at frame {k}");
}

/// Collects the distinct frames a source hands to the clock until it ends; asserts they are
/// the frames sent, in order, less only those the source counted as overwritten (handed
/// over before this poller took the one before: a stall of this shared machine).
fn drain_all(opened: fapstream::source::Opened, timeout: Duration, sent: &[FapValues], what: &str) {
    let (got, status) = drain(opened, timeout);
    assert_in_order(&got, sent, what);
    assert_eq!(
        got.len() as u64 + status.overwritten,
        sent.len() as u64,
        "{what}: {status:?}"
    );
    assert!(status.overwritten <= 4, "{what}: {status:?}");
    assert_eq!(got.last(), sent.last(), "{what}");
}

/// Collects the distinct frames a source hands to the clock until it ends, and its status.
fn drain(
    mut opened: fapstream::source::Opened,
    timeout: Duration,
) -> (Vec<FapValues>, fapstream::source::SourceStatus) {
    let mut got: Vec<FapValues> = Vec::new();
    let end = std::time::Instant::now() + timeout;
    let mut out = FapValues::default();
    while std::time::Instant::now() < end {
        let running = opened.feed.frame(0, &mut out);
        if out.mask.iter().next().is_some() && got.last() != Some(&out) {
            got.push(out);
        }
        if !running {
            break;
        }
        thread::sleep(Duration::from_micros(500));
    }
    (got, opened.handle.stop())
}

#[test]
fn fba_sources_read_the_sinks_streams_frame_by_frame() {
    let s = stream(50.0);
    let sent: Vec<FapValues> = (0..40).map(values).collect();
    // TCP: the source connects to the sink's server.
    let port = free_tcp_port();
    let (tx, rx) = crossbeam_channel::bounded(64);
    let sink = fapstream::registry::sinks()
        .spawn(&format!("fba+tcp://127.0.0.1:{port}"), rx, s.clone())
        .unwrap();
    // A fixed delay: every frame is handed over 40 ms after its time, none bunched, and a
    // hiccup of this shared machine (up to 500 ms) drops none.
    let source = fapstream::registry::sources()
        .open(&format!(
            "fba+tcp://127.0.0.1:{port}?delay_ms=40&late_ms=500"
        ))
        .unwrap();
    let want = sent.clone();
    let reader = thread::spawn(move || drain_all(source, Duration::from_secs(20), &want, "tcp"));
    assert!(wait_for(Duration::from_secs(5), || sink
        .stats()
        .own
        .is_some_and(|o| o.value["receivers"] == 1)));
    pace(&tx, 0..40, Duration::from_millis(20), &s);
    sink.shutdown();
    reader.join().unwrap();

    // UDP: the sink sends to the source's port.
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let source = fapstream::registry::sources()
        .open(&format!(
            "fba+udp://127.0.0.1:{port}?delay_ms=40&late_ms=500"
        ))
        .unwrap();
    let reader = thread::spawn(move || drain_all(source, Duration::from_secs(20), &sent, "udp"));
    let (tx, rx) = crossbeam_channel::bounded(64);
    let sink = fapstream::registry::sinks()
        .spawn(&format!("fba+udp://127.0.0.1:{port}"), rx, s.clone())
        .unwrap();
    pace(&tx, 0..40, Duration::from_millis(20), &s);
    sink.shutdown();
    reader.join().unwrap();
}

#[test]
fn bad_fba_addresses_are_refused_with_the_key_named() {
    let err = fapstream::registry::sinks()
        .create("fba+udp://127.0.0.1:9?intra_every=0")
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("intra_every"), "{err}");
    let err = fapstream::registry::sources()
        .create("fba+udp://127.0.0.1:9?join=nowhere")
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("join"), "{err}");
}
