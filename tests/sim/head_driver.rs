//! The host-side head (`fapstream::head`) with a test servo driver that records what it was
//! told, run as a sink of a real stream (worker thread, channel, commands, shutdown): the
//! same `HostHead` the simulated head runs on.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use fapstream::fap::FapValues;
use fapstream::head::{
    Capabilities, DriverError, Feedback, HeadDriver, HeadMonitor, HeadSettings, HeadSink, HostHead,
    Profile,
};
use fapstream::sim::head::{SimHead, SimServos, sim_identity};
use fapstream::sim::link::Transport;
use fapstream::sink::{HeadCommand, OutFrame, SinkHandle, StreamInfo};
use fapstream_protocol::message::Message;

use crate::common::head;

/// What the test driver was told, in order.
#[derive(Clone, Debug, PartialEq)]
enum Told {
    Write { at_us: u64, targets: Vec<f32> },
    Torque(bool),
}

/// A servo controller double: records every call; reads back what it was last told.
#[derive(Clone, Default)]
struct Recorder {
    log: Arc<Mutex<Vec<Told>>>,
    last: Vec<f32>,
}

impl Recorder {
    fn told(&self) -> Vec<Told> {
        self.log.lock().unwrap().clone()
    }

    fn writes(&self) -> Vec<(u64, Vec<f32>)> {
        self.told()
            .into_iter()
            .filter_map(|t| match t {
                Told::Write { at_us, targets } => Some((at_us, targets)),
                Told::Torque(_) => None,
            })
            .collect()
    }
}

impl HeadDriver for Recorder {
    fn describe(&self) -> &str {
        "recording test driver"
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            reads_positions: true,
            torque_control: true,
            own_failsafe: false,
        }
    }

    fn write(&mut self, targets: &[f32], now_us: u64) -> Result<(), DriverError> {
        self.last = targets.to_vec();
        self.log.lock().unwrap().push(Told::Write {
            at_us: now_us,
            targets: targets.to_vec(),
        });
        Ok(())
    }

    fn read(&mut self, _now_us: u64, feedback: &mut Feedback) -> Result<(), DriverError> {
        feedback.actual.copy_from_slice(&self.last);
        Ok(())
    }

    fn set_torque(&mut self, engaged: bool) -> Result<(), DriverError> {
        self.log.lock().unwrap().push(Told::Torque(engaged));
        Ok(())
    }
}

fn settings(profile: &Profile, period_us: u64) -> HeadSettings {
    HeadSettings {
        identity: sim_identity(profile),
        links: 0,
        period_us,
        options: Default::default(),
    }
}

/// head3 (watchdog 150 ms) over a recorder, as a sink at 100 Hz.
fn start() -> (
    Recorder,
    HeadMonitor,
    SinkHandle,
    crossbeam_channel::Sender<OutFrame>,
) {
    let profile = head("head3.toml");
    let recorder = Recorder::default();
    let host = HostHead::new(
        profile.clone(),
        recorder.clone(),
        settings(&profile, 10_000),
    )
    .expect("head3 builds");
    let sink = HeadSink::new("test-head", host);
    let monitor = sink.monitor();
    let (tx, rx) = crossbeam_channel::bounded(16);
    let stream = StreamInfo {
        rate_hz: 100.0,
        name: "test".into(),
        origin: Instant::now(),
    };
    let handle = fapstream::sink::spawn(Box::new(sink), rx, stream).expect("the sink opens");
    (recorder, monitor, handle, tx)
}

fn jaw_open(units: i32) -> FapValues {
    let mut v = FapValues::default();
    v.set(3, units);
    v
}

