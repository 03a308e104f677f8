//! Attacks across sessions: older frames after a resume, replayed and future-dated signed traffic, a persisted watchdog timeout (A7, A8, A9).

use super::rig::*;

#[test]
fn a7_after_a_resume_from_neutral_an_older_frame_is_not_applied() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    let lenient = host.command(CommandKind::SetWatchdogTimeout { ms: 2000 });
    assert_eq!(lenient.result, AckResult::Accepted, "{lenient:?}");
    host.stream(10, Duration::from_millis(10));
    let park = host.command(CommandKind::GoNeutral);
    assert_eq!(
        (park.result, park.mode),
        (AckResult::Accepted, 3),
        "{park:?}"
    );
    // Frames 11..=15 while parked: ignored, but they move the order reference.
    host.stream(5, Duration::from_millis(10));
    let resume = host.command(CommandKind::Resume {
        stop_id: park.stop_id,
    });
    assert_eq!(
        (resume.result, resume.mode),
        (AckResult::Accepted, 0),
        "{resume:?}"
    );
    // A late frame 8, then a fresh 16.
    host.send(HEAD, 8, Station::frame_body(0.9));
    std::thread::sleep(Duration::from_millis(30));
    host.stream(1, Duration::from_millis(10));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(t.last_applied_seq, Some(16), "last_applied_seq");
    f.eq(c.ignored_parked, 5, "ignored_parked");
    f.eq(c.stale_dropped, 1, "stale_dropped (the late frame 8)");
    f.eq(c.frames_applied, 11, "frames_applied (Telemetry)");
    f.count(&s, "frames_applied", 11, "summary frames_applied");
    f.count(&s, "frames_stale_applied", 0, "frames_stale_applied");
    f.finish(&format!("{t:?}\n{s}"));
}

// ---- 8. Replay across restarts ----

/// A station without a session sending `recording` to `head` word for word (5 ms apart),
/// having listened 300 ms for what came back.
fn replay(head: &SimHead, recording: &[Vec<u8>]) -> Station {
    let mut replayer = Station::new(head, 0, None);
    for datagram in recording {
        replayer.send_raw(datagram);
        std::thread::sleep(Duration::from_millis(5));
    }
    replayer.listen(Duration::from_millis(300));
    replayer
}

/// How many Hellos `station` heard that adopt a session.
fn adopted_hellos(station: &Station) -> usize {
    station
        .heard
        .iter()
        .filter(|h| device_hello(&h.message).is_some_and(|d| d.session != 0))
        .count()
}

