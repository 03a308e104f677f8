//! Host signing (`PROTOCOL.md` §10): key files and their errors, the `keyfile=` / `key_id=`
//! address parameters, every message a keyed session sends is signed and verifies with the
//! protocol crate's `Verifier` (repeats re-signed, not replayed), replies are verified
//! (unsigned, replayed, forged and unknown-key replies rejected), and a signed message of the
//! largest size crosses CAN segmentation.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use fapstream::link::keyfile::{self, KeyFileError, LinkKey};
use fapstream::link::session::{HOST_SIGNED_TYPES, ReplyRejected, Session};
use fapstream::link::{SessionParams, parse_address};
use fapstream::sink::{HeadCommand, OutFrame, StreamInfo};
use fapstream_protocol::can::{CanKind, Reassembler, Segmenter};
use fapstream_protocol::device::SIGNED_TYPES;
use fapstream_protocol::message::{Body, Header, Heartbeat, MAX_SIGNED_MESSAGE_LEN, Message};
use fapstream_protocol::signing::{AuthError, Signer, SigningKey, Verifier, split};

const KEY_A: [u8; 32] = {
    let mut k = [0u8; 32];
    let mut i = 0;
    while i < 32 {
        k[i] = i as u8;
        i += 1;
    }
    k
};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Writes `text` to `dir/name` with permission bits `mode`.
fn write_file(dir: &Path, name: &str, text: &str, mode: u32) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = dir.join(name);
    let mut f = std::fs::File::create(&path).unwrap();
    f.write_all(text.as_bytes()).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
    path
}

fn good_text() -> String {
    format!(
        "# lab head\nkey_id = 3\nkey = {}\ndevice = 5a17000000000001\n",
        hex(&KEY_A)
    )
}

fn err_text(r: Result<LinkKey, KeyFileError>) -> String {
    r.map(|k| format!("unexpected key {k:?}"))
        .unwrap_or_else(|e| fapstream::error_text::chain(&e))
}

#[test]
fn a_key_file_loads_with_its_id_and_device() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_file(dir.path(), "lab.key", &good_text(), 0o600);
    let key = keyfile::load(&path, None).unwrap();
    assert_eq!(key.key_id, 3);
    assert_eq!(key.secret, KEY_A);
    assert_eq!(key.device, Some(0x5a17_0000_0000_0001));
    // key_id= overrides the file's id; Debug never shows the key.
    assert_eq!(keyfile::load(&path, Some(9)).unwrap().key_id, 9);
    let shown = format!("{key:?}");
    assert!(!shown.contains(&hex(&KEY_A)[..16]), "{shown}");
}

#[test]
fn key_file_errors_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, String, &str); 7] = [
        (
            "badhex.key",
            format!("key_id = 1\nkey = {}zz\n", &hex(&KEY_A)[..62]),
            "line 2: key: `z` is not a hex digit",
        ),
        (
            "short.key",
            format!("key_id = 1\n\nkey = {}\n", &hex(&KEY_A)[..62]),
            "line 3: key: expected 64 hex digits (32 bytes), found 62",
        ),
        (
            "long.key",
            format!("key_id = 1\nkey = {}00\n", hex(&KEY_A)),
            "line 2: key: expected 64 hex digits (32 bytes), found 66",
        ),
        (
            "noid.key",
            format!("key = {}\n", hex(&KEY_A)),
            "no `key_id = N` line",
        ),
        (
            "bigid.key",
            format!("key_id = 256\nkey = {}\n", hex(&KEY_A)),
            "line 1: key_id: `256` is not 0..=255",
        ),
        (
            "nokey.key",
            "key_id = 1\n".to_string(),
            "no `key = <64 hex digits>` line",
        ),
        (
            "junk.key",
            format!("key_id = 1\nkey = {}\nhello\n", hex(&KEY_A)),
            "line 3: expected `name = value`, found `hello`",
        ),
    ];
    for (name, text, want) in cases {
        let path = write_file(dir.path(), name, &text, 0o600);
        let e = err_text(keyfile::load(&path, None));
        assert!(e.contains(want), "{name}: {e}");
        assert!(e.contains(&path.display().to_string()), "{name}: {e}");
    }
}

#[test]
fn a_key_file_readable_by_others_or_missing_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for mode in [0o644, 0o640, 0o604, 0o660] {
        let path = write_file(dir.path(), "open.key", &good_text(), mode);
        let e = err_text(keyfile::load(&path, None));
        assert!(
            e.contains("too open") && e.contains(&format!("{mode:04o}")) && e.contains("chmod 600"),
            "{mode:o}: {e}"
        );
    }
    let missing = dir.path().join("absent.key");
    let e = err_text(keyfile::load(&missing, None));
    assert!(
        e.contains(&missing.display().to_string()) && e.contains("No such file"),
        "{e}"
    );
}

