//! `vaps://`: a VREng stand-in written from VREng's sources (`humanoid.cpp`: the client's
//! setup/play writes and its UDP receiver; `bap.cpp`: the datagram parser, strtok on spaces,
//! a `2.1` header resets the masks and sets the frame count, then 68 mask tokens, the frame
//! number and one token per masked FAP, a frame numbered below the count ends the frames),
//! against fapstream's VAPS server on real sockets; and the `vaps` source against it.

use std::io::{Read, Write};
use std::net::{Ipv4Addr, TcpStream, UdpSocket};
use std::thread;
use std::time::Duration;

use fapstream::fap::FapValues;

use super::common::{
    assert_in_order, await_figures, free_tcp_port, pace, spawn_sink, stream, values, wait_for,
};

/// What VREng's parser makes of the datagrams it received.
#[derive(Debug, Default)]
pub(super) struct Played {
    /// Header datagrams (version, count).
    headers: Vec<(String, i64)>,
    /// Frames played: (frame number, FAP values of FAPs 1..=68 that were masked).
    pub(super) frames: Vec<(i64, Vec<(usize, f64)>)>,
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
pub(super) fn vreng(port: u16, rate: &str, together: bool) -> thread::JoinHandle<Played> {
    let udp = UdpSocket::bind("127.0.0.1:0").unwrap();
    vreng_on(udp, port, format!("r={rate} "), together)
}

/// [`vreng`] receiving on `udp`, its setup ending with `setup_tail` after `p=`.
fn vreng_on(
    udp: UdpSocket,
    port: u16,
    setup_tail: String,
    together: bool,
) -> thread::JoinHandle<Played> {
    thread::spawn(move || {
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
        let setup = format!("setup p={p} {setup_tail}");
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
    let (tx, handle) = spawn_sink(&format!("vaps://127.0.0.1:{port}"), &s);
    let slow = vreng(port, "25.00", false);
    let fast = vreng(port, "100.00", true);
    await_figures(&handle, "playing 2", |o| o["playing"] == 2);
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

/// The group the multicast test uses (administratively scoped, as a lab's would be).
const GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 25);

/// A socket bound to the group itself (so it receives only datagrams sent to the group,
/// never unicast ones) and joined to it on the loopback interface, or why not.
fn group_socket() -> Result<UdpSocket, String> {
    let udp = UdpSocket::bind((GROUP, 0)).map_err(|e| format!("binding {GROUP}: {e}"))?;
    udp.join_multicast_v4(&GROUP, &Ipv4Addr::LOCALHOST)
        .map_err(|e| format!("joining {GROUP} on 127.0.0.1: {e}"))?;
    Ok(udp)
}

/// A VREng client asking for multicast (`a=` and `t=`) gets every frame on the group, sent
/// with the local network's TTL; a unicast client next to it still gets them unicast; an
/// `a=` that is not a group is refused.
#[test]
fn multicast_only_when_the_setup_asks_with_a_local_ttl() {
    let udp = match group_socket() {
        Ok(u) => u,
        Err(why) => {
            println!("SKIPPED multicast_only_when_the_setup_asks_with_a_local_ttl: {why}");
            return;
        }
    };
    let port = free_tcp_port();
    let s = stream(25.0);
    let (tx, handle) = spawn_sink(&format!("vaps://127.0.0.1:{port}"), &s);
    let group = vreng_on(udp, port, format!("r=25.00 a={GROUP} t=32 "), false);
    let unicast = vreng(port, "25.00", false);
    await_figures(&handle, "playing 2", |o| o["playing"] == 2);
    let mut bad = TcpStream::connect(("127.0.0.1", port)).unwrap();
    bad.write_all(b"setup p=9 r=25.00 a=127.0.0.1 t=1 ")
        .unwrap();
    await_figures(&handle, "refused 1", |o| o["refused"] == 1);
    pace(&tx, 0..30, Duration::from_millis(40), &s);
    let status = handle.shutdown();
    for (played, what) in [
        (group.join().unwrap(), "multicast"),
        (unicast.join().unwrap(), "unicast"),
    ] {
        assert!(played.end, "{what}: the stream ended");
        let numbers: Vec<i64> = played.frames.iter().map(|f| f.0).collect();
        assert_eq!(numbers, (0..30).collect::<Vec<i64>>(), "{what}");
        for (number, faps) in &played.frames {
            assert_eq!(faps, &as_played(&values(*number as u64)), "{what}");
        }
    }
    let own = status.own.expect("vaps figures").value;
    assert_eq!(own["multicast"], 1, "{own}");
    assert_eq!(
        own["ttl"], 1,
        "the local network's TTL, not the client's t=32: {own}"
    );
    assert_eq!(own["sessions"], 3, "{own}");
}

/// `relay --from vaps://...?group=G`: the VAPS source asks for multicast and takes the
/// frames from the group.
#[test]
fn the_vaps_source_asks_for_multicast_with_group() {
    if let Err(why) = group_socket() {
        println!("SKIPPED the_vaps_source_asks_for_multicast_with_group: {why}");
        return;
    }
    let port = free_tcp_port();
    let s = stream(25.0);
    let (tx, handle) = spawn_sink(&format!("vaps://127.0.0.1:{port}"), &s);
    let source = fapstream::registry::sources()
        .open(&format!(
            "vaps://127.0.0.1:{port}?rate=25&group=239.255.42.26&delay_ms=40&late_ms=500"
        ))
        .unwrap();
    await_figures(&handle, "the source plays", |o| o["playing"] == 1);
    pace(&tx, 0..20, Duration::from_millis(40), &s);
    let own = handle.shutdown().own.expect("vaps figures").value;
    assert!(
        wait_for(Duration::from_secs(5), || source.handle.status().frames
            == 20),
        "{:?}",
        source.handle.status()
    );
    let status = source.handle.stop();
    assert_eq!(own["multicast"], 1, "{own}");
    assert_eq!(status.rejected.malformed, 0, "{status:?}");
    assert!(status.sender.is_some(), "{status:?}");
    assert!(
        fapstream::registry::sources()
            .open("vaps://127.0.0.1:9?group=10.0.0.1")
            .is_err_and(|e| e.to_string().contains("group"))
    );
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
    let (tx, handle) = spawn_sink(&format!("vaps://127.0.0.1:{port}"), &s);
    let mut source = fapstream::registry::sources()
        .open(&format!(
            "vaps://127.0.0.1:{port}?rate=50&file=live.fap&delay_ms=40"
        ))
        .unwrap();
    await_figures(&handle, "playing 1", |o| o["playing"] == 1);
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
    // Every frame in order, less those handed over before the poller took the one before
    // (a stall of this shared machine; counted as overwritten).
    assert_in_order(&got, &sent, "vaps source");
    assert_eq!(got.len() as u64 + status.overwritten, 40, "{status:?}");
    assert!(status.overwritten <= 4, "{status:?}");
    assert_eq!(status.frames, 40, "{status:?}");
    assert_eq!(status.rejected.malformed, 0, "{status:?}");
    // Every frame passed the jitter buffer, held back 40 ms.
    let j = status.jitter.expect("the jitter buffer's counts");
    assert_eq!(
        (j.delay_ms, j.queued, j.released),
        (40, 40, 40),
        "{status:?}"
    );
}
