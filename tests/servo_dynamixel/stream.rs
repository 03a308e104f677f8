//! `fapstream stream --to dynamixel:///dev/pts/N?...` (the real binary) against the emulated
//! bus: the smile within the limits, neutral then torque off at the end, the Bus Watchdog
//! firing after `kill -9`, a missing id, a hardware error in the summary.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fapstream::head::Profile;

use crate::cli_support::fapstream;
use fapstream::sim::emulators::dynamixel::{
    BUS_WATCHDOG, DynamixelBus as Emulator, Event, GOAL_POSITION, PRESENT_POSITION, Servo, State,
};

fn profile_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/heads/head12-dynamixel.toml")
}

fn profile() -> Profile {
    Profile::load(&profile_path(), &fapstream::fap::number_by_name).unwrap()
}

/// (id, min, neutral, max) of each channel.
pub(crate) fn channels() -> Vec<(u8, i32, i32, i32)> {
    profile()
        .channels
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let r = c.config.range;
            (i as u8 + 1, r.min as i32, r.neutral as i32, r.max as i32)
        })
        .collect()
}

/// The emulated bus of the example profile: ids 1..=12 except `missing`, each servo resting
/// 60 ticks off its neutral, its own position limits 0..=4095.
pub(crate) fn bus(missing: Option<u8>) -> Emulator {
    let servos = channels()
        .into_iter()
        .filter(|(id, ..)| Some(*id) != missing)
        .map(|(id, _, n, _)| Servo::new(id, if id >= 11 { 1020 } else { 1200 }, n + 60, 0, 4095))
        .collect();
    Emulator::start(servos).expect("a pseudo-terminal pair for the emulated bus")
}

pub(crate) fn address(emu: &Emulator) -> String {
    format!(
        "dynamixel://{}?baud=1000000&profile={}",
        emu.slave.display(),
        profile_path().display()
    )
}

/// `args` as the `&str`s `fapstream` takes.
fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// The stream every run here makes (a smile at 100 Hz for `duration`, JSON summary).
fn stream_args(to: &str, duration: &str) -> Vec<String> {
    crate::cli_support::smile_args(&[to], duration)
}

#[test]
fn the_smile_moves_the_servos_within_their_limits_then_neutral_then_torque_off() {
    let emu = bus(None);
    let to = address(&emu);
    let out = fapstream(&strs(&stream_args(&to, "3s")));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON summary");
    let sink = &s["sinks"][0];
    let head = &sink["head"];
    assert_eq!(head["neutral_at_shutdown"], true, "{sink}");
    assert!(
        head["channel_faults"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f == 0),
        "{head}"
    );
    assert_eq!(sink["errors"], 0, "{sink}");

    let st = emu.state();
    assert_eq!(st.bad_crc, 0);
    // Sync Write every tick, Sync Read of Present Position as well.
    assert!(st.instructions[&0x83] > 200, "{:?}", st.instructions);
    assert!(st.instructions[&0x82] > 50, "{:?}", st.instructions);
    for (id, min, neutral, max) in channels() {
        let goals: Vec<i32> = st
            .events
            .iter()
            .filter_map(|(_, e)| match e {
                Event::Goal { id: i, goal } if *i == id => Some(*goal),
                _ => None,
            })
            .collect();
        assert!(goals.len() > 200, "id {id}: {} goals", goals.len());
        assert!(
            goals.iter().all(|g| (min..=max).contains(g)),
            "id {id}: a goal outside {min}..={max}"
        );
        assert_neutral_then_torque_off(&st, id, neutral);
    }
    // The smile raises and stretches the lip corners (channel 2) well off neutral.
    let (_, _, neutral, _) = channels()[1];
    let furthest = st
        .events
        .iter()
        .filter_map(|(_, e)| match e {
            Event::Goal { id: 2, goal } => Some((goal - neutral).abs()),
            _ => None,
        })
        .max()
        .unwrap();
    assert!(furthest > 30, "lip corners moved only {furthest} ticks");
    assert!(
        !st.events
            .iter()
            .any(|(_, e)| matches!(e, Event::WatchdogFired { .. })),
        "a Bus Watchdog fired while the host was running"
    );
}

