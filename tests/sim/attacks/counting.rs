//! What the head counts truly: bad CRCs, other heads' frames, failed authentication (A10).

use super::rig::*;

#[test]
fn a10_bad_crc_and_other_heads_frames_are_counted_truly_unsigned() {
    let head = SimHead::start(&[]);
    let mut host = Station::new(&head, 1000, None);
    host.hello(50);
    host.stream(5, Duration::from_millis(10));
    for seq in 10..15 {
        host.send(7, seq, Station::frame_body(0.5));
    }
    let mut bad = host.bytes(HEAD, 20, Station::frame_body(0.5), false);
    let last = bad.len() - 1;
    bad[last] ^= 0x5a;
    host.send_raw(&bad);
    std::thread::sleep(Duration::from_millis(30));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(
        c.crc_errors,
        1,
        "Telemetry crc_errors (one bad-CRC datagram)",
    );
    f.check(c.link_dropped >= 1, || "link_dropped not counted".into());
    f.eq(c.frames_received, 5, "Telemetry frames_received");
    f.eq(s["frames_in"].as_u64(), Some(5), "summary frames_in");
    f.eq(
        s["frames_applied"].as_u64(),
        Some(5),
        "summary frames_applied",
    );
    f.finish(&format!("{c:?}\n{s}"));
}

#[test]
fn a10_failed_authentication_is_not_counted_as_frames_in_keyed() {
    let k = keys();
    let head = SimHead::start(&key_arg(&k));
    let mut host = Station::new(&head, 1000, Some(&k.key));
    host.hello(50);
    host.stream(5, Duration::from_millis(10));
    let wrong = other_key(&k);
    let mut forger = Station::new(&head, 1000, Some(&wrong));
    for seq in 10..15 {
        forger.send(HEAD, seq, Station::frame_body(1.0));
    }
    std::thread::sleep(Duration::from_millis(30));
    let t = host.fresh_telemetry();
    let s = head.summary();
    let c = t.counters;
    let mut f = Findings::default();
    f.eq(c.auth_rejected, 5, "Telemetry auth_rejected");
    f.eq(c.frames_received, 5, "Telemetry frames_received");
    f.eq(
        s["auth_rejected"].as_u64(),
        Some(5),
        "summary auth_rejected",
    );
    f.eq(s["frames_in"].as_u64(), Some(5), "summary frames_in");
    f.eq(
        s["frames_applied"].as_u64(),
        Some(5),
        "summary frames_applied",
    );
    f.finish(&format!("{c:?}\n{s}"));
}
