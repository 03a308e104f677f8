//! Serial over a real pseudo-terminal pair: frames decoded on the master by the protocol
//! crate's receiver; the baud-rate budget; the port vanishing and coming back; a port that
//! never existed.

use std::time::{Duration, Instant};

use fapstream::protocol::message::{Body, Header, Message};
use fapstream::protocol::serial;
use fapstream::sink::SinkHandle;

use super::common::{device_hello, fap_frame, pace, pace_one_by_one, stream, values, wait_for};
use super::pty::{Pty, PtyRead};

fn next_message(pty: &Pty, handle: &SinkHandle) -> Message {
    match pty.messages.recv_timeout(Duration::from_secs(5)) {
        Ok(PtyRead::Message(m, _)) => m,
        Ok(PtyRead::Rejected) => panic!("the link wrote a frame that does not decode"),
        Err(e) => panic!("no message from the link: {e}; {:?}", handle.stats()),
    }
}

#[test]
fn frames_are_decoded_on_the_far_end() {
    let mut pty = Pty::open();
    let s = stream(200.0);
    let (tx, frames) = crossbeam_channel::bounded(16);
    let address = format!("serial://{}?baud=1000000&hb=0", pty.slave.display());
    let handle = fapstream::registry::sinks()
        .spawn(&address, frames, s.clone())
        .unwrap();
    let hello = next_message(&pty, &handle);
    assert!(matches!(hello.body, Body::Hello(_)), "{hello:?}");

    // The device answers through the pty.
    let reply = Message::new(
        Header {
            head_id: 1,
            seq: 0,
            timestamp_us: 0,
            from_device: true,
        },
        Body::Hello(device_hello(4)),
    );
    let mut out = [0u8; serial::MAX_FRAME_LEN];
    let n = serial::encode_frame(&reply, &mut out).unwrap();
    pty.write(&out[..n]);
    assert!(wait_for(Duration::from_secs(5), || handle
        .device()
        .is_some_and(|d| d.hello.is_some_and(|h| h.channel_count == 4))));

    pace_one_by_one(&tx, 0..50, Duration::from_millis(3), &s, &handle);
    let mut got = Vec::new();
    while got.len() < 50 {
        if let Some(f) = fap_frame(&next_message(&pty, &handle)) {
            got.push(*f);
        }
    }
    assert!(got[0].key_frame);
    for (i, f) in got.iter().enumerate() {
        assert_eq!(f.values, values(i as u64), "frame {i}");
    }
    let stats = handle.shutdown();
    assert_eq!((stats.frames_in, stats.sent), (50, 50), "{stats:?}");
    assert_eq!(stats.dropped_at_sender, 0);
    let raw = pty.close();
    assert_eq!(
        raw.first(),
        Some(&0),
        "a 0x00 precedes the first frame after opening"
    );
}

/// At 9600 baud a 3-FAP-group frame takes tens of ms on the wire; frames pushed every 5 ms
/// mostly do not fit and are dropped at the sender, and the bytes written never exceed what
/// the baud rate carries (plus the one frame allowed to wait).
#[test]
fn frames_beyond_the_baud_rate_are_dropped_and_counted() {
    let pty = Pty::open();
    let s = stream(200.0);
    let (tx, frames) = crossbeam_channel::bounded(4);
    let address = format!("serial://{}?baud=9600&hb=0", pty.slave.display());
    let handle = fapstream::registry::sinks()
        .spawn(&address, frames, s.clone())
        .unwrap();
    let start = Instant::now();
    pace(&tx, 0..100, Duration::from_millis(5), &s);
    assert!(wait_for(Duration::from_secs(5), || handle
        .stats()
        .frames_in
        == 100));
    let elapsed = start.elapsed();
    let stats = handle.shutdown();
    let budget_bytes = elapsed.as_secs_f64() * 960.0;
    // Hello + frames written; at most the budget plus two frames (one on the wire, one
    // waiting) when the last frame went out.
    assert!(
        (stats.bytes as f64) < budget_bytes + 2.0 * 60.0 + 200.0,
        "{} bytes in {elapsed:?} at 9600 baud: {stats:?}",
        stats.bytes
    );
    assert!(stats.dropped_at_sender >= 60, "{stats:?}");
    assert_eq!(stats.sent + stats.dropped_at_sender, 100, "{stats:?}");
    assert!(stats.sent >= 3, "{stats:?}");
    // Every frame written arrived whole.
    let mut frames_read = 0;
    while let Ok(r) = pty.messages.recv_timeout(Duration::from_millis(300)) {
        match r {
            PtyRead::Message(m, _) if fap_frame(&m).is_some() => frames_read += 1,
            PtyRead::Message(..) => {}
            PtyRead::Rejected => panic!("a frame was cut"),
        }
    }
    // The two neutral frames at shutdown are frames too.
    assert!(
        frames_read >= stats.sent && frames_read <= stats.sent + 2,
        "read {frames_read}, {stats:?}"
    );
}