#[test]
fn generate_writes_a_private_file_that_loads_back() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("new.key");
    let made = keyfile::generate(&path, 7, Some(42)).unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    assert_eq!(keyfile::load(&path, None).unwrap(), made);
    // Two keys are not the same (a real random source), and an existing file is kept.
    let other = keyfile::generate(&dir.path().join("other.key"), 7, None).unwrap();
    assert_ne!(made.secret, other.secret);
    assert!(keyfile::generate(&path, 1, None).is_err());
    assert_eq!(keyfile::load(&path, None).unwrap(), made);
}

#[test]
fn the_address_takes_keyfile_and_key_id() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_file(dir.path(), "lab.key", &good_text(), 0o600);
    let p = path.display();
    for (address, id) in [
        (format!("udp://127.0.0.1:9000?keyfile={p}"), 3),
        (format!("loopback://x?keyfile={p}&key_id=11"), 11),
        (format!("can://vcan0?keyfile={p}&fd=1"), 3),
        (format!("serial:///dev/ttyUSB0?keyfile={p}&key_id=0"), 0),
    ] {
        let a = parse_address(&address).unwrap();
        let key = a.session().unwrap().signing.unwrap();
        assert_eq!((key.key_id, key.secret), (id, KEY_A), "{address}");
    }
    assert_eq!(
        parse_address("udp://127.0.0.1:9000")
            .unwrap()
            .session()
            .unwrap()
            .signing,
        None
    );

    let loose = write_file(dir.path(), "loose.key", &good_text(), 0o644);
    for (address, names) in [
        (
            format!("udp://h:1?keyfile={}", loose.display()),
            vec!["keyfile", "too open"],
        ),
        ("udp://h:1?key_id=3".to_string(), vec!["key_id", "keyfile"]),
        (format!("udp://h:1?keyfile={p}&key_id=300"), vec!["key_id"]),
        ("udp://h:1?keyfile=".to_string(), vec!["keyfile"]),
        (
            format!("udp://h:1?keyfile={}/absent.key", dir.path().display()),
            vec!["keyfile", "absent.key"],
        ),
    ] {
        let e = parse_address(&address).unwrap_err().to_string();
        for n in names {
            assert!(e.contains(n), "{address}: {e}");
        }
    }
}

fn keyed_params(id: u8, secret: [u8; 32]) -> SessionParams {
    SessionParams {
        head_id: 4,
        signing: Some(LinkKey {
            key_id: id,
            secret,
            device: None,
        }),
        ..SessionParams::default()
    }
}

fn stream() -> StreamInfo {
    StreamInfo {
        rate_hz: 50.0,
        name: "signing".to_string(),
        origin: Instant::now(),
    }
}

/// What a device holding `KEY_A` under id 3 accepts.
fn device_verifier() -> Verifier<2> {
    let mut v = Verifier::new(SIGNED_TYPES);
    v.add_key(SigningKey::new(3, &KEY_A), 0).unwrap();
    v
}

#[test]
fn every_message_a_keyed_session_sends_is_signed_and_verifies() {
    let mut s = Session::new(keyed_params(3, KEY_A), &stream(), 0);
    assert!(s.signs());
    let mut device = device_verifier();
    let now = Instant::now();
    let frame = OutFrame::new(fapstream_protocol::samples::smile(1.0), 0, 0);
    let mut sent = vec![
        s.connected(now).unwrap(),
        s.frame(&frame, now).unwrap().unwrap(),
        s.heartbeat(now, false).unwrap(),
        s.command(HeadCommand::EmergencyStop, now).unwrap().unwrap(),
    ];
    // A repeat of the command has the same header but a new signature: the same bytes
    // again would be a replay.
    let retry = s
        .command_retry(now + Duration::from_millis(100))
        .unwrap()
        .unwrap();
    assert_eq!(retry.seq(), sent[3].seq());
    assert_ne!(retry.as_bytes(), sent[3].as_bytes());
    sent.push(retry);
    sent.push(s.neutral_frame(now).unwrap().unwrap());
    let mut last = 0;
    for m in &sent {
        assert!(m.is_signed(), "{m:?}");
        let v = device
            .verify(m.as_bytes())
            .unwrap_or_else(|e| panic!("{m:?}: {e}"));
        let sig = v.signature.unwrap();
        assert_eq!(sig.key_id, 3);
        assert!(sig.timestamp > last, "strictly increasing (S4)");
        last = sig.timestamp;
    }
    assert_eq!(s.last_signature_timestamp(), last);
    // Timestamps come from the wall clock (10 µs units since 2015): a restarted host
    // continues above what the device accepted (P4).
    // (`last + 1` may run a few units ahead when messages are signed within 10 µs.)
    let wall = fapstream::link::session::signing_clock();
    let n = sent.len() as u64;
    assert!(
        last <= wall + n && wall + n - last < 100_000,
        "{last} vs clock {wall}"
    );
    // Replaying the first message is rejected.
    assert_eq!(device.verify(sent[0].as_bytes()), Err(AuthError::Replayed));
    // A device under another key, or none, rejects these.
    let mut other = Verifier::<2>::new(SIGNED_TYPES);
    other.add_key(SigningKey::new(3, &[9; 32]), 0).unwrap();
    assert_eq!(other.verify(sent[1].as_bytes()), Err(AuthError::BadTag));
}

