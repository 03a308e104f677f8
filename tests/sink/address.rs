//! `sink::Address`: percent-encoding and `user:password@`, parsed once; tricky inputs; and
//! a property: nothing panics, whatever the text.

use fapstream::sink::{Address, AddressError};
use proptest::prelude::*;

#[test]
fn percent_escapes_are_decoded_in_the_target_keys_and_values() {
    let a = Address::parse("file:///tmp/my%20take.fap?profile=x%66ace").unwrap();
    assert_eq!(a.target(), "/tmp/my take.fap");
    assert_eq!(a.raw_param("profile"), Some("xface"));
    let b = Address::parse("zenoh://router:7447?key=a%26b%3Dc&sp%61ce=1%3F").unwrap();
    assert_eq!(
        b.raw_param("key"),
        Some("a&b=c"),
        "an encoded & and = stay in the value"
    );
    assert_eq!(b.raw_param("space"), Some("1?"));
    // A value may hold a literal `=` (the simulated link's spec does).
    let c = Address::parse("loopback?link=loss=0.1,latency=5ms").unwrap();
    assert_eq!(c.raw_param("link"), Some("loss=0.1,latency=5ms"));
    // UTF-8 escapes.
    let d = Address::parse("file://caf%C3%A9.fap").unwrap();
    assert_eq!(d.target(), "café.fap");
}

#[test]
fn user_and_password_are_taken_off_the_target_and_hidden() {
    let a = Address::parse("stomp://alice:s%3Acr%40t@broker:61613/queue/faps?ack=1").unwrap();
    assert_eq!(a.user(), Some("alice"));
    assert_eq!(a.password(), Some("s:cr@t"));
    assert_eq!(a.target(), "broker:61613/queue/faps");
    assert_eq!(a.raw_param("ack"), Some("1"));
    let shown = a.to_string();
    assert_eq!(shown, "stomp://alice:***@broker:61613/queue/faps?ack=1");
    assert!(!format!("{a:?}").contains("s%3Acr"), "{a:?}");
    let err = a.bad_value("ack", "1", "test").to_string();
    assert!(
        !err.contains("s%3Acr") && err.contains("alice:***@"),
        "{err}"
    );
    // A user without a password; an `@` in the last part of the authority wins.
    let b = Address::parse("mqtt://bob@host:1883").unwrap();
    assert_eq!(
        (b.user(), b.password(), b.target()),
        (Some("bob"), None, "host:1883")
    );
    let c = Address::parse("mqtt://a@b:pw@host:1").unwrap();
    assert_eq!(
        (c.user(), c.password(), c.target()),
        (Some("a@b"), Some("pw"), "host:1")
    );
}

#[test]
fn an_at_sign_after_the_first_slash_is_part_of_the_path() {
    let a = Address::parse("file://takes/me@home.fap").unwrap();
    assert_eq!((a.user(), a.target()), (None, "takes/me@home.fap"));
    let b = Address::parse("serial:///dev/serial/by-id/usb@1").unwrap();
    assert_eq!((b.user(), b.target()), (None, "/dev/serial/by-id/usb@1"));
    let c = Address::parse("file://me%40home.fap").unwrap();
    assert_eq!((c.user(), c.target()), (None, "me@home.fap"));
}

#[test]
fn link_schemes_refuse_credentials_with_a_clear_error() {
    let r = fapstream::registry::sinks();
    for address in [
        "udp://user:pw@127.0.0.1:9000",
        "file://me@home.fap",
        "can://x@vcan0",
        "loopback://u@bench",
    ] {
        let err = r.create(address).map(|_| ()).unwrap_err().to_string();
        assert!(err.contains("user:password@"), "{address}: {err}");
        assert!(
            !err.contains(":pw@"),
            "{address}: the password shows in {err}"
        );
    }
}

#[test]
fn bad_escapes_and_empty_users_are_errors_that_say_so() {
    for (bad, says) in [
        ("udp://h:1?x=%zz", "two hex digits"),
        ("udp://h:1?x=%4", "two hex digits"),
        ("udp://h:1?x=%", "two hex digits"),
        ("file://a%ff.fap", "UTF-8"),
        ("udp://:pw@h:1", "empty user"),
        ("udp://h:1?%zz=1", "parameter name"),
        ("udp://u:%zz@h:1", "password"),
    ] {
        match Address::parse(bad) {
            Err(e @ AddressError::Malformed { .. }) => {
                assert!(e.to_string().contains(says), "{bad}: {e}")
            }
            other => panic!("{bad}: {other:?}"),
        }
    }
    // Decoded keys are compared: the same key twice, once encoded, is caught.
    assert!(Address::parse("udp://h:1?hb=1&h%62=2").is_err());
}

/// Percent-encodes every byte outside a small safe set.
fn encode(text: &str) -> String {
    text.bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn parsing_never_panics(text in "[a-z%@:/?&=#0-9A-F .]{0,40}|\\PC{0,40}") {
        if let Ok(a) = Address::parse(&text) {
            let _ = (a.to_string(), format!("{a:?}"), a.user(), a.target());
            let _ = fapstream::registry::sinks().create(&text).map(|_| ());
        }
    }

    #[test]
    fn encoded_values_come_back_as_they_were(
        user in "\\PC{1,12}",
        password in "\\PC{0,12}",
        target in "[a-z0-9.]{1,12}(/\\PC{0,12})?",
        value in "\\PC{0,20}",
    ) {
        let text = format!(
            "x://{}:{}@{}?k={}",
            encode(&user), encode(&password), encode_path(&target), encode(&value)
        );
        let a = Address::parse(&text).unwrap();
        prop_assert_eq!(a.user(), Some(user.as_str()));
        prop_assert_eq!(a.password(), Some(password.as_str()));
        prop_assert_eq!(a.target(), target.as_str());
        prop_assert_eq!(a.raw_param("k"), Some(value.as_str()));
        if !password.is_empty() {
            let hidden = format!(":{}@", encode(&password));
            prop_assert!(!a.to_string().contains(&hidden));
        }
    }
}

/// Encodes a target, keeping its `/` separators.
fn encode_path(target: &str) -> String {
    target.split('/').map(encode).collect::<Vec<_>>().join("/")
}
