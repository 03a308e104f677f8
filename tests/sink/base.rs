//! The sink base's worker loop, through the real `spawn` and its channels.

use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use fapstream::protocol::FapValues;
use fapstream::sink::{HeadCommand, OutFrame, SinkBase, SinkError, SinkHandle, StreamInfo, spawn};

use crate::probe::{Log, Probe, Seen};

fn frame(tick: u64) -> OutFrame {
    OutFrame::new(FapValues::default(), tick, tick * 40_000)
}

fn wait_for(log: &Log, what: impl Fn(&[Seen]) -> bool) {
    let start = Instant::now();
    while !what(&log.lock().unwrap()) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{:?}",
            log.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A running probe whose first frame waits for `gate_tx`, fed by `tx` (64 frames deep):
/// `(log, gate_tx, tx, handle)`.
fn gated() -> (Log, Sender<()>, Sender<OutFrame>, SinkHandle) {
    let log = Log::default();
    let (gate_tx, gate) = crossbeam_channel::bounded(1);
    let probe = Probe {
        gate: Some(gate),
        ..Probe::new(&log)
    };
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = spawn(SinkBase::boxed(probe), rx, StreamInfo::default()).unwrap();
    (log, gate_tx, tx, handle)
}

#[test]
fn a_command_overtakes_the_frames_still_queued() {
    let (log, gate_tx, tx, handle) = gated();
    tx.send(frame(0)).unwrap();
    // Frame 0 holds the worker; 30 more wait in the channel when the command comes.
    std::thread::sleep(Duration::from_millis(50));
    for t in 1..=30 {
        tx.send(frame(t)).unwrap();
    }
    handle.command(HeadCommand::EmergencyStop).unwrap();
    gate_tx.send(()).unwrap();
    let stats = handle.shutdown();
    let log = log.lock().unwrap().clone();
    let at = log
        .iter()
        .position(|s| *s == Seen::Command(HeadCommand::EmergencyStop))
        .expect("the command was carried out");
    // At most the frame in hand and the two in the bridge's slots go first.
    assert!(at <= 4, "{log:?}");
    assert_eq!(stats.frames_in, 31, "{stats:?}");
    assert_eq!(log.last(), Some(&Seen::Finish));
}

#[test]
fn shutdown_delivers_every_queued_frame_then_finishes() {
    let (log, gate_tx, tx, handle) = gated();
    for t in 0..20 {
        tx.send(frame(t)).unwrap();
    }
    handle.request_shutdown();
    gate_tx.send(()).unwrap();
    let stats = handle.shutdown();
    let mut want: Vec<Seen> = (0..20).map(Seen::Frame).collect();
    want.push(Seen::Finish);
    assert_eq!(*log.lock().unwrap(), want);
    assert_eq!((stats.frames_in, stats.sent), (20, 20));
    assert!(!stats.running && !stats.connected, "{stats:?}");
}

#[test]
fn the_end_of_the_stream_finishes_the_sink() {
    let log = Log::default();
    let (tx, rx) = crossbeam_channel::bounded(4);
    let handle = spawn(SinkBase::boxed(Probe::new(&log)), rx, StreamInfo::default()).unwrap();
    tx.send(frame(7)).unwrap();
    drop(tx);
    wait_for(&log, |l| l.last() == Some(&Seen::Finish));
    let start = Instant::now();
    while handle.is_running() {
        assert!(start.elapsed() < Duration::from_secs(10));
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(*log.lock().unwrap(), [Seen::Frame(7), Seen::Finish]);
}

#[test]
fn the_tick_runs_at_the_deadline_the_sink_names() {
    let log = Log::default();
    let probe = Probe {
        tick_every: Some(Duration::from_millis(20)),
        ..Probe::new(&log)
    };
    let (_tx, rx) = crossbeam_channel::bounded::<OutFrame>(4);
    let handle = spawn(SinkBase::boxed(probe), rx, StreamInfo::default()).unwrap();
    std::thread::sleep(Duration::from_millis(400));
    handle.shutdown();
    let ticks = log
        .lock()
        .unwrap()
        .iter()
        .filter(|s| **s == Seen::Tick)
        .count();
    // 20 at 20 ms; a loaded machine runs fewer, never more.
    assert!((3..=21).contains(&ticks), "{ticks} ticks in 400 ms");
}

#[test]
fn an_open_error_is_spawns_error_and_leaves_no_worker() {
    let log = Log::default();
    let probe = Probe {
        fail_open: true,
        ..Probe::new(&log)
    };
    let (_tx, rx) = crossbeam_channel::bounded::<OutFrame>(4);
    let err = spawn(SinkBase::boxed(probe), rx, StreamInfo::default()).unwrap_err();
    assert!(matches!(err, SinkError::NotFound(_)), "{err:?}");
    assert!(err.to_string().contains("probe://test"), "{err}");
    assert!(
        log.lock().unwrap().is_empty(),
        "nothing runs after a failed open"
    );
}
