//! The device end of the host's links (`fapstream::link::listen`): the one address parser
//! for `sim --listen`, and the UDP end on a real socket, probed as an attacker would (garbage
//! and a corrupted datagram before and after a good one), with the sender of each message.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::Duration;

use fapstream::link::Incoming;
use fapstream::link::listen::{DeviceEnd, ListenAddress, Peer};
use fapstream_protocol::message::CommandKind;
use fapstream_protocol::samples;

#[test]
fn listen_addresses_parse_through_the_link_address_parser() {
    assert_eq!(
        ListenAddress::parse("udp://127.0.0.1:9000").unwrap(),
        ListenAddress::Udp("127.0.0.1:9000".into())
    );
    assert_eq!(
        ListenAddress::parse("serial:///dev/pts/3?baud=57600").unwrap(),
        ListenAddress::Serial {
            path: PathBuf::from("/dev/pts/3"),
            baud: 57_600
        }
    );
    assert!(matches!(
        ListenAddress::parse("serial:///dev/pts/3").unwrap(),
        ListenAddress::Serial { baud: 115_200, .. }
    ));
    assert_eq!(
        ListenAddress::parse("can://vcan0").unwrap(),
        ListenAddress::Can("vcan0".into())
    );
    for (bad, names) in [
        ("udp://127.0.0.1:9000?head=3", "head"),
        ("can://vcan0?fd=1", "fd"),
        ("file:///tmp/x.fap", "file"),
        ("loopback", "loopback"),
        ("serial:///dev/pts/3?baud=0", ""),
        ("serial://", ""),
        ("udp://", ""),
        ("", ""),
        ("\u{0}://\u{7f}?=&=", ""),
    ] {
        let e = ListenAddress::parse(bad).expect_err(bad).to_string();
        assert!(!e.is_empty() && e.contains(names), "{bad:?}: {e}");
    }
}

#[test]
fn peers_fold_into_distinct_sources() {
    let a = Peer::Udp("127.0.0.1:9000".parse().unwrap());
    let b = Peer::Udp("127.0.0.1:9001".parse().unwrap());
    assert_ne!(a.source_id(), b.source_id());
    assert_eq!(a.source_id(), a.source_id());
    assert_ne!(Peer::Can(1).source_id(), Peer::Can(2).source_id());
    assert_ne!(Peer::Serial.source_id(), Peer::Can(1).source_id());
}

#[test]
fn the_udp_end_counts_garbage_keeps_the_sender_and_answers_it() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let port = crate::cli_support::free_udp_port();
    let address = ListenAddress::parse(&format!("udp://127.0.0.1:{port}")).unwrap();
    let mut end = rt.block_on(DeviceEnd::open(&address)).unwrap();
    let at = end.udp_local_addr().expect("a bound UDP end");
    assert_eq!(at.port(), port);
    let host = UdpSocket::bind("127.0.0.1:0").unwrap();
    host.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let hello = samples::command(CommandKind::EmergencyStop, 1);
    let mut good = vec![0u8; 512];
    let n = hello.encode(&mut good).unwrap();
    good.truncate(n);
    let mut corrupted = good.clone();
    corrupted[n / 2] ^= 0x40;
    // Nobody heard yet: an answer has nowhere to go.
    assert!(matches!(
        rt.block_on(end.send(&good)).unwrap(),
        fapstream::link::Sent::Dropped(fapstream::link::DropReason::NoPeer)
    ));
    for d in [&b"\x00\xff garbage"[..], &corrupted, &good] {
        host.send_to(d, at).unwrap();
    }
    let recv = |end: &mut DeviceEnd| {
        rt.block_on(async { tokio::time::timeout(Duration::from_secs(5), end.recv()).await })
            .expect("a datagram within 5 s")
            .unwrap()
    };
    let me = host.local_addr().unwrap();
    for _ in 0..2 {
        let (incoming, peer) = recv(&mut end);
        assert!(matches!(incoming, Incoming::Rejected(_)), "{incoming:?}");
        assert_eq!(peer, Some(Peer::Udp(me)));
        assert_eq!(
            end.udp_peer(),
            None,
            "garbage never moves the reply address"
        );
    }
    let (incoming, peer) = recv(&mut end);
    match incoming {
        Incoming::Received(m, raw) => {
            assert_eq!(m, hello);
            assert_eq!(raw.as_bytes(), &good[..]);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(peer, Some(Peer::Udp(me)));
    assert_eq!(end.udp_peer(), Some(me));
    // The answer goes to the sender, byte for byte.
    rt.block_on(end.send(&good)).unwrap();
    let mut buf = [0u8; 512];
    let (len, from) = host.recv_from(&mut buf).unwrap();
    assert_eq!((&buf[..len], from), (&good[..], at));
    // Bytes that are not a message are refused before they reach the wire.
    assert!(rt.block_on(end.send(b"not a message")).is_err());
}