#[test]
fn an_unkeyed_session_sends_unsigned_messages() {
    let mut s = Session::new(SessionParams::default(), &stream(), 0);
    assert!(!s.signs());
    let hello = s.connected(Instant::now()).unwrap();
    assert!(!hello.is_signed());
    assert_eq!(split(hello.as_bytes()).unwrap().1, None);
}

/// A device message of `body`, signed by `signer` when given.
fn device_message(body: Body, seq: u16, signer: Option<(&mut Signer, u64)>) -> Vec<u8> {
    let m = Message::new(
        Header {
            head_id: 4,
            seq,
            timestamp_us: 1000,
            from_device: true,
        },
        body,
    );
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf).unwrap();
    let n = match signer {
        Some((s, now)) => s.sign_in_place(&mut buf, n, now).unwrap(),
        None => n,
    };
    buf[..n].to_vec()
}

#[test]
fn replies_are_verified_before_they_are_acted_on() {
    let mut s = Session::new(keyed_params(3, KEY_A), &stream(), 0);
    let mut dev = Signer::new(SigningKey::new(3, &KEY_A), 0);
    let good = device_message(super::common::telemetry(0), 0, Some((&mut dev, 5)));
    assert_eq!(s.verify(Some(&good)), Ok(()));
    // The same bytes again: a replay.
    assert_eq!(
        s.verify(Some(&good)),
        Err(ReplyRejected::Auth(AuthError::Replayed))
    );
    // Unsigned Telemetry is refused; an unsigned Heartbeat is accepted (as the device
    // accepts the host's, PROTOCOL.md §10.3).
    let unsigned = device_message(super::common::telemetry(0), 1, None);
    assert_eq!(
        s.verify(Some(&unsigned)),
        Err(ReplyRejected::Auth(AuthError::Unsigned))
    );
    assert!(HOST_SIGNED_TYPES.requires(0x30) && !HOST_SIGNED_TYPES.requires(0x02));
    let hb = Body::Heartbeat(Heartbeat {
        state: 0,
        uptime_ms: 1,
    });
    assert_eq!(s.verify(Some(&device_message(hb, 0, None))), Ok(()));
    // Another key under the same id: bad tag; under another id: unknown key.
    let mut forger = Signer::new(SigningKey::new(3, &[7; 32]), 0);
    let forged = device_message(
        super::common::telemetry(0),
        2,
        Some((&mut forger, 1_000_000)),
    );
    assert_eq!(
        s.verify(Some(&forged)),
        Err(ReplyRejected::Auth(AuthError::BadTag))
    );
    let mut stranger = Signer::new(SigningKey::new(8, &KEY_A), 0);
    let strange = device_message(
        super::common::telemetry(0),
        3,
        Some((&mut stranger, 1_000_000)),
    );
    assert_eq!(
        s.verify(Some(&strange)),
        Err(ReplyRejected::Auth(AuthError::UnknownKey(8)))
    );
    // A link that cannot give the bytes cannot be verified.
    assert_eq!(s.verify(None), Err(ReplyRejected::Unverifiable));

    // Without a key: unsigned accepted, signed rejected (V3).
    let mut plain = Session::new(SessionParams::default(), &stream(), 0);
    assert_eq!(plain.verify(Some(&unsigned)), Ok(()));
    assert_eq!(plain.verify(None), Ok(()));
    let mut dev2 = Signer::new(SigningKey::new(3, &KEY_A), 0);
    let signed = device_message(super::common::telemetry(0), 4, Some((&mut dev2, 5)));
    assert_eq!(
        plain.verify(Some(&signed)),
        Err(ReplyRejected::Auth(AuthError::UnknownKey(3)))
    );
}

