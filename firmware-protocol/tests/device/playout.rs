//! The playout delay of [`Device`] (`PROTOCOL.md` §11.2): with a delay, stream messages reach
//! the head at the device time their timestamp maps to plus the delay (released by `poll`),
//! in sequence order; the rules P1-P5 drop or release them early, each counted; the watchdog
//! counts from application; an emergency stop, Resume and a new host session clear the
//! buffer; the Hello announces the delay. Everything goes through `Device::handle` and
//! `Device::poll`, with a real clock exchange.

use fapstream_protocol::device::{
    ApplyOutcome, Device, DeviceInfo, Handled, MAX_PLAYOUT_DELAY_US, Mode, PlayoutDrop,
    PlayoutError, TIME_SYNC_FAST_INTERVAL_US, TIME_SYNC_INTERVAL_US,
};
use fapstream_protocol::message::{
    Body, ChannelTargets, CommandKind, Header, Message, capabilities,
};
use fapstream_protocol::playout::PlayoutConfig;
use fapstream_protocol::samples;
use fapstream_protocol::time_sync::TimeSyncReply;

use super::{ID, device, frame, head_with, hello};

/// Device clock minus host clock.
pub(super) const OFFSET: u64 = 250_000;
/// Device time of the first exchange.
pub(super) const T0: u64 = 1_000_000;
/// The delay of most tests, µs.
pub(super) const DELAY: u32 = 100_000;
pub(super) const S: u32 = samples::SESSION;

/// The host clock at device time `t`.
pub(super) fn host(t: u64) -> u32 {
    (t - OFFSET) as u32
}

pub(super) fn config(delay_us: u32) -> PlayoutConfig {
    PlayoutConfig {
        delay_us,
        late_tolerance_us: 50_000,
        max_ahead_us: 2_000_000,
    }
}

/// A two-channel device holding up to `P` messages, with a playout delay of `delay_us`.
pub(super) fn playout_device<const P: usize>(delay_us: u32) -> Device<64, P> {
    Device::with_playout(head_with(2), DeviceInfo::new(ID), config(delay_us))
        .expect("valid playout")
}

/// Polls at `now` until the device has nothing more to send; returns what it sent.
pub(super) fn drain<const P: usize>(d: &mut Device<64, P>, now: u64) -> Vec<Message> {
    std::iter::from_fn(|| d.poll(now)).collect()
}

/// Answers the TimeSyncRequest the device sends at `now` as a host would over a 100 µs path
/// each way, holding it 50 µs: the sample's offset is exactly [`OFFSET`].
pub(super) fn exchange<const P: usize>(d: &mut Device<64, P>, now: u64) {
    assert!(try_exchange(d, now), "a time-sync request");
}

/// [`exchange`] if the device sends a request at `now`; false if it sends none.
pub(super) fn try_exchange<const P: usize>(d: &mut Device<64, P>, now: u64) -> bool {
    let Some(req) = drain(d, now).into_iter().find_map(|m| match m.body {
        Body::TimeSyncRequest(r) => Some(r),
        _ => None,
    }) else {
        return false;
    };
    let reply = TimeSyncReply {
        device_send_us: req.device_send_us,
        host_receive_us: host(now + 100),
        host_send_us: host(now + 150),
    };
    let header = Header {
        timestamp_us: host(now + 150),
        ..samples::header(0, false)
    };
    let msg = Message::new(header, Body::TimeSyncReply(reply));
    assert_eq!(d.handle(&msg, now + 250), Handled::TimeSync(true));
    true
}

/// A device with a session and a clock mapping, at device time `T0 + 250`.
pub(super) fn synced<const P: usize>(delay_us: u32) -> Device<64, P> {
    let mut d = playout_device::<P>(delay_us);
    assert!(matches!(
        d.handle(&hello(S), T0),
        Handled::Hello {
            new_session: true,
            ..
        }
    ));
    exchange(&mut d, T0);
    let map = d.clock_map(T0 + 250).expect("synchronised");
    assert_eq!(map.offset_us, OFFSET as u32);
    d
}

/// A FapFrame (FAP 3 = `fap3`) numbered `seq`, meant for device time `meant`.
pub(super) fn timed(fap3: i32, seq: u16, meant: u64) -> Message {
    let mut m = frame(Some(fap3), false, seq);
    m.header.timestamp_us = host(meant);
    m
}