/// The last goal of `id` is `neutral`; torque went off once, at neutral, after every goal.
pub(crate) fn assert_neutral_then_torque_off(st: &State, id: u8, neutral: i32) {
    let last_goal = st
        .events
        .iter()
        .rposition(|(_, e)| matches!(e, Event::Goal { id: i, .. } if *i == id))
        .unwrap_or_else(|| panic!("id {id}: no goal"));
    assert!(
        matches!(st.events[last_goal].1, Event::Goal { goal, .. } if goal == neutral),
        "id {id}: last goal {:?}, neutral {neutral}",
        st.events[last_goal].1
    );
    let off = st
        .events
        .iter()
        .position(|(_, e)| matches!(e, Event::Torque { id: i, on: false, .. } if *i == id))
        .unwrap_or_else(|| panic!("id {id}: torque never released"));
    assert!(off > last_goal, "id {id}: torque off before the last goal");
    match &st.events[off].1 {
        Event::Torque { present, .. } => {
            assert!(
                (present - neutral).abs() <= 1,
                "id {id}: released at {present}"
            )
        }
        _ => unreachable!(),
    }
    assert_eq!(
        st.servo(id).and_then(|s| s.i32_at(PRESENT_POSITION)),
        Some(neutral)
    );
}

#[test]
fn after_kill_9_every_servos_bus_watchdog_stops_it() {
    let emu = bus(None);
    let to = address(&emu);
    let mut child = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(stream_args(&to, "60s"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let goals = |emu: &Emulator| {
        emu.state()
            .events
            .iter()
            .filter(|(_, e)| matches!(e, Event::Goal { .. }))
            .count()
    };
    while goals(&emu) < 12 * 100 {
        assert!(
            started.elapsed() < Duration::from_secs(90),
            "no goals written"
        );
        assert!(child.try_wait().unwrap().is_none(), "fapstream exited");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL: no neutral, no torque off
    let killed = Instant::now();
    child.wait().unwrap();
    let fired = |emu: &Emulator| {
        emu.state()
            .events
            .iter()
            .filter(|(_, e)| matches!(e, Event::WatchdogFired { .. }))
            .count()
    };
    while fired(&emu) < 12 && killed.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let st = emu.state();
    for (id, ..) in channels() {
        let (at, silent) = st
            .events
            .iter()
            .find_map(|(t, e)| match e {
                Event::WatchdogFired { id: i, silent } if *i == id => Some((*t, *silent)),
                _ => None,
            })
            .unwrap_or_else(|| panic!("id {id}: its Bus Watchdog did not fire"));
        // 200 ms in the profile (10 units of 20 ms); the emulator checks every ms or so.
        assert!(
            silent >= Duration::from_millis(200),
            "id {id}: after {silent:?}"
        );
        assert!(
            at.duration_since(killed) < Duration::from_secs(1),
            "id {id}"
        );
        let s = st.servo(id).expect("every id is on the bus");
        // Stopped where it was, torque still on (it holds), the register reads -1.
        assert!(s.torque(), "id {id}");
        assert_eq!(s.table[BUS_WATCHDOG], 0xFF, "id {id}");
        assert_eq!(
            s.i32_at(GOAL_POSITION),
            s.i32_at(PRESENT_POSITION),
            "id {id}"
        );
    }
}

#[test]
fn a_missing_servo_id_is_a_clear_error() {
    let emu = bus(Some(12));
    let to = address(&emu);
    let out = fapstream(&strs(&stream_args(&to, "1s")));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("no servo answered a ping for id 12 (channel neck_tilt)"),
        "{err}"
    );
    // Nothing was moved.
    assert!(
        !emu.state()
            .events
            .iter()
            .any(|(_, e)| matches!(e, Event::Goal { .. } | Event::Torque { .. })),
    );
}

#[test]
fn a_hardware_error_reaches_the_summary() {
    let emu = bus(None);
    let to = address(&emu);
    let child = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(stream_args(&to, "4s"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !emu
        .state()
        .events
        .iter()
        .any(|(_, e)| matches!(e, Event::Goal { id: 5, .. }))
    {
        assert!(
            started.elapsed() < Duration::from_secs(90),
            "no goals written"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Overload on the inner right brow (channel 4, id 5).
    emu.state()
        .servo_mut(5)
        .expect("id 5 is on the bus")
        .raise_hardware_error(0x20);
    let out = child.wait_with_output().unwrap();
    let s: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|_| panic!("{}", String::from_utf8_lossy(&out.stderr)));
    let sink = &s["sinks"][0];
    let faults = sink["head"]["channel_faults"].as_array().unwrap();
    let f = faults[4].as_u64().unwrap();
    assert_eq!(f & 0xFF, 0x20, "{sink}");
    assert!(
        faults.iter().enumerate().all(|(i, f)| i == 4 || f == 0),
        "{sink}"
    );
    let text = serde_json::to_string(sink).unwrap();
    assert!(
        text.contains("id 5 (channel brow_inner_right): hardware error 0x20 (overload)"),
        "{text}"
    );
    assert!(sink["errors"].as_u64().unwrap() >= 1, "{sink}");
    // A servo's fault fails the run, named.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "a hardware error left the exit code at 0"
    );
    assert!(err.contains("channel faults (channel 4: 0x"), "{err}");
}