#[test]
fn a_verified_device_timestamp_raises_the_hosts_floor() {
    // A device that accepted timestamps up to T signs above T (S4); a host whose clock is
    // late continues above the device's timestamp once it verified it (P4).
    let mut s = Session::new(keyed_params(3, KEY_A), &stream(), 0);
    let ahead = fapstream::link::session::signing_clock() + 60 * 100_000;
    let mut dev = Signer::new(SigningKey::new(3, &KEY_A), 0);
    let reply = device_message(super::common::telemetry(0), 0, Some((&mut dev, ahead)));
    assert_eq!(s.verify(Some(&reply)), Ok(()));
    let hb = s.heartbeat(Instant::now(), false).unwrap();
    let ts = split(hb.as_bytes()).unwrap().1.unwrap().timestamp;
    assert_eq!(ts, ahead + 1);
    // One far beyond the bound (a wrong device clock) is refused (V6) and moves nothing:
    // neither the host's floor nor its window for the device, whose next message is taken.
    let far = ahead + 10 * fapstream::link::session::MAX_FLOOR_AHEAD;
    let reply = device_message(super::common::telemetry(0), 1, Some((&mut dev, far)));
    assert_eq!(
        s.verify(Some(&reply)),
        Err(ReplyRejected::Auth(AuthError::TooFarAhead))
    );
    let hb = s.heartbeat(Instant::now(), false).unwrap();
    assert_eq!(
        split(hb.as_bytes()).unwrap().1.unwrap().timestamp,
        ahead + 2
    );
    let mut dev = Signer::new(SigningKey::new(3, &KEY_A), ahead + 5);
    let next = device_message(super::common::telemetry(0), 2, Some((&mut dev, 0)));
    assert_eq!(s.verify(Some(&next)), Ok(()));
}

#[test]
fn a_signed_message_of_the_largest_size_crosses_can_segmentation() {
    let mut s = Session::new(keyed_params(3, KEY_A), &stream(), 0);
    // FAPs 1 and 2 and every low-level FAP at the widest value: the 285-byte body.
    let mut values = fapstream_protocol::FapValues::default();
    for fap in 3..=68 {
        values.set(fap, i32::MIN);
    }
    values.mask.set(1, true);
    values.mask.set(2, true);
    let frame = OutFrame::new(values, 0, 0);
    let m = s.frame(&frame, Instant::now()).unwrap().unwrap();
    assert_eq!(m.as_bytes().len(), MAX_SIGNED_MESSAGE_LEN, "{m:?}");
    assert_eq!(MAX_SIGNED_MESSAGE_LEN, 314);
    for kind in [CanKind::Classic, CanKind::Fd] {
        let mut rx = Reassembler::<4>::new(kind);
        let mut done = None;
        for (i, f) in Segmenter::new(m.as_bytes(), m.priority(), 0, kind)
            .unwrap()
            .enumerate()
        {
            if let Some(r) = rx.push(&f, i as u64) {
                done = Some(r.map(|_| rx.last_message_bytes().to_vec()));
            }
        }
        let bytes = done.expect("transfer complete").expect("reassembled");
        assert_eq!(bytes, m.as_bytes(), "{kind:?}");
        device_verifier()
            .verify(&bytes)
            .expect("verifies after CAN");
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]

    /// The key-file parser never panics, and every refusal names the file.
    #[test]
    fn the_key_file_parser_never_panics(text in "(key|key_id|device|#|=| |[0-9a-fA-Fz]{0,70}|\n|é){0,40}") {
        let path = Path::new("/keys/fuzz.key");
        match keyfile::parse(path, &text, None) {
            Ok(k) => proptest::prop_assert!(text.contains("key")  && k.secret.len() == 32),
            Err(e) => proptest::prop_assert!(e.to_string().contains("/keys/fuzz.key")),
        }
    }
}

/// A CommandAck from the device for `seq` in `session`.
fn ack_body(seq: u16, session: u32) -> Body {
    Body::CommandAck(fapstream_protocol::message::CommandAck {
        code: 2,
        result: fapstream_protocol::message::AckResult::Accepted,
        mode: 4,
        command_seq: seq,
        session,
        watchdog_timeout_ms: 100,
        stop_id: 1,
    })
}

