//! The device end of the host's links (`fapstream::link::listen`): the one address parser
//! for `sim --listen`, and the UDP end on a real socket, probed as an attacker would (garbage
//! and a corrupted datagram before and after a good one), with the sender of each message,
//! which maps exactly onto the device core's `Source`.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::Duration;

use fapstream::link::Incoming;
use fapstream::link::listen::{DeviceEnd, ListenAddress, Peer};
use fapstream_protocol::device::Source;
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
fn peers_map_onto_exact_sources_and_back() {
    let a = Peer::Udp("127.0.0.1:9000".parse().unwrap());
    let b = Peer::Udp("127.0.0.1:9001".parse().unwrap());
    assert_eq!(a.source(), Source::udp_v4([127, 0, 0, 1], 9000));
    assert_ne!(a.source(), b.source());
    let v6 = Peer::Udp("[2001:db8::7]:9000".parse().unwrap());
    let mut ip = [0u8; 16];
    ip[..4].copy_from_slice(&[0x20, 0x01, 0x0d, 0xb8]);
    ip[15] = 7;
    assert_eq!(v6.source(), Source::Udp { ip, port: 9000 });
    assert_eq!(Peer::Can(5).source(), Source::CanNode(5));
    assert_eq!(Peer::Serial.source(), Source::PointToPoint);
    for p in [a, b, v6, Peer::Can(5), Peer::Serial] {
        assert_eq!(Peer::from_source(p.source()), Some(p), "{p:?}");
    }
    assert_eq!(Peer::from_source(Source::Address(3)), None);
}

#[test]
fn the_udp_end_keeps_rejected_bytes_moves_no_peer_and_answers_where_told() {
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
    // No address: an answer has nowhere to go.
    assert!(matches!(
        rt.block_on(end.send_to(&good, None)).unwrap(),
        fapstream::link::Sent::Dropped(fapstream::link::DropReason::NoPeer)
    ));
    let garbage = &b"\x00\xff garbage"[..];
    for d in [garbage, &corrupted, &good] {
        host.send_to(d, at).unwrap();
    }
    let recv = |end: &mut DeviceEnd| {
        rt.block_on(async { tokio::time::timeout(Duration::from_secs(5), end.recv()).await })
            .expect("a datagram within 5 s")
            .unwrap()
    };
    let me = host.local_addr().unwrap();
    for sent in [garbage, &corrupted[..]] {
        let got = recv(&mut end);
        assert!(matches!(got.incoming, Incoming::Rejected(_)), "{got:?}");
        assert_eq!(got.peer, Some(Peer::Udp(me)));
        // Kept for the head's own receiver to count.
        assert_eq!(got.rejected_bytes.as_deref(), Some(sent));
    }
    let got = recv(&mut end);
    match got.incoming {
        Incoming::Received(m, raw) => {
            assert_eq!(m, hello);
            assert_eq!(raw.as_bytes(), &good[..]);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(got.peer, Some(Peer::Udp(me)));
    assert_eq!(got.rejected_bytes, None);
    // Receiving moved no reply address: without one, still nowhere to go.
    assert!(matches!(
        rt.block_on(end.send_to(&good, None)).unwrap(),
        fapstream::link::Sent::Dropped(fapstream::link::DropReason::NoPeer)
    ));
    // The answer goes where it is told, byte for byte.
    rt.block_on(end.send_to(&good, Some(Peer::Udp(me))))
        .unwrap();
    let mut buf = [0u8; 512];
    let (len, from) = host.recv_from(&mut buf).unwrap();
    assert_eq!((&buf[..len], from), (&good[..], at));
    // Bytes that are not a message are refused before they reach the wire.
    assert!(
        rt.block_on(end.send_to(b"not a message", Some(Peer::Udp(me))))
            .is_err()
    );
}
