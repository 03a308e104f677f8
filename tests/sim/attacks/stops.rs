//! Attacks on stops: a late Resume, a stale Hello, blind broadcasts, an unsigned stop (A1, A2, A4).

use super::rig::*;

// ---- 1. A late Resume does not release a newer stop from a second source ----

fn late_resume(keyed: bool) {
    let k = keys();
    let head = head_for(keyed, &k);
    let key = keyed.then_some(&k.key);
    let mut host = Station::new(&head, 1000, key);
    let dev = host.hello(50);
    assert_eq!(dev.session, 1000, "{dev:?}");
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(
        (stop.result, stop.mode),
        (AckResult::Accepted, 4),
        "{stop:?}"
    );
    // A second safety station (a panel: no Hello, session 0, its own port) stops it again.
    let mut panel = Station::new(&head, 0, key);
    let second = panel.command(CommandKind::EmergencyStop);
    let mut f = Findings::default();
    f.eq(second.result, AckResult::Accepted, "the panel's stop");
    f.check(second.stop_id != stop.stop_id, || {
        format!("the panel's stop did not advance stop_id: {second:?}")
    });
    // The host's Resume, written before the panel's stop (it names the host's stop), arrives
    // late; it is then retried, re-signed, with the same seq.
    host.cmd_seq = host.cmd_seq.wrapping_add(1);
    let resume = CommandKind::Resume {
        stop_id: stop.stop_id,
    };
    for what in ["the late Resume", "its retry"] {
        let ack = host.command_at(host.cmd_seq, resume, host.session);
        f.eq((ack.result, ack.mode), (AckResult::WrongStop, 4), what);
    }
    let t = host.fresh_telemetry();
    f.eq(t.mode, 4, "Telemetry mode");
    f.check(t.counters.wrong_stop >= 1, || {
        format!("wrong_stop not counted: {:?}", t.counters)
    });
    let s = head.summary();
    f.eq(s["mode"].as_u64(), Some(4), "summary mode");
    f.finish(&format!("keyed {keyed}: {s}"));
}

#[test]
fn a1_a_late_resume_does_not_release_a_newer_stop_from_a_panel_unsigned() {
    late_resume(false);
}

#[test]
fn a1_a_late_resume_does_not_release_a_newer_stop_from_a_panel_keyed() {
    late_resume(true);
}

// ---- 2. Sessions have order; blind datagrams release nothing ----

#[test]
fn a2_a_stale_hello_cannot_readopt_an_older_session() {
    let head = SimHead::start(&[]);
    let mut old = Station::new(&head, 1000, None);
    old.hello(50);
    let mut new = Station::new(&head, 2000, None);
    assert_eq!(new.hello(50).session, 2000);
    let stop = new.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    let mut f = Findings::default();
    // The old run's Hello, delayed: answered with the adopted (newer) session, not adopted.
    let answer = old.hello(50);
    f.eq(
        answer.session,
        2000,
        "the session a stale Hello's answer carries",
    );
    // Its Resume, even naming the stop in force, is of an older session.
    let resume = old.command(CommandKind::Resume {
        stop_id: stop.stop_id,
    });
    f.eq(
        (resume.result, resume.mode),
        (AckResult::WrongSession, 4),
        "the old session's Resume",
    );
    let t = new.fresh_telemetry();
    f.check(t.counters.stale_hellos >= 1, || {
        format!("stale_hellos not counted: {:?}", t.counters)
    });
    f.eq(t.mode, 4, "Telemetry mode");
    let s = head.summary();
    f.eq(s["mode"].as_u64(), Some(4), "summary mode");
    f.finish(&s.to_string());
}

#[test]
fn a2_two_blind_broadcast_datagrams_do_not_release_a_stop() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    let stop = host.command(CommandKind::EmergencyStop);
    assert_eq!(stop.result, AckResult::Accepted, "{stop:?}");
    // An attacker who reads nothing: a Hello of a newer session and a Resume, both to
    // head 255 (broadcast; sent to the head's unicast address, where a broadcast lands).
    let mut blind = Station::new(&head, 0x4000_0000, None);
    let hello = Body::Hello(blind.host_hello(50));
    blind.send(BROADCAST_HEAD, 1, hello);
    let resume = Command::new(CommandKind::Resume { stop_id: 0 }, 0x4000_0000);
    blind.send(BROADCAST_HEAD, 1, Body::Command(resume));
    std::thread::sleep(Duration::from_millis(300));
    let s = head.summary();
    assert_eq!(s["mode"], 4, "two blind datagrams released the stop: {s}");
}

// ---- 3. (host side) ----
// An unsigned copy of a command ending the host's retries is judged by the host (`stream`):
// not observable through `sim --listen` alone. Its device half, that the copy's Unauthenticated
// answer goes to the copy's sender and not to the host, is checked in a5 (keyed).

// ---- 4. An unsigned emergency stop from a second station on a keyed head ----

#[test]
fn a4_an_unsigned_emergency_stop_from_a_second_station_stops_a_keyed_head() {
    let k = keys();
    let head = SimHead::start(&key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    host.stream(10, Duration::from_millis(20));
    let mut panel = Station::new(&head, 0, None);
    let ack = panel.command(CommandKind::EmergencyStop);
    let mut f = Findings::default();
    f.eq(
        (ack.result, ack.mode),
        (AckResult::Accepted, 4),
        "an unsigned stop under the default policy (accept, SAFETY-CONTRACT 6)",
    );
    let s = head.summary();
    f.eq(s["mode"].as_u64(), Some(4), "summary mode");
    f.finish(&s.to_string());
}

// ---- 5. Replies cannot be stolen ----