/// Issue #17 finding 3, host side: an unsigned or wrongly signed copy of the answer never
/// verifies, so it cannot end the repeats; a stop is repeated past `COMMAND_ATTEMPTS` until a
/// verified ack with its seq and session; any other command is given up after them.
#[test]
fn a_stop_is_repeated_until_a_verified_ack() {
    use fapstream::link::session::{COMMAND_ATTEMPTS, DeviceEvent};
    let mut s = Session::new(keyed_params(3, KEY_A), &stream(), 0);
    let now = Instant::now();
    let stop = s.command(HeadCommand::EmergencyStop, now).unwrap().unwrap();
    let (seq, session) = (stop.seq(), s.session_id());
    let forged = device_message(ack_body(seq, session), 0, None);
    assert_eq!(
        s.verify(Some(&forged)),
        Err(ReplyRejected::Auth(AuthError::Unsigned))
    );
    let mut forger = Signer::new(SigningKey::new(3, &[7; 32]), 0);
    let forged = device_message(ack_body(seq, session), 1, Some((&mut forger, 10)));
    assert_eq!(
        s.verify(Some(&forged)),
        Err(ReplyRejected::Auth(AuthError::BadTag))
    );
    for i in 1..3 * COMMAND_ATTEMPTS {
        let at = now + Duration::from_millis(100 * u64::from(i));
        assert!(
            matches!(s.command_retry(at), Ok(Some(_))),
            "attempt {i}: a stop is not given up"
        );
    }
    let mut device = Signer::new(SigningKey::new(3, &KEY_A), 0);
    let real = device_message(ack_body(seq, session), 2, Some((&mut device, 20)));
    assert_eq!(s.verify(Some(&real)), Ok(()));
    let m = Message::decode(&real).unwrap();
    assert!(matches!(
        s.accept(&m),
        DeviceEvent::CommandAck { acked: true, .. }
    ));
    assert_eq!(s.command_due(), None);
    // A go-to-neutral is given up after COMMAND_ATTEMPTS.
    s.command(HeadCommand::Neutral, now).unwrap();
    let mut outcome = Ok(None);
    for i in 1..=COMMAND_ATTEMPTS {
        outcome = s.command_retry(now + Duration::from_millis(100 * u64::from(i)));
    }
    assert_eq!(outcome.map(|m| m.is_some()), Err(()));
}

/// A host whose key file names no device learns the identity from the first device Hello
/// that verifies bound to it (`PROTOCOL.md` §10.4 P5) and signs for it from then on; a key
/// file that names a device refuses a Hello signed for another.
#[test]
fn the_host_binds_its_signatures_to_the_device_identity() {
    const ID: u64 = 0x5a17_0000_0000_0042;
    let mut s = Session::new(keyed_params(3, KEY_A), &stream(), 0);
    assert_eq!(s.signing_identity(), Some(0));
    let mut dev = Signer::new(SigningKey::new(3, &KEY_A).bound(ID), 0);
    let mut h = fapstream_protocol::samples::host_hello(60);
    h.identity.unique_id = ID;
    let hello = device_message(Body::Hello(h), 0, Some((&mut dev, 5)));
    assert_eq!(s.verify(Some(&hello)), Ok(()));
    assert_eq!(s.signing_identity(), Some(ID));
    // What it now signs verifies only at that device.
    let sent = s.heartbeat(Instant::now(), false).unwrap();
    let mut at_device = Verifier::<2>::new(SIGNED_TYPES);
    at_device
        .add_key(SigningKey::new(3, &KEY_A).bound(ID), 0)
        .unwrap();
    assert!(at_device.verify(sent.as_bytes()).is_ok());
    let mut elsewhere = Verifier::<2>::new(SIGNED_TYPES);
    elsewhere
        .add_key(SigningKey::new(3, &KEY_A).bound(ID + 1), 0)
        .unwrap();
    assert_eq!(elsewhere.verify(sent.as_bytes()), Err(AuthError::BadTag));
    // A pinned key file: a Hello signed for another identity is refused.
    let mut params = keyed_params(3, KEY_A);
    if let Some(k) = params.signing.as_mut() {
        k.device = Some(ID + 1);
    }
    let mut pinned = Session::new(params, &stream(), 0);
    let mut dev = Signer::new(SigningKey::new(3, &KEY_A).bound(ID), 0);
    let hello = device_message(Body::Hello(h), 1, Some((&mut dev, 5)));
    assert_eq!(
        pinned.verify(Some(&hello)),
        Err(ReplyRejected::Auth(AuthError::BadTag))
    );
}