/// Streams `frames` frames of `values` at 100 Hz.
fn stream(tx: &crossbeam_channel::Sender<OutFrame>, values: FapValues, frames: u64) {
    for tick in 0..frames {
        tx.send(OutFrame::new(values, tick, tick * 10_000)).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits (bounded) until `check` holds for the monitor's report.
fn wait_for(monitor: &HeadMonitor, check: impl Fn(&fapstream::head::HeadReport) -> bool) -> bool {
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if check(&monitor.report()) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

#[test]
fn the_driver_is_told_calibrated_slew_limited_targets_then_neutral_then_torque_off() {
    let (recorder, monitor, handle, tx) = start();
    let profile = head("head3.toml");
    let jaw = &profile.channels[0].config;
    // 300 MNS units of open_jaw at gain 2.0 asks for 1800 us: the top of the jaw's travel.
    stream(&tx, jaw_open(300), 60);
    assert!(
        wait_for(&monitor, |r| r.frames_applied >= 50),
        "{:?}",
        monitor.report()
    );
    let stats = handle.shutdown();
    let report = monitor.report();
    let told = recorder.told();
    assert_eq!(told.first(), Some(&Told::Torque(true)), "torque first");
    assert_eq!(
        told.last(),
        Some(&Told::Torque(false)),
        "torque released last"
    );
    let writes = recorder.writes();
    let top = writes.iter().map(|(_, t)| t[0]).fold(f32::MIN, f32::max);
    assert!(
        (top - jaw.range.max).abs() < 1.0,
        "the jaw reached its travel's top: {top}"
    );
    assert!(
        writes
            .iter()
            .all(|(_, t)| t[0] >= jaw.range.min && t[0] <= jaw.range.max)
    );
    // Between two writes the jaw never moved faster than its slew limit.
    for pair in writes.windows(2) {
        let ((t0, a), (t1, b)) = (&pair[0], &pair[1]);
        let dt = (t1 - t0) as f32 * 1e-6;
        assert!(
            (b[0] - a[0]).abs() <= jaw.limits.max_velocity * dt + 0.5,
            "{} -> {} in {dt} s",
            a[0],
            b[0]
        );
    }
    // The last write before torque went off had every channel at neutral.
    let neutrals = profile.neutrals();
    let (_, last) = writes.last().unwrap();
    for (x, n) in last.iter().zip(&neutrals) {
        assert!((x - n).abs() <= 1.0, "{last:?} vs neutral {neutrals:?}");
    }
    assert_eq!(report.neutral_at_shutdown, Some(true));
    assert!(!report.counters.torque_engaged);
    assert!(stats.frames_in >= 60 && stats.sent >= 50, "{stats:?}");
    // The device said what it is, as a link's device would.
    let device = stats.device.expect("device info");
    assert_eq!(
        usize::from(device.hello.expect("its Hello").channel_count),
        profile.channels.len()
    );
}

#[test]
fn the_watchdog_sends_every_channel_to_neutral_when_the_stream_stops() {
    let (recorder, monitor, handle, tx) = start();
    stream(&tx, jaw_open(300), 30);
    assert!(
        wait_for(&monitor, |r| r.commanded[0] > 1500.0),
        "the jaw opened"
    );
    // No more frames, but the sink stays open: only the head's watchdog (150 ms) acts.
    assert!(
        wait_for(&monitor, |r| r.watchdog_trips >= 1
            && (r.commanded[0] - 1200.0).abs() < 1.0),
        "{:?}",
        monitor.report()
    );
    let writes = recorder.writes();
    let (_, last) = writes.last().unwrap();
    assert!(
        (last[0] - 1200.0).abs() < 1.0,
        "driver told neutral: {last:?}"
    );
    assert!(
        !recorder.told().contains(&Told::Torque(false)),
        "torque kept while running"
    );
    drop(tx);
    handle.shutdown();
}

#[test]
fn an_emergency_stop_freezes_the_channels_with_torque_kept() {
    let (recorder, monitor, handle, tx) = start();
    stream(&tx, jaw_open(300), 8);
    handle.command(HeadCommand::EmergencyStop).unwrap();
    assert!(
        wait_for(&monitor, |r| r.mode == 4),
        "{:?}",
        monitor.report()
    );
    let frozen = monitor.report().commanded[0];
    stream(&tx, jaw_open(300), 20);
    let after = monitor.report();
    assert_eq!(after.mode, 4);
    assert!(
        (after.commanded[0] - frozen).abs() < 1e-3,
        "{frozen} -> {after:?}"
    );
    assert!(after.frames_refused >= 15, "{after:?}");
    // At shutdown the stop still holds: the head cannot reach neutral, so torque stays on.
    let stats = handle.shutdown();
    assert!(!recorder.told().contains(&Told::Torque(false)));
    assert_eq!(monitor.report().neutral_at_shutdown, Some(false));
    assert!(stats.last_error.unwrap_or_default().contains("torque kept"));
}

#[test]
fn the_simulated_head_and_a_test_driver_share_the_host_side_head() {
    let profile = head("head3.toml");
    let step = fapstream::sim::head::SERVO_STEP_US;
    // The simulated head is a HostHead over simulated servos.
    let sim = SimHead::new(profile.clone(), Transport::Datagram { bitrate: None }).unwrap();
    let _: &HostHead<SimServos> = sim.host();
    let mut simulated = HostHead::new(
        profile.clone(),
        SimServos::new(&profile),
        settings(&profile, step),
    )
    .unwrap();
    let recorder = Recorder::default();
    let mut recorded =
        HostHead::new(profile.clone(), recorder.clone(), settings(&profile, step)).unwrap();
    let mut replies: Vec<Message> = Vec::new();
    let mut lagged = false;
    for i in 0..60u64 {
        let t = i * 10_000;
        let v = jaw_open((i as i32 * 10).min(300));
        simulated.apply_frame(i as u16 + 1, &v, t, &mut replies);
        recorded.apply_frame(i as u16 + 1, &v, t, &mut replies);
        let a: Vec<f32> = simulated.commanded().collect();
        let b: Vec<f32> = recorded.commanded().collect();
        assert_eq!(a, b, "the same core commands the same at {t} us");
        // The recorder was told exactly that; the simulated servo follows behind it.
        assert_eq!(recorder.writes().last().unwrap().1, b);
        lagged |= simulated.feedback().actual[0] < a[0] - 5.0;
    }
    assert!(lagged, "the simulated servo lags the command");
    assert_eq!(simulated.counters().ticks, recorded.counters().ticks);
    assert!(
        recorded.counters().ticks >= 590,
        "{:?}",
        recorded.counters()
    );
}

#[test]
fn the_stream_rate_sets_the_default_watchdog_timeout() {
    // demo6 gives no fixed timeout: the protocol's rule, max(3 frame periods, 100 ms).
    let profile = head("demo6.toml");
    let mut host = HostHead::new(
        profile.clone(),
        Recorder::default(),
        settings(&profile, 10_000),
    )
    .unwrap();
    host.set_stream_rate_hz(10.0);
    assert_eq!(host.core().watchdog_timeout_us(), 300_000);
    host.set_stream_rate_hz(100.0);
    assert_eq!(host.core().watchdog_timeout_us(), 100_000);
}