pub(super) fn held(h: Handled) -> u64 {
    match h {
        Handled::Held { due_us } => due_us,
        other => panic!("not held: {other:?}"),
    }
}

#[test]
fn frames_are_applied_at_their_due_time_not_on_arrival() {
    let mut d = synced::<8>(DELAY);
    let sent = T0 + 10_000;
    // Sent at `sent`, arriving 3 ms later: due 100 ms after the moment it was meant for.
    let due = held(d.handle(&timed(200, 1, sent), sent + 3_000));
    assert_eq!(due, sent + u64::from(DELAY));
    assert_eq!(d.playout_held(), 1);
    assert_eq!(d.next_playout_due(), Some(due));
    drain(&mut d, due - 1);
    assert_eq!(d.head().last_applied_seq(), None);
    assert_eq!(d.head().counters().frames_received, 0);
    drain(&mut d, due);
    assert_eq!(d.head().last_applied_seq(), Some(1));
    assert_eq!(d.head().held_fap(3), Some(200));
    assert_eq!(d.head().mode(), Mode::Following);
    assert_eq!(d.playout_held(), 0);
    let c = d.playout_counters();
    assert_eq!((c.queued, c.released, c.unsynced), (1, 1, 0));
    // The Telemetry counters count what the head did with the released frame.
    let t = d.telemetry();
    assert_eq!(
        (t.counters.frames_received, t.counters.frames_applied),
        (1, 1)
    );
    assert_eq!(t.last_applied_seq, Some(1));
}

#[test]
fn unsynchronised_frames_are_delayed_from_arrival_and_the_sync_opens_no_gap() {
    // 60 frames/s, each arriving 2 ms after the moment it is meant for; the host answers
    // the device's clock exchanges only from the 20th frame on.
    let mut d = playout_device::<32>(DELAY);
    d.handle(&hello(S), T0);
    let period = 16_667;
    let mut t = T0;
    let (mut unsynced, mut synced) = (0, 0);
    for k in 0..80u16 {
        let meant = T0 + period * u64::from(k);
        let arrival = meant + 2_000;
        while t < arrival {
            if k >= 20 && d.clock_map(t).is_none() {
                try_exchange(&mut d, t);
            } else {
                drain(&mut d, t);
            }
            t += 1_000;
        }
        let had_map = d.clock_map(arrival).is_some();
        let due = held(d.handle(&timed(i32::from(k), k, meant), arrival));
        if had_map {
            // P1 with a mapping: the moment it was meant for, plus the delay.
            assert_eq!(due, meant + u64::from(DELAY), "frame {k}");
            synced += 1;
        } else {
            // P1 without: the delay after its arrival.
            assert_eq!(due, arrival + u64::from(DELAY), "frame {k}");
            unsynced += 1;
        }
    }
    while t < T0 + 79 * period + 150_000 {
        drain(&mut d, t);
        t += 1_000;
    }
    assert!(
        unsynced >= 20 && synced >= 50,
        "{unsynced} unsynced, {synced} synced"
    );
    assert_eq!(d.playout_counters().unsynced, unsynced);
    // The switch to the host's timestamps moved due times 2 ms earlier, no more: every frame
    // applied, and the watchdog (100 ms at 60 frames/s) never fired on the way.
    let c = d.head().counters();
    assert_eq!((c.frames_applied, c.watchdog_trips), (80, 0));
}

#[test]
fn late_frames_within_tolerance_go_at_once_later_ones_are_dropped() {
    let mut d = synced::<8>(DELAY);
    let now = T0 + 500_000;
    // Meant 130 ms ago: due 30 ms ago, within the 50 ms tolerance: applied now.
    assert_eq!(
        d.handle(&timed(1, 1, now - 130_000), now),
        Handled::Frame(ApplyOutcome::Applied)
    );
    // Meant 160 ms ago: due 60 ms ago: dropped, never reaching the head.
    assert_eq!(
        d.handle(&timed(2, 2, now - 160_000), now),
        Handled::PlayoutDropped(PlayoutDrop::Late)
    );
    let p = d.playout_counters();
    assert_eq!((p.late_released, p.late_dropped), (1, 1));
    assert_eq!(d.head().counters().frames_received, 1);
    assert_eq!(d.head().last_applied_seq(), Some(1));
}

