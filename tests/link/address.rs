//! The address parser: good and bad addresses, and no panic on any input.

use fapstream::link::{FileFormat, LinkAddress, parse_address};
use fapstream::sink::{Address, SinkError};
use proptest::prelude::*;

#[test]
fn good_addresses() {
    match parse_address("udp://127.0.0.1:9000?head=3").unwrap() {
        LinkAddress::Udp { target, session } => {
            assert_eq!(target, "127.0.0.1:9000");
            assert_eq!(session.head_id, 3);
            assert_eq!(session.heartbeat_ms, 100);
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        parse_address("udp://[::1]:47268").unwrap(),
        LinkAddress::Udp { .. }
    ));
    match parse_address("serial:///dev/ttyACM0?baud=1000000&hb=0").unwrap() {
        LinkAddress::Serial {
            path,
            baud,
            session,
        } => {
            assert_eq!(path.to_str(), Some("/dev/ttyACM0"));
            assert_eq!(baud, 1_000_000);
            assert_eq!(session.heartbeat_ms, 0);
        }
        other => panic!("{other:?}"),
    }
    match parse_address("can://vcan0?fd=1&head=3").unwrap() {
        LinkAddress::Can {
            iface,
            can,
            session,
        } => {
            assert_eq!(iface, "vcan0");
            assert!(can.fd);
            assert_eq!(session.head_id, 3);
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        parse_address("file:///tmp/x.FAP?profile=xface").unwrap(),
        LinkAddress::File {
            format: FileFormat::Fap { .. },
            ..
        }
    ));
    assert!(matches!(
        parse_address("file://rec.fba?quant=2&intra=10").unwrap(),
        LinkAddress::File {
            format: FileFormat::Fba {
                quant: 2,
                intra: 10
            },
            ..
        }
    ));
    match parse_address("loopback").unwrap() {
        LinkAddress::Loopback { name, .. } => assert_eq!(name, "default"),
        other => panic!("{other:?}"),
    }
    match parse_address("loopback://sim1?key=500").unwrap() {
        LinkAddress::Loopback { name, session } => {
            assert_eq!(name, "sim1");
            assert_eq!(session.key_interval_ms, 500);
        }
        other => panic!("{other:?}"),
    }
}

/// Each bad address fails with a message naming what is wrong.
#[test]
fn bad_addresses_say_why() {
    let cases = [
        ("", "empty"),
        ("udp://h:p?head=3", "port"),
        ("udp://127.0.0.1:0", "port"),
        ("udp://:9000", "host"),
        ("udp://127.0.0.1", "HOST:PORT"),
        ("udp://h:9000?head=256", "`head`"),
        ("udp://h:9000?head=3&color=red", "unknown parameter `color`"),
        ("udp://h:9000?hb=5", "`hb`"),
        ("udp://h:9000?key=50", "`key`"),
        ("serial://", "serial://PATH"),
        ("serial:///dev/ttyS0?baud=fast", "`baud`"),
        ("serial:///dev/ttyS0?baud=0", "`baud`"),
        ("serial:///dev/ttyS0?fd=1", "unknown parameter `fd`"),
        ("can://", "interface"),
        ("can://a/b", "interface"),
        ("can://averyveryverylongname0", "interface"),
        ("can://can0?fd=2", "`fd`"),
        ("file:///tmp/x.txt", ".fap or .fba"),
        ("file:///tmp/x.fap?profile=nope", "`profile`"),
        ("file:///tmp/x.fap?quant=2", "unknown parameter `quant`"),
        ("file:///tmp/x.fba?quant=40", "`quant`"),
        ("loopback?baud=9600", "unknown parameter `baud`"),
        ("tcp://h:1", "unknown link scheme"),
        ("udp://h:1?head", "no `=value`"),
        ("udp://h:1?head=1&head=2", "twice"),
    ];
    for (text, needle) in cases {
        let err = parse_address(text).expect_err(text).to_string();
        assert!(err.contains(needle), "{text:?}: {err:?} lacks {needle:?}");
    }
}

#[test]
fn registry_names_unknown_schemes() {
    let r = fapstream::registry::sinks();
    // The full list is pinned by the registry's own test; the link layer's five come first.
    assert!(
        r.schemes()
            .starts_with(&["udp", "serial", "can", "file", "loopback"]),
        "{:?}",
        r.schemes()
    );
    // Not `zenoh`: with the `zenoh` feature that scheme is known.
    match r.create("mqtt://a/b") {
        Err(SinkError::UnknownScheme { scheme, known, .. }) => {
            assert_eq!(scheme, "mqtt");
            assert!(known.contains("udp") && known.contains("loopback"));
        }
        other => panic!("{:?}", other.map(|s| s.address().to_string())),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn never_panics_on_any_string(s in "\\PC{0,60}") {
        let _ = Address::parse(&s);
        let _ = parse_address(&s);
    }

    #[test]
    fn never_panics_on_address_like_strings(
        scheme in "(udp|serial|can|file|loopback|x)",
        target in "[a-z0-9:/.\\[\\]_-]{0,20}",
        query in "([a-z]{0,5}=?[a-z0-9]{0,6}&?){0,4}",
    ) {
        let text = format!("{scheme}://{target}?{query}");
        if let Ok(a) = parse_address(&text) {
            // A parsed address is consistent with its own text.
            let again = parse_address(&text).unwrap();
            prop_assert_eq!(a, again);
        }
    }
}