#[test]
fn a8_a_signed_session_replayed_to_a_restarted_head_is_refused() {
    let k = keys();
    let port = free_udp_port();
    let head = SimHead::start_on(port, &key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    let resume = host.command(CommandKind::Resume {
        stop_id: stop.stop_id,
    });
    assert_eq!(resume.result, AckResult::Accepted, "{resume:?}");
    host.stream(20, Duration::from_millis(10));
    std::thread::sleep(Duration::from_millis(50));
    let first = head.summary();
    assert_eq!(first["frames_applied"], 20, "run 1: {first}");
    let recording = host.sent.clone();

    // The same head restarted with the same key file (and whatever floor it keeps beside
    // it; there is no `--floor-file` option), then the whole session replayed word for word.
    let head = SimHead::start_on(port, &key_arg(&k));
    let replayer = replay(&head, &recording);
    let hellos = adopted_hellos(&replayer);
    let carried_out = replayer
        .heard
        .iter()
        .filter(|h| matches!(&h.message.body, Body::CommandAck(a) if a.result.is_done()))
        .count();
    let s = head.summary();
    let mut f = Findings::default();
    f.eq(
        hellos,
        0,
        "replayed Hellos answered with an adopted session",
    );
    f.eq(
        carried_out,
        0,
        "replayed commands acknowledged as carried out",
    );
    f.count(&s, "mode", 0, "mode (a replayed stop carried out: 4)");
    f.count(&s, "hellos_answered", 0, "summary hellos_answered");
    f.count(&s, "frames_applied", 0, "summary frames_applied");
    f.count(
        &s,
        "auth_rejected",
        recording.len() as u64,
        "summary auth_rejected (every replayed datagram)",
    );
    f.finish(&format!(
        "replayed {} datagrams; run 2: {s}",
        recording.len()
    ));
}

#[test]
fn a8_one_far_future_timestamp_does_not_lock_the_key_out() {
    let k = keys();
    let head = SimHead::start(&key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    // The host's clock jumps to the end of the 48-bit range for one message (a Heartbeat,
    // signed), then is right again (its signer starts afresh from the true time).
    host.signer
        .as_mut()
        .expect("a keyed station")
        .advance_past(TIMESTAMP_MAX - 1);
    let beat = Body::Heartbeat(Heartbeat {
        state: 1,
        uptime_ms: 1,
    });
    host.send(HEAD, 1, beat);
    std::thread::sleep(Duration::from_millis(50));
    host.signer = Some(Signer::new(k.key.signing_key(), 0));
    let ack = host.try_command_at(1, CommandKind::SetWatchdogTimeout { ms: 1000 }, 1000);
    let s = head.summary();
    let mut f = Findings::default();
    f.eq(
        ack.map(|a| a.result),
        Some(AckResult::Accepted),
        "the host's next command, signed at the true time",
    );
    f.count(
        &s,
        "auth_rejected",
        1,
        "summary auth_rejected (the far-future message only)",
    );
    f.finish(&s.to_string());
}

#[test]
fn a8_a_hello_recorded_from_one_head_of_a_key_group_does_not_verify_on_another() {
    let k = keys();
    let a = SimHead::start(&key_arg(&k));
    // Another unit of the group: the same key, its own identity (its MCU's unique id).
    let [flag, path] = key_arg(&k);
    let b = SimHead::start(&[flag, path, "--unique-id", "00000000000000b2"]);
    let mut host = Station::new(&a, 1000, Some(&k.key));
    host.hello(50);
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    let recording = host.sent.clone();
    let _ = a.summary();
    // Word for word to head B, which holds the same key and has heard nothing yet.
    let replayer = replay(&b, &recording);
    let hellos = adopted_hellos(&replayer);
    let s = b.summary();
    let mut f = Findings::default();
    f.eq(hellos, 0, "head B's Hellos adopting the recorded session");
    f.count(&s, "hellos_answered", 0, "B's hellos_answered");
    f.count(&s, "mode", 0, "B's mode (the recorded stop carried out: 4)");
    f.count(
        &s,
        "auth_rejected",
        recording.len() as u64,
        "B's auth_rejected (every recorded datagram)",
    );
    f.finish(&format!("replayed {} datagrams to B: {s}", recording.len()));
}

// ---- 9. A watchdog timeout does not outlive its session ----

#[test]
fn a9_a_watchdog_timeout_of_a_minute_does_not_persist_into_a_later_session() {
    let head = SimHead::start(&[]);
    let mut first = Station::new(&head, 1000, None);
    let dev = first.hello(50);
    // The timeout of a fresh session (a Resume naming no stop is refused, harmlessly, and
    // its acknowledgement shows the timeout in force).
    let no_stop = dev.stop_id.wrapping_add(1);
    let fresh = first.command(CommandKind::Resume { stop_id: no_stop });
    let set = first.command(CommandKind::SetWatchdogTimeout { ms: 60_000 });
    assert_eq!(
        (set.result, set.watchdog_timeout_ms),
        (AckResult::Accepted, 60_000),
        "{set:?}"
    );
    // A later host session at the same rate.
    let mut later = Station::new(&head, 2000, None);
    later.hello(50);
    let probe = later.command(CommandKind::Resume { stop_id: no_stop });
    let mut f = Findings::default();
    f.eq(
        probe.watchdog_timeout_ms,
        fresh.watchdog_timeout_ms,
        "the later session's watchdog timeout (ms)",
    );
    later.stream(5, Duration::from_millis(20));
    std::thread::sleep(Duration::from_millis(700));
    let s = head.summary();
    f.check(s["watchdog_trips"].as_u64().unwrap() >= 1, || {
        "700 ms of silence in the later session did not trip the watchdog".into()
    });
    f.finish(&s.to_string());
}

// ---- 10. Counters tell the truth ----