#[test]
fn stale_and_duplicate_frames_are_dropped_by_the_buffer() {
    let mut d = synced::<8>(DELAY);
    let now = T0 + 10_000;
    held(d.handle(&timed(10, 10, now), now));
    held(d.handle(&timed(11, 11, now + 10_000), now));
    // The same number as a held frame.
    assert_eq!(
        d.handle(&timed(11, 11, now + 10_000), now + 1_000),
        Handled::PlayoutDropped(PlayoutDrop::Duplicate)
    );
    // An older one than a held frame still waits its turn in order (P2).
    held(d.handle(&timed(9, 9, now - 5_000), now + 2_000));
    drain(&mut d, now + 200_000);
    assert_eq!(d.head().last_applied_seq(), Some(11));
    assert_eq!(d.head().counters().frames_applied, 3);
    // Not newer than the last released: stale.
    for seq in [8, 11] {
        assert_eq!(
            d.handle(&timed(1, seq, now + 150_000), now + 200_000),
            Handled::PlayoutDropped(PlayoutDrop::Stale)
        );
    }
    let p = d.playout_counters();
    assert_eq!((p.duplicates_dropped, p.stale_dropped), (1, 2));
    assert_eq!(d.head().counters().stale_dropped, 0);
}

#[test]
fn a_full_buffer_applies_the_oldest_early_and_loses_nothing() {
    let mut d = synced::<4>(DELAY);
    let now = T0 + 10_000;
    for seq in [10, 12, 14, 16] {
        held(d.handle(&timed(i32::from(seq), seq, now), now));
    }
    // A fifth: frame 10 leaves at once (early), the new one is held.
    held(d.handle(&timed(18, 18, now), now + 1_000));
    assert_eq!(d.head().last_applied_seq(), Some(10));
    assert_eq!(d.playout_held(), 4);
    // When full, a frame older than every held one (and newer than the released one) is
    // itself the oldest of the five: applied at once.
    assert_eq!(
        d.handle(&timed(11, 11, now), now + 2_000),
        Handled::Frame(ApplyOutcome::Applied)
    );
    assert_eq!(d.head().last_applied_seq(), Some(11));
    drain(&mut d, now + u64::from(DELAY));
    assert_eq!(d.head().last_applied_seq(), Some(18));
    assert_eq!(d.head().counters().frames_applied, 6);
    assert_eq!(d.playout_counters().overflow_forced, 2);
}

#[test]
fn a_frame_for_far_ahead_is_pulled_in() {
    let mut d = synced::<4>(DELAY);
    let now = T0 + 10_000;
    // Meant for 10 s from now (a host clock jump): due at most 2 s after arrival (P4).
    assert_eq!(
        held(d.handle(&timed(1, 1, now + 10_000_000), now)),
        now + 2_000_000
    );
    assert_eq!(d.playout_counters().pulled_in, 1);
}

#[test]
fn channel_targets_share_the_buffer_and_its_order() {
    let mut d = synced::<4>(DELAY);
    let now = T0 + 10_000;
    let mut targets = heapless::Vec::new();
    targets.push(1800.0f32).unwrap();
    let mut m = Message::new(
        samples::header(2, false),
        Body::ChannelTargets(ChannelTargets {
            first_channel: 1,
            targets,
        }),
    );
    m.header.timestamp_us = host(now + 5_000);
    held(d.handle(&m, now));
    held(d.handle(&timed(100, 1, now), now));
    drain(&mut d, now + u64::from(DELAY));
    assert_eq!(d.head().last_applied_seq(), Some(1));
    assert_eq!(d.head().channel(1).unwrap().target(), 1501.0);
    drain(&mut d, now + 5_000 + u64::from(DELAY));
    assert_eq!(d.head().last_applied_seq(), Some(2));
    assert_eq!(d.head().channel(1).unwrap().target(), 1800.0);
}

