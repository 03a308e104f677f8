//! Issue #17's findings 3, 4 and 8 as attacks over UDP.

use fapstream_protocol::device::{ApplyOutcome, Handled, Mode};
use fapstream_protocol::message::{
    AckResult, Body, CommandAck, CommandKind, MAX_SIGNED_MESSAGE_LEN, Message,
};
use fapstream_protocol::samples;
use fapstream_protocol::signing::{AuthError, SigningKey, TIMESTAMP_MAX, UnsignedStopPolicy, sign};

use super::rig::{
    DEVICE_A, DEVICE_B, DeviceRig, FileFloor, Host, KEY_ID, NOW, SECRET, command, frame, hello,
    silent, socket, temp_dir,
};

fn plain(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("encodes");
    buf[..n].to_vec()
}

/// The host's Hello, accepted: the device adopts the sample session.
fn open_session(rig: &mut DeviceRig, host: &mut Host) {
    let h = host.signed(&hello());
    host.send(&h, rig.addr());
    assert!(
        matches!(
            rig.serve_one(),
            Handled::Hello {
                new_session: true,
                ..
            }
        ),
        "the signed Hello is adopted"
    );
    let reply = host.recv();
    let (m, sig) = host.verify(&reply).expect("the device's Hello verifies");
    assert!(matches!(m.body, Body::Hello(_)) && sig.is_some());
}

fn ack_of(m: &Message) -> CommandAck {
    match &m.body {
        Body::CommandAck(a) => *a,
        other => panic!("expected a CommandAck, got {other:?}"),
    }
}

/// Finding 3: a stop overtaken by a later-signed frame is refused as a replay and answered
/// unsigned; that answer does not verify at the host, which re-signs the same stop (same
/// seq) until a verified Accepted ack with its seq and session comes back.
#[test]
fn an_overtaken_stop_is_retried_re_signed_until_a_verified_ack() {
    let mut rig = DeviceRig::new(DEVICE_A, 0);
    let mut host = Host::new(DEVICE_A);
    open_session(&mut rig, &mut host);
    let stop = command(CommandKind::EmergencyStop, 7);
    let stop_bytes = host.signed(&stop);
    let later_frame = host.signed(&frame(300, 1));
    host.send(&later_frame, rig.addr());
    assert_eq!(rig.serve_one(), Handled::Frame(ApplyOutcome::Applied));
    host.send(&stop_bytes, rig.addr());
    let h = rig.serve_one();
    assert!(
        matches!(h, Handled::Command { ack, .. } if ack.result == AckResult::Unauthenticated),
        "{h:?}"
    );
    let refusal = host.recv();
    assert_eq!(host.verify(&refusal).err(), Some(AuthError::Unsigned));
    assert_ne!(rig.device.head().mode(), Mode::EmergencyStop);
    // The retry: same message, new signature.
    let retry = host.signed(&stop);
    host.send(&retry, rig.addr());
    rig.serve_one();
    let (m, sig) = host.verify(&host.recv()).expect("a verified ack");
    let ack = ack_of(&m);
    assert!(sig.is_some());
    assert_eq!(
        (ack.result, ack.command_seq, ack.session),
        (AckResult::Accepted, 7, samples::SESSION)
    );
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);
}

/// Finding 3: an attacker without the key sends an unsigned copy of the host's stop (same seq
/// and session) and forges CommandAcks to the host; nothing it sends verifies, and the
/// device's own answer to the copy is unsigned, so none of it can end the host's retries.
#[test]
fn an_attackers_copies_and_forged_acks_never_verify_at_the_host() {
    let mut rig = DeviceRig::new(DEVICE_A, 0);
    let mut host = Host::new(DEVICE_A);
    let attacker = socket();
    open_session(&mut rig, &mut host);
    let stop = command(CommandKind::EmergencyStop, 3);
    // The attacker's unsigned copy (a resume, to release what the host is about to stop).
    let copy = plain(&command(CommandKind::Resume { stop_id: 0 }, 3));
    attacker.send_to(&copy, rig.addr()).expect("send");
    let h = rig.serve_one();
    assert!(
        matches!(h, Handled::Command { ack, .. } if ack.result == AckResult::Unauthenticated),
        "{h:?}"
    );
    let mut buf = [0u8; 512];
    let (n, _) = attacker.recv_from(&mut buf).expect("the refusal");
    assert_eq!(host.verify(&buf[..n]).err(), Some(AuthError::Unsigned));
    // A forged Accepted ack: unsigned, then signed under a wrong key.
    let forged = Message::new(
        samples::header(0, true),
        Body::CommandAck(CommandAck {
            code: CommandKind::EmergencyStop.code(),
            result: AckResult::Accepted,
            mode: Mode::EmergencyStop.as_u8(),
            command_seq: 3,
            session: samples::SESSION,
            watchdog_timeout_ms: 0,
            stop_id: 0,
        }),
    );
    attacker
        .send_to(&plain(&forged), host.socket.local_addr().expect("addr"))
        .expect("send");
    assert_eq!(host.verify(&host.recv()).err(), Some(AuthError::Unsigned));
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let wrong = SigningKey::new(KEY_ID, &[0x77; 32]).bound(DEVICE_A);
    let n = sign(&plain(&forged), &wrong, NOW + 50, &mut out).expect("signs");
    attacker
        .send_to(&out[..n], host.socket.local_addr().expect("addr"))
        .expect("send");
    assert_eq!(host.verify(&host.recv()).err(), Some(AuthError::BadTag));
    // The real stop lands and its ack verifies.
    let real = host.signed(&stop);
    host.send(&real, rig.addr());
    rig.serve_one();
    let (m, _) = host.verify(&host.recv()).expect("verified");
    assert_eq!(ack_of(&m).result, AckResult::Accepted);
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);
}