/// When the baud budget is full, the newest frame waits in the link's one-frame slot (a
/// newer one replaces it) instead of being dropped: at 9600 baud with frames every 5 ms, the
/// last frame handed over still reaches the wire, once the wire has room, before shutdown.
#[test]
fn the_newest_frame_waits_for_room_instead_of_being_dropped() {
    let pty = Pty::open();
    let s = stream(200.0);
    let (tx, frames) = crossbeam_channel::bounded(4);
    let address = format!("serial://{}?baud=9600&hb=0&tm=0", pty.slave.display());
    let handle = fapstream::registry::sinks()
        .spawn(&address, frames, s.clone())
        .unwrap();
    pace(&tx, 0..37, Duration::from_millis(5), &s);
    // The last three back to back: whatever the wire is doing, the third finds the budget
    // full (one frame on the wire, one behind it).
    for i in 37..40 {
        tx.send(super::common::frame(i, &s)).unwrap();
    }
    assert!(wait_for(Duration::from_secs(5), || handle
        .stats()
        .frames_in
        == 40));
    // Everything written by now and the waiting frame reach the master within a few
    // frame times (about 60 ms each at 9600 baud).
    let mut last = None;
    let mut read = 0;
    while let Ok(r) = pty.messages.recv_timeout(Duration::from_millis(500)) {
        match r {
            PtyRead::Message(m, _) => {
                if let Some(f) = fap_frame(&m) {
                    last = Some(f.values);
                    read += 1;
                }
            }
            PtyRead::Rejected => panic!("a frame was cut"),
        }
    }
    let stats = handle.stats();
    assert!(
        stats.dropped_at_sender > 0,
        "the budget was never full: {stats:?}"
    );
    assert_eq!(
        last,
        Some(values(39)),
        "the newest frame did not reach the wire ({read} frames read): {stats:?}"
    );
    assert_eq!(stats.sent + stats.dropped_at_sender, 40, "{stats:?}");
    assert_eq!(read, stats.sent, "every frame counted as sent was written");
    handle.shutdown();
}

/// The port vanishes (master closed: the slave hangs up; the udev-style symlink removed),
/// then comes back as a new pty behind the same path: the link reopens it with backoff,
/// sends a Hello and then a key frame, and the counters show the reconnect.
#[test]
fn a_vanished_port_is_reopened_and_resumes_with_a_key_frame() {
    let dir = tempfile::tempdir().unwrap();
    let link_path = dir.path().join("ttyUSB-by-id");
    let first = Pty::open();
    std::os::unix::fs::symlink(&first.slave, &link_path).unwrap();
    let s = stream(200.0);
    let (tx, frames) = crossbeam_channel::bounded(8);
    let address = format!(
        "serial://{}?baud=1000000&hb=0&key=60000",
        link_path.display()
    );
    let handle = fapstream::registry::sinks()
        .spawn(&address, frames, s.clone())
        .unwrap();
    pace_one_by_one(&tx, 0..20, Duration::from_millis(3), &s, &handle);
    let mut got = 0;
    while got < 20 {
        if fap_frame(&next_message(&first, &handle)).is_some() {
            got += 1;
        }
    }
    // Unplug.
    std::fs::remove_file(&link_path).unwrap();
    first.close();
    pace(&tx, 20..60, Duration::from_millis(3), &s);
    assert!(wait_for(Duration::from_secs(5), || !handle
        .stats()
        .connected));
    let lost = handle.stats();
    assert!(lost.errors >= 1, "{lost:?}");
    assert!(lost.dropped_at_sender > 0, "{lost:?}");

    // Plug back in: a new pty behind the same path.
    let second = Pty::open();
    std::os::unix::fs::symlink(&second.slave, &link_path).unwrap();
    assert!(
        wait_for(Duration::from_secs(10), || handle.stats().connected),
        "{:?}",
        handle.stats()
    );
    pace_one_by_one(&tx, 60..80, Duration::from_millis(3), &s, &handle);
    let hello = next_message(&second, &handle);
    assert!(
        matches!(hello.body, Body::Hello(_)),
        "Hello first after reconnect: {hello:?}"
    );
    let first_frame = loop {
        if let Some(f) = fap_frame(&next_message(&second, &handle)) {
            break *f;
        }
    };
    assert!(
        first_frame.key_frame,
        "the first frame after reconnect is a key frame"
    );
    let stats = handle.shutdown();
    assert_eq!(stats.reconnects, 1, "{stats:?}");
    assert_eq!(stats.frames_in, 80);
    assert!(stats.sent >= 35, "{stats:?}");
    assert_eq!(stats.sent + stats.dropped_at_sender, 80, "{stats:?}");
}

#[test]
fn a_port_that_never_existed_is_a_clear_error() {
    let (_tx, frames) = crossbeam_channel::bounded(1);
    let err = fapstream::registry::sinks()
        .spawn("serial:///dev/ttyNOPE47", frames, stream(50.0))
        .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, fapstream::sink::SinkError::NotFound(_)),
        "{err:?}"
    );
    assert!(
        text.contains("/dev/ttyNOPE47") && text.contains("does not exist"),
        "{text}"
    );
}