#[test]
fn the_watchdog_counts_from_application_not_arrival() {
    let mut d = synced::<8>(DELAY);
    let start = T0 + 10_000;
    // Five frames 10 ms apart, each arriving at once; then the host falls silent.
    for k in 0..5u16 {
        let meant = start + 10_000 * u64::from(k);
        drain(&mut d, meant);
        held(d.handle(&timed(1, k + 1, meant), meant));
    }
    let last_due = start + 40_000 + u64::from(DELAY);
    // The host streams at 60 frames/s: 3 periods are below 100 ms, the floor.
    let timeout = d.head().watchdog_timeout_us();
    assert_eq!(timeout, 100_000);
    // A timeout after the last arrival the last frame has only just been applied.
    drain(&mut d, start + 40_000 + timeout);
    assert_eq!(d.head().mode(), Mode::Following);
    assert_eq!(d.head().last_applied_seq(), Some(5));
    drain(&mut d, last_due + timeout - 1);
    assert_eq!(d.head().mode(), Mode::Following);
    drain(&mut d, last_due + timeout);
    assert_eq!(d.head().mode(), Mode::Watchdog);
    assert_eq!(d.head().counters().watchdog_trips, 1);
}

#[test]
fn a_restarted_host_without_hello_gets_in_after_one_watchdog_timeout() {
    let mut d = synced::<8>(DELAY);
    let now = T0 + 10_000;
    held(d.handle(&timed(1, 5000, now), now));
    drain(&mut d, now + u64::from(DELAY));
    assert_eq!(d.head().last_applied_seq(), Some(5000));
    // The host restarts (numbers from 0, every 10 ms) and its Hello is lost: its frames
    // are stale until the watchdog trips, 100 ms after the last applied frame.
    let mut t = now + u64::from(DELAY) + 10_000;
    let mut seq = 0;
    let mut dropped = 0;
    while d.head().last_applied_seq().is_none_or(|s| s >= 5000) {
        match d.handle(&timed(2, seq, t), t) {
            Handled::PlayoutDropped(PlayoutDrop::Stale) => dropped += 1,
            Handled::Held { .. } => {}
            other => panic!("{other:?}"),
        }
        drain(&mut d, t);
        seq += 1;
        t += 10_000;
        assert!(t < now + 1_000_000, "locked out");
    }
    assert_eq!(d.head().counters().watchdog_trips, 1);
    // Those sent between the last application and the trip 100 ms later: 9.
    assert_eq!(dropped, 9);
}

/// §11.2 P6.2 and P6.3 for go to neutral: carried out, it drops what is held (counted in
/// `cleared`); while parked, stream messages bypass the buffer and reach the core at once,
/// which counts and ignores them.
#[test]
fn go_to_neutral_clears_the_buffer_and_parked_frames_bypass_it() {
    let mut d = synced::<8>(DELAY);
    let now = T0 + 10_000;
    for seq in 1..=3 {
        held(d.handle(&timed(1, seq, now), now));
    }
    let neutral = samples::command(CommandKind::GoNeutral, 1);
    d.handle(&neutral, now + 1_000);
    assert_eq!(d.head().mode(), Mode::Parked);
    assert_eq!(d.playout_held(), 0);
    assert_eq!(d.playout_counters().cleared, 3);
    assert_eq!(
        d.handle(&timed(1, 4, now), now + 2_000),
        Handled::Frame(ApplyOutcome::Parked)
    );
    assert_eq!(d.playout_held(), 0, "a parked frame was held");
    assert_eq!(d.head().counters().ignored_parked, 1);
}

#[test]
fn emergency_stop_resume_and_a_new_session_clear_the_buffer() {
    let mut d = synced::<8>(DELAY);
    let now = T0 + 10_000;
    for seq in 1..=3 {
        held(d.handle(&timed(1, seq, now), now));
    }
    let stop = samples::command(CommandKind::EmergencyStop, 1);
    d.handle(&stop, now + 1_000);
    assert_eq!(d.playout_held(), 0);
    assert_eq!(d.playout_counters().cleared, 3);
    // During the stop frames go to the head at once, which counts and ignores them.
    assert_eq!(
        d.handle(&timed(1, 4, now), now + 2_000),
        Handled::Frame(ApplyOutcome::EmergencyStopped)
    );
    assert_eq!(d.head().counters().ignored_estop, 1);
    let resume = samples::command(
        CommandKind::Resume {
            stop_id: d.stop_id(),
        },
        2,
    );
    d.handle(&resume, now + 3_000);
    assert_eq!(d.head().mode(), Mode::Following);
    // Resume keeps the stream's order (PROTOCOL.md §13.6): the next newer number is held.
    held(d.handle(&timed(1, 5, now + 3_000), now + 3_000));
    // A Hello of the same session (a retry) clears nothing.
    d.handle(&hello(S), now + 4_000);
    assert_eq!(d.playout_held(), 1);
    assert!(d.clock_map(now + 4_000).is_some());
    // A new session: the buffer and the clock samples go (the host's clock restarted).
    d.handle(&hello(S + 1), now + 5_000);
    assert_eq!(d.playout_held(), 0);
    assert_eq!(d.playout_counters().cleared, 4);
    assert!(d.clock_map(now + 5_000).is_none());
    assert!(
        drain(&mut d, now + 5_000)
            .iter()
            .any(|m| matches!(m.body, Body::TimeSyncRequest(_))),
        "a new exchange starts at once"
    );
    // Go to neutral clears it too.
    held(d.handle(&timed(1, 9, now + 5_000), now + 6_000));
    let park = Message::new(
        samples::header(1, false),
        Body::Command(fapstream_protocol::message::Command::new(
            CommandKind::GoNeutral,
            S + 1,
        )),
    );
    d.handle(&park, now + 7_000);
    assert_eq!(d.head().mode(), Mode::Parked);
    assert_eq!(d.playout_held(), 0);
}

