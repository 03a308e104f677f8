//! `vaps://`: a VREng stand-in written from VREng's sources (`humanoid.cpp`: the client's
//! setup/play writes and its UDP receiver; `bap.cpp`: the datagram parser, strtok on spaces,
//! a `2.1` header resets the masks and sets the frame count, then 68 mask tokens, the frame
//! number and one token per masked FAP, a frame numbered below the count ends the frames),
//! against fapstream's VAPS server on real sockets; and the `vaps` source against it.

use std::io::{Read, Write};
use std::net::{TcpStream, UdpSocket};
use std::thread;
use std::time::Duration;

use fapstream::FapValues;

use super::common::{free_tcp_port, pace, stream, values, wait_for};

/// What VREng's parser makes of the datagrams it received.
#[derive(Debug, Default)]
struct Played {
    /// Header datagrams (version, count).
    headers: Vec<(String, i64)>,
    /// Frames played: (frame number, FAP values of FAPs 1..=68 that were masked).
    frames: Vec<(i64, Vec<(usize, f64)>)>,
    /// Frames the parser took as "end of frames" (number below count).
    ended: usize,
    /// Whether the empty datagram (end of stream) came.
    end: bool,
}

/// `Bap::parse` as VREng's `bap.cpp` does it, for FAP streams: `atoi`/`atof` on tokens split
/// at spaces. A datagram is copied over the previous one's buffer without clearing it, as
/// `recvfrom` into VREng's `bapline` does, so a datagram that did not end on a space would
/// run into the old bytes.
fn vreng_parse(buf: &mut Vec<u8>, datagram: &[u8], played: &mut Played, count: &mut i64) {
    if datagram.is_empty() {
        played.end = true;
        return;
    }
    if buf.len() < datagram.len() {
        buf.resize(datagram.len(), 0);
    }
    buf[..datagram.len()].copy_from_slice(datagram);
    let text: String = String::from_utf8_lossy(buf)
        .split('\0')
        .next()
        .unwrap_or("")
        .to_string();
    let mut tok = text.split(' ').filter(|t| !t.is_empty());
    let atoi = |t: Option<&str>| -> i64 {
        let t = t.unwrap_or("");
        let end = t
            .char_indices()
            .find(|&(i, c)| !(c.is_ascii_digit() || (i == 0 && c == '-')))
            .map_or(t.len(), |(i, _)| i);
        t[..end].parse().unwrap_or(0)
    };
    let first = tok.next();
    if first == Some("2.1") || first == Some("2.0") {
        tok.next();
        tok.next();
        *count = atoi(tok.next());
        played.headers.push((first.unwrap().to_string(), *count));
        return;
    }
    let mut masks = [false; 69];
    let mut l = first;
    for m in masks.iter_mut().skip(1) {
        if l.is_some() {
            *m = atoi(l) != 0;
            l = tok.next();
        }
    }
    let frame = atoi(l);
    let mut faps = Vec::new();
    for (i, _) in masks.iter().enumerate().filter(|(_, m)| **m) {
        let Some(v) = tok.next() else { break };
        faps.push((i, v.parse::<f64>().unwrap_or(0.0)));
    }
    // A frame number is a uint16_t in VREng.
    if (frame as u16 as i64) < *count {
        played.ended += 1;
        return;
    }
    played.frames.push((frame, faps));
}

/// VREng's humanoid: binds its UDP port, connects, writes the setup and the play command
/// (`together`: in one write), plays what comes until the end of stream; then `teardown`.
fn vreng(port: u16, rate: &str, together: bool) -> thread::JoinHandle<Played> {
    let rate = rate.to_string();
    thread::spawn(move || {
        let udp = UdpSocket::bind("127.0.0.1:0").unwrap();
        udp.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let p = udp.local_addr().unwrap().port();
        let mut tcp = None;
        for _ in 0..500 {
            if let Ok(c) = TcpStream::connect(("127.0.0.1", port)) {
                tcp = Some(c);
                break;
            }
            thread::sleep(Duration::from_millis(20));
        }
        let mut tcp = tcp.expect("the VAPS server listens");
        let setup = format!("setup p={p} r={rate} ");
        if together {
            tcp.write_all(format!("{setup}play f=live.fap").as_bytes())
                .unwrap();
        } else {
            tcp.write_all(setup.as_bytes()).unwrap();
            thread::sleep(Duration::from_millis(30));
            tcp.write_all(b"play f=live.fap").unwrap();
        }
        let (mut played, mut buf, mut count) = (Played::default(), Vec::new(), 0i64);
        let mut d = [0u8; 8192];
        while let Ok(n) = udp.recv(&mut d) {
            vreng_parse(&mut buf, &d[..n], &mut played, &mut count);
            if played.end {
                break;
            }
        }
        let _ = tcp.write_all(b"teardown");
        played
    })
}