/// Finding 4: with a key set, an unsigned emergency stop from a second safety station stops
/// the head (the default policy), is counted, and does not touch the command history; an
/// unsigned Resume from it is never accepted. With the Reject policy it does not stop.
#[test]
fn an_unsigned_stop_from_a_second_station_stops_a_keyed_device() {
    let mut rig = DeviceRig::new(DEVICE_A, 0);
    let mut host = Host::new(DEVICE_A);
    let station = socket();
    open_session(&mut rig, &mut host);
    let go = host.signed(&command(CommandKind::GoNeutral, 5));
    host.send(&go, rig.addr());
    rig.serve_one();
    host.recv();
    let resume = host.signed(&command(
        CommandKind::Resume {
            stop_id: rig.device.stop_id(),
        },
        6,
    ));
    host.send(&resume, rig.addr());
    rig.serve_one();
    host.recv();
    assert_eq!(rig.device.last_command_seq(), Some(6));
    // The station's stop: session 0, a seq far ahead of the host's.
    let mut stop = command(CommandKind::EmergencyStop, 6 + 30_000);
    if let Body::Command(c) = &mut stop.body {
        c.session = 0;
    }
    station.send_to(&plain(&stop), rig.addr()).expect("send");
    let h = rig.serve_one();
    assert!(
        matches!(h, Handled::Command { ack, .. } if ack.result == AckResult::Accepted),
        "{h:?}"
    );
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);
    assert_eq!(rig.device.auth().unsigned_stops(), 1);
    assert_eq!(rig.device.last_command_seq(), Some(6), "history untouched");
    let mut buf = [0u8; 512];
    station.recv_from(&mut buf).expect("the station's ack");
    // Its unsigned Resume is refused.
    let release = plain(&command(
        CommandKind::Resume {
            stop_id: rig.device.stop_id(),
        },
        6 + 30_001,
    ));
    station.send_to(&release, rig.addr()).expect("send");
    let h = rig.serve_one();
    assert!(
        matches!(h, Handled::Command { ack, .. } if ack.result == AckResult::Unauthenticated),
        "{h:?}"
    );
    assert_eq!(rig.device.head().mode(), Mode::EmergencyStop);

    // The Reject policy: an unsigned stop does not stop.
    let mut strict = DeviceRig::new(DEVICE_A, 0);
    strict
        .device
        .set_unsigned_stop_policy(UnsignedStopPolicy::Reject);
    station.send_to(&plain(&stop), strict.addr()).expect("send");
    let h = strict.serve_one();
    assert!(
        matches!(h, Handled::Command { ack, .. } if ack.result == AckResult::Unauthenticated),
        "{h:?}"
    );
    assert_ne!(strict.device.head().mode(), Mode::EmergencyStop);
}

/// Finding 8: a restarted device that loads its floor from its store rejects a word-for-word
/// replay of a recorded session (Hello, EStop, Resume, 20 frames); the lease rule writes the
/// store once for the whole session.
#[test]
fn a_restarted_device_rejects_a_replayed_recorded_session() {
    let dir = temp_dir("restart");
    let mut store = FileFloor::new(&dir);
    let mut rig = DeviceRig::new(DEVICE_A, 0);
    rig.device.load_floor(&mut store).expect("load");
    let mut host = Host::new(DEVICE_A);
    let mut recorded = vec![host.signed(&hello())];
    recorded.push(host.signed(&command(CommandKind::EmergencyStop, 1)));
    recorded.push(host.signed(&command(CommandKind::Resume { stop_id: 0 }, 2)));
    for i in 0..20 {
        recorded.push(host.signed(&frame(100 + i, 1 + i as u16)));
    }
    for bytes in &recorded {
        host.send(bytes, rig.addr());
        let h = rig.serve_persisting(&mut store);
        assert!(!matches!(h, Handled::Unauthenticated(_)), "{h:?}");
    }
    assert_eq!(store.writes, 1, "one lease for the whole session");
    // Restart: a new device from the same store.
    let mut restarted = DeviceRig::new(DEVICE_A, 0);
    let floor = restarted.device.load_floor(&mut store).expect("load");
    assert!(floor > host.clock);
    let replayer = socket();
    for bytes in &recorded {
        replayer.send_to(bytes, restarted.addr()).expect("send");
        let h = restarted.serve_persisting(&mut store);
        let refused = match &h {
            Handled::Unauthenticated(e) | Handled::HelloUnauthenticated { error: e, .. } => *e,
            Handled::Command { ack, .. } if ack.result == AckResult::Unauthenticated => {
                AuthError::Replayed
            }
            other => panic!("a replayed message was taken: {other:?}"),
        };
        assert_eq!(refused, AuthError::Replayed);
    }
    assert_eq!(restarted.device.session(), 0, "no session adopted");
    assert_eq!(restarted.device.auth().verifier().counters().replayed, 23);
    let _ = std::fs::remove_dir_all(dir);
}

