//! Attacks on where replies go and who may stream (A5, A6).

use super::rig::*;

fn replies_stay_with_the_host(keyed: bool) {
    let k = keys();
    let head = head_for(keyed, &k);
    let key = keyed.then_some(&k.key);
    let mut host = Station::new(&head, 1000, key);
    host.hello(50);
    host.stream(5, Duration::from_millis(20));
    let watchdog = host.command(CommandKind::SetWatchdogTimeout { ms: 2000 });
    assert_eq!(watchdog.result, AckResult::Accepted, "{watchdog:?}");
    let recorded = host.sent.last().unwrap().clone();
    let mut attacker = Station::new(&head, 1000, None);
    let wrong = other_key(&k);
    let mut forger = Station::new(&head, 1000, Some(&wrong));
    let telemetry = Telemetry {
        mode: 1,
        last_applied_seq: None,
        stop_id: 1,
        counters: TelemetryCounters::default(),
        channel_count: 3,
        first_channel: 0,
        positions: Default::default(),
    };
    for round in 0..5u16 {
        let seq = 100 + round;
        // Unsigned frames (refused on a keyed head; foreign on an unkeyed one).
        attacker.send(HEAD, seq, Station::frame_body(1.0));
        // For another head.
        attacker.send(7, seq, Station::frame_body(1.0));
        // A device's Telemetry.
        let b = attacker.bytes(HEAD, seq, Body::Telemetry(telemetry.clone()), true);
        attacker.send_raw(&b);
        // Signed with another key (unknown to an unkeyed head).
        forger.send(HEAD, seq, Station::frame_body(1.0));
        // The host's last command, replayed word for word from another port.
        attacker.send_raw(&recorded);
        if keyed {
            // An unsigned copy of the host's command (same seq and session).
            let copy = Command::new(CommandKind::SetWatchdogTimeout { ms: 2000 }, 1000);
            attacker.send(HEAD, watchdog.command_seq, Body::Command(copy));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let since = Instant::now();
    host.listen(Duration::from_millis(800));
    // What reached the attackers' sockets meanwhile is queued there.
    attacker.listen(Duration::from_millis(50));
    forger.listen(Duration::from_millis(50));
    let to_host = host.own_messages_since(since);
    let stolen = attacker.own_messages_since(since) + forger.own_messages_since(since);
    let unauth_to_host = host
        .heard
        .iter()
        .filter(|h| {
            matches!(&h.message.body,
                Body::CommandAck(a) if a.result == AckResult::Unauthenticated)
        })
        .count();
    let s = head.summary();
    let mut f = Findings::default();
    f.check(to_host >= 4, || {
        format!("in 800 ms the host got {to_host} of the head's own messages (>= 4 expected)")
    });
    f.eq(
        stolen,
        0,
        "the head's own messages the attackers got in those 800 ms",
    );
    f.eq(
        unauth_to_host,
        0,
        "Unauthenticated answers that reached the host",
    );
    f.finish(&format!("keyed {keyed}: {s}"));
}

#[test]
fn a5_replies_are_not_stolen_unsigned() {
    replies_stay_with_the_host(false);
}

#[test]
fn a5_replies_are_not_stolen_keyed() {
    replies_stay_with_the_host(true);
}

// ---- 6. One forged frame does not lock the real stream out ----

#[test]
fn a6_one_forged_frame_from_another_port_does_not_lock_the_stream_out() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    // A lenient watchdog (the profile's is 150 ms): a stall of the machine trips nothing, and
    // a stream the forged frame made stale stays locked out for the whole test.
    let lenient = host.command(CommandKind::SetWatchdogTimeout { ms: 2000 });
    assert_eq!(lenient.result, AckResult::Accepted, "{lenient:?}");
    host.stream(25, Duration::from_millis(20));
    let mut attacker = Station::new(&head, 0, None);
    let ahead = host.stream_seq.wrapping_add(32767);
    attacker.send(HEAD, ahead, Station::frame_body(1.0));
    host.stream(25, Duration::from_millis(20));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(c.stale_dropped, 0, "host frames dropped as stale");
    f.eq(c.frames_applied, 50, "host frames applied (Telemetry)");
    f.eq(
        c.frames_received,
        50,
        "frames_received (the forged one is foreign)",
    );
    f.check(c.foreign_source >= 1, || {
        "foreign_source not counted".into()
    });
    f.eq(
        s["frames_applied"].as_u64(),
        Some(50),
        "summary frames_applied",
    );
    f.eq(
        s["watchdog_trips"].as_u64(),
        Some(0),
        "summary watchdog_trips",
    );
    f.finish(&format!("{c:?}\n{s}"));
}

// ---- 7. After a Resume from go to neutral, an older frame is not applied ----