/// The values VREng plays for frame `i` (FAP 2.1: as sent).
fn as_played(v: &FapValues) -> Vec<(usize, f64)> {
    v.mask
        .iter()
        .filter(|&n| n >= 3)
        .map(|n| (n, f64::from(v.values[n - 1])))
        .collect()
}

#[test]
fn vreng_clients_get_one_datagram_per_frame_at_the_lower_rate_unicast() {
    let port = free_tcp_port();
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(&format!("vaps://127.0.0.1:{port}"), rx, s.clone())
        .unwrap();
    let slow = vreng(port, "25.00", false);
    let fast = vreng(port, "100.00", true);
    assert!(wait_for(Duration::from_secs(10), || handle
        .stats()
        .own
        .is_some_and(|o| o.value["playing"] == 2)));
    pace(&tx, 0..60, Duration::from_millis(20), &s);
    let status = handle.shutdown();
    for (played, what, step) in [
        (slow.join().unwrap(), "25 fps", 2),
        (fast.join().unwrap(), "100 fps", 1),
    ] {
        assert_eq!(played.headers, [("2.1".to_string(), 0)], "{what}");
        assert_eq!(played.ended, 0, "{what}: no frame taken as the end");
        assert!(
            played.end,
            "{what}: the stream ended with the empty datagram"
        );
        assert_eq!(
            played.frames.len(),
            60 / step,
            "{what}: {:?}",
            played.frames.iter().map(|f| f.0).collect::<Vec<_>>()
        );
        for (k, (number, faps)) in played.frames.iter().enumerate() {
            assert_eq!(*number, (k * step) as i64, "{what}");
            assert_eq!(
                faps,
                &as_played(&values(*number as u64)),
                "{what}: frame {number}"
            );
        }
    }
    let own = status.own.expect("vaps figures");
    assert_eq!(own.value["sessions"], 2, "{}", own.value);
    assert_eq!(own.value["datagrams"], 90, "{}", own.value);
    assert_eq!(own.value["skipped"], 30, "{}", own.value);
}

#[test]
fn an_unknown_command_ends_the_session_and_is_counted() {
    let port = free_tcp_port();
    let s = stream(25.0);
    let (tx, rx) = crossbeam_channel::bounded(8);
    let handle = fapstream::registry::sinks()
        .spawn(&format!("vaps://127.0.0.1:{port}"), rx, s)
        .unwrap();
    let mut c = TcpStream::connect(("127.0.0.1", port)).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    c.write_all(b"hello p=1").unwrap();
    let mut b = [0u8; 16];
    assert_eq!(c.read(&mut b).unwrap(), 0, "the server closed the session");
    drop(tx);
    let status = handle.shutdown();
    assert_eq!(status.own.clone().unwrap().value["refused"], 1);
    assert!(status.errors >= 1, "{status:?}");
}

#[test]
fn the_vaps_source_takes_a_vaps_servers_frames() {
    let port = free_tcp_port();
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(&format!("vaps://127.0.0.1:{port}"), rx, s.clone())
        .unwrap();
    let mut source = fapstream::registry::sources()
        .open(&format!("vaps://127.0.0.1:{port}?rate=50&file=live.fap"))
        .unwrap();
    assert!(wait_for(Duration::from_secs(10), || handle
        .stats()
        .own
        .is_some_and(|o| o.value["playing"] == 1)));
    let reader = thread::spawn(move || {
        let mut got: Vec<FapValues> = Vec::new();
        let mut out = FapValues::default();
        let end = std::time::Instant::now() + Duration::from_secs(20);
        while std::time::Instant::now() < end && source.feed.frame(0, &mut out) {
            if out.mask.iter().next().is_some() && got.last() != Some(&out) {
                got.push(out);
            }
            thread::sleep(Duration::from_micros(500));
        }
        (got, source.handle.stop())
    });
    pace(&tx, 0..40, Duration::from_millis(20), &s);
    handle.shutdown();
    let (got, status) = reader.join().unwrap();
    let sent: Vec<FapValues> = (0..40).map(values).collect();
    assert_eq!(got, sent, "{status:?}");
    assert_eq!(status.frames, 40, "{status:?}");
    assert_eq!(status.rejected.malformed, 0, "{status:?}");
}