/// Finding 8: one validly signed timestamp of 2^48 - 1 (a host clock fault) is refused as too
/// far ahead and does not kill the key id: the next message at the right time is taken.
#[test]
fn a_timestamp_far_ahead_does_not_kill_the_key_id() {
    let mut rig = DeviceRig::new(DEVICE_A, NOW - 1_000);
    let mut host = Host::new(DEVICE_A);
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let key = SigningKey::new(KEY_ID, &SECRET).bound(DEVICE_A);
    let n = sign(&plain(&hello()), &key, TIMESTAMP_MAX, &mut out).expect("signs");
    host.send(&out[..n], rig.addr());
    let h = rig.serve_one();
    assert!(
        matches!(
            h,
            Handled::HelloUnauthenticated {
                error: AuthError::TooFarAhead,
                ..
            }
        ),
        "{h:?}"
    );
    assert_eq!(rig.device.signature_high_water(), NOW - 1_000);
    host.recv();
    open_session(&mut rig, &mut host);
    assert_eq!(rig.device.auth().verifier().counters().too_far_ahead, 1);
}

/// Finding 8: with one key per group, a Hello and a Resume recorded on their way to device A
/// do not verify on device B (the signature covers the device's identity), and A's signed
/// answers do not verify at a host that expects B.
#[test]
fn a_message_for_one_device_of_a_group_does_not_verify_on_another() {
    let mut a = DeviceRig::new(DEVICE_A, 0);
    let mut b = DeviceRig::new(DEVICE_B, 0);
    let mut host = Host::new(DEVICE_A);
    let recorded_hello = host.signed(&hello());
    host.send(&recorded_hello, a.addr());
    a.serve_one();
    let a_hello = host.recv();
    assert!(host.verify(&a_hello).is_ok());
    let recorded_resume = host.signed(&command(CommandKind::Resume { stop_id: 0 }, 1));
    // B is stopped by its own host; the recordings arrive from an attacker.
    let stop = plain(&command(CommandKind::EmergencyStop, 0));
    let attacker = socket();
    attacker.send_to(&stop, b.addr()).expect("send");
    b.serve_one();
    for bytes in [&recorded_hello, &recorded_resume] {
        attacker.send_to(bytes, b.addr()).expect("send");
        let h = b.serve_one();
        let e = match h {
            Handled::HelloUnauthenticated { error, .. } => error,
            Handled::Command { ack, .. } => {
                assert_eq!(ack.result, AckResult::Unauthenticated);
                AuthError::BadTag
            }
            other => panic!("taken on the wrong device: {other:?}"),
        };
        assert_eq!(e, AuthError::BadTag);
    }
    assert_eq!(b.device.head().mode(), Mode::EmergencyStop);
    assert_eq!(b.device.auth().verifier().counters().bad_tag, 2);
    // A's Hello at a host that expects B.
    let mut host_b = Host::new(DEVICE_B);
    assert_eq!(host_b.verify(&a_hello).err(), Some(AuthError::BadTag));
}

/// A host that does not know the device's identity (a key file without `device`) and a
/// device restarted with a floor above the host's clock (the lease): the refused Hello is
/// answered with the device's signed Hello; the host binds to the identity it names, signs
/// above its signature's timestamp, and its next Hello is adopted (`PROTOCOL.md` §10.4 P5).
#[test]
fn a_refused_hello_tells_the_host_identity_and_floor() {
    let mut rig = DeviceRig::new(DEVICE_B, NOW + 5_000_000);
    let mut host = Host::new(0);
    let first = host.signed(&hello());
    host.send(&first, rig.addr());
    let h = rig.serve_one();
    assert!(
        matches!(
            h,
            Handled::HelloUnauthenticated {
                error: AuthError::Replayed,
                ..
            }
        ),
        "{h:?}"
    );
    let reply = host.recv();
    let Ok(Message {
        body: Body::Hello(device_hello),
        ..
    }) = Message::decode(&reply)
    else {
        panic!("a Hello");
    };
    assert_eq!(device_hello.session, 0, "nothing adopted");
    host.bind(device_hello.identity.unique_id);
    let (_, sig) = host.verify(&reply).expect("verifies once bound");
    let sig = sig.expect("signed");
    assert!(sig.timestamp > NOW + 5_000_000);
    host.signer.advance_past(sig.timestamp);
    open_session(&mut rig, &mut host);
    assert!(silent(&host.socket));
}
