//! One `fapstream stream` (the real binary) feeding the Xface, VREng, Greta and FBA stand-ins
//! at once (several `--to`), and a `file://` recording of what it sent: each player's bytes
//! decode to the recorded frames. Greta is reached through a real ActiveMQ broker (started
//! by the test as `tests/players_b` does); without Java or the broker the Greta part says
//! SKIPPED with the reason and the other three players still run.

use std::io::{Read, Write};
use std::net::{TcpStream, UdpSocket};
use std::thread;
use std::time::Duration;

use fapstream::fap::FAPS;
use fapstream::fap::fba::decode_fba;

use super::common::{free_tcp_port, low};
use super::xface::{Faults, stand_in};
use crate::broker::broker_or_skip;
use crate::cli_support::{smile_run_at, stderr};
use crate::greta_peer::{Peer, greta_reads};

/// Connects to 127.0.0.1:`port`, retrying while the stream fits its model.
fn connect(port: u16) -> TcpStream {
    for _ in 0..3000 {
        if let Ok(c) = TcpStream::connect(("127.0.0.1", port)) {
            return c;
        }
        thread::sleep(Duration::from_millis(20));
    }
    panic!("nothing listens on {port}");
}

/// A VREng humanoid at 25 fps: the frame lines it received (mask and value tokens).
fn vreng(port: u16) -> thread::JoinHandle<Vec<Vec<i32>>> {
    thread::spawn(move || {
        let udp = UdpSocket::bind("127.0.0.1:0").unwrap();
        udp.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        let mut tcp = connect(port);
        let p = udp.local_addr().unwrap().port();
        tcp.write_all(format!("setup p={p} r=25.00 ").as_bytes())
            .unwrap();
        thread::sleep(Duration::from_millis(30));
        tcp.write_all(b"play f=live.fap").unwrap();
        let mut frames = Vec::new();
        let mut d = [0u8; 8192];
        while let Ok(n) = udp.recv(&mut d) {
            if n == 0 {
                break;
            }
            let text = String::from_utf8_lossy(&d[..n]).into_owned();
            let tok: Vec<&str> = text.split(' ').filter(|t| !t.is_empty()).collect();
            if tok[0] == "2.1" {
                continue;
            }
            let mut v = vec![0; 66];
            let mut values = tok[69..].iter();
            for (i, m) in tok[..68].iter().enumerate() {
                if *m == "1" {
                    let x: i32 = values.next().unwrap().parse().unwrap();
                    if i >= 2 {
                        v[i - 2] = x;
                    }
                }
            }
            frames.push(v);
        }
        frames
    })
}

/// An FBA player: everything it read until the stream closed.
fn fba_player(port: u16) -> thread::JoinHandle<Vec<u8>> {
    thread::spawn(move || {
        let mut bytes = Vec::new();
        connect(port).read_to_end(&mut bytes).unwrap();
        bytes
    })
}

/// What a Greta `FAPReceiver` on `greta.FAP` read (as FAPs 3..=68, 0 where masked off)
/// once the stream is over: every message's frames, in order.
fn greta_frames(mut greta: Peer) -> Vec<Vec<i32>> {
    let mut frames = Vec::new();
    while let Some(m) = greta.next(Duration::from_secs(3)) {
        assert_eq!(m.command, "MESSAGE", "{m:?}");
        for f in greta_reads(&m.body) {
            let mut v = vec![0; 66];
            for (&n, &x) in &f.values {
                assert!((3..=68).contains(&n), "Greta got FAP {n}: {f:?}");
                v[n - 3] = x;
            }
            frames.push(v);
        }
    }
    frames
}

/// `got` appears in `want` in order, and covers at least `share` of it.
fn in_order(
    got: &[Vec<i32>],
    want: &[Vec<i32>],
    share: f64,
    what: &str,
    close: impl Fn(&[i32], &[i32]) -> bool,
) {
    assert!(
        got.len() as f64 >= share * want.len() as f64,
        "{what}: {} of {} frames",
        got.len(),
        want.len()
    );
    let mut at = 0;
    for (k, g) in got.iter().enumerate() {
        let Some(j) = want[at..].iter().position(|w| close(g, w)) else {
            panic!("{what}: frame {k} {g:?} is not among the frames sent (from {at})");
        };
        at += j + 1;
    }
}

#[test]
fn one_stream_feeds_xface_vreng_greta_and_an_fba_player_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let sent_file = dir.path().join("sent.fap");
    let (xface, seen) = stand_in(Faults::default());
    let vaps_port = free_tcp_port();
    let fba_port = free_tcp_port();
    let vreng = vreng(vaps_port);
    let player = fba_player(fba_port);
    let vaps = format!("vaps://127.0.0.1:{vaps_port}");
    let fba = format!("fba+tcp://127.0.0.1:{fba_port}");
    let file = format!("file://{}", sent_file.display());
    let mut to = vec![xface.as_str()];
    // Greta subscribes before the stream starts (a topic keeps nothing for late subscribers).
    let greta = broker_or_skip(
        "the Greta part of one_stream_feeds_xface_vreng_greta_and_an_fba_player_at_once",
    )
    .map(|b| {
        let mut peer = Peer::connect(&b.stomp);
        peer.subscribe("greta.FAP");
        (peer, format!("greta+stomp://{}", b.stomp))
    });
    let (greta, greta_to) = greta.unzip();
    if let Some(greta_to) = &greta_to {
        to.push(greta_to);
    }
    to.extend([vaps.as_str(), &fba, &file]);
    let out = smile_run_at(&to, "25", "3s");
    assert!(out.status.success(), "stream: {}", stderr(&out));
    let sent: Vec<Vec<i32>> = fapstream::fap::text::read_fap_file(&sent_file)
        .unwrap()
        .file
        .held()
        .iter()
        .map(low)
        .collect();
    assert!(sent.len() >= 70, "{} frames recorded", sent.len());
    let exact = |a: &[i32], b: &[i32]| a == b;

    let xf: Vec<Vec<i32>> = seen
        .lock()
        .unwrap()
        .frames
        .iter()
        .map(|f| {
            let mut v = vec![0; 66];
            for &(n, x) in &f.faps {
                v[n - 3] = x as i32;
            }
            v
        })
        .collect();
    in_order(&xf, &sent, 0.9, "xface", exact);
    in_order(&vreng.join().unwrap(), &sent, 0.9, "vreng", exact);
    // At 25 fps every stream frame is one Greta frame (40 ms), sent as it is.
    if let Some(peer) = greta {
        in_order(&greta_frames(peer), &sent, 0.9, "greta", exact);
    }

    let bytes = player.join().unwrap();
    let d = decode_fba(&bytes).expect("an FBA stream");
    assert!(d.complete, "{:?}", d.error);
    assert_eq!(d.fps, 25.0);
    let fb: Vec<Vec<i32>> = d.frames.iter().map(|f| low(&f.values)).collect();
    // The codec quantises each FAP to its step (fap_quant 1): within half a step.
    let within = |a: &[i32], b: &[i32]| {
        a.iter()
            .zip(b)
            .enumerate()
            .all(|(i, (x, y))| (x - y).abs() <= i32::from(FAPS[i + 2].quant_step) / 2)
    };
    in_order(&fb, &sent, 0.9, "fba", within);
}