#[test]
fn the_hello_announces_the_delay_in_force() {
    let mut d = playout_device::<4>(DELAY);
    let h = d.hello();
    assert_eq!(h.playout_delay_ms, 100);
    let both = capabilities::PLAYOUT | capabilities::TIME_SYNC;
    assert_eq!(h.capabilities & both, both);
    d.set_playout(config(100_500)).unwrap();
    assert_eq!(d.hello().playout_delay_ms, 101);
    // Off again: on arrival, delay 0, no playout bit.
    d.set_playout(config(0)).unwrap();
    assert_eq!(d.playout(), None);
    let h = d.hello();
    assert_eq!(
        (h.playout_delay_ms, h.capabilities & capabilities::PLAYOUT),
        (0, 0)
    );
    assert_eq!(
        d.handle(&timed(1, 1, T0), T0),
        Handled::Frame(ApplyOutcome::Applied)
    );
    // The default device announces none.
    assert_eq!(device().hello().playout_delay_ms, 0);
}

#[test]
fn impossible_playout_configurations_are_refused() {
    let mut none = device();
    assert_eq!(
        none.set_playout(config(DELAY)),
        Err(PlayoutError::NoCapacity)
    );
    assert_eq!(none.set_playout(config(0)), Ok(()));
    let built = Device::<64, 0>::with_playout(head_with(2), DeviceInfo::new(ID), config(DELAY));
    assert_eq!(built.err(), Some(PlayoutError::NoCapacity));
    let mut d = playout_device::<4>(DELAY);
    let long = MAX_PLAYOUT_DELAY_US + 1;
    let e = d
        .set_playout(PlayoutConfig {
            max_ahead_us: u32::MAX,
            ..config(long)
        })
        .unwrap_err();
    assert_eq!(e, PlayoutError::DelayTooLong { delay_us: long });
    let e = d
        .set_playout(PlayoutConfig {
            max_ahead_us: 50_000,
            ..config(DELAY)
        })
        .unwrap_err();
    assert!(matches!(e, PlayoutError::MaxAheadBelowDelay { .. }));
    assert!(e.to_string().contains("below the delay"));
    // The refused settings changed nothing.
    assert_eq!(d.playout(), Some(config(DELAY)));
}

#[test]
fn clock_exchanges_run_every_100_ms_until_four_samples_then_every_second() {
    let mut d = playout_device::<4>(DELAY);
    d.handle(&hello(S), T0);
    let mut requests = Vec::new();
    let mut t = T0;
    while t < T0 + 3_000_000 {
        for m in drain(&mut d, t) {
            if let Body::TimeSyncRequest(r) = m.body {
                requests.push(t);
                let reply = TimeSyncReply {
                    device_send_us: r.device_send_us,
                    host_receive_us: host(t + 100),
                    host_send_us: host(t + 150),
                };
                let msg = Message::new(samples::header(0, false), Body::TimeSyncReply(reply));
                assert_eq!(d.handle(&msg, t + 250), Handled::TimeSync(true));
            }
        }
        t += 1_000;
    }
    let gaps: Vec<u64> = requests.windows(2).map(|w| w[1] - w[0]).collect();
    assert_eq!(gaps[..3], [TIME_SYNC_FAST_INTERVAL_US; 3]);
    assert!(
        gaps[3..].iter().all(|&g| g == TIME_SYNC_INTERVAL_US),
        "{gaps:?}"
    );
}
