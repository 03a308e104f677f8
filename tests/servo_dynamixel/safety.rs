//! The operator's and the process's safety paths through the real binary on the emulated
//! Dynamixel bus: Ctrl-C sends every servo to neutral and only then switches its torque off;
//! `estop` over `--control` freezes every servo where it is with torque on, and the stop
//! latches through the end of the run (the servos hold, nothing goes limp); after `resume`,
//! `neutral` ramps home; a performer that stops mid-run behind `fapstream relay` (the
//! process alive) brings every servo to neutral, torque kept.

use std::time::Duration;

use crate::cli_support::{Running, fapstream_ok, perform_smile, relay_with_performer, wait_for};
use crate::stream::{address, assert_neutral_then_torque_off, bus, channels};
use fapstream::sim::emulators::dynamixel::{DynamixelBus as Emulator, Event};

/// The latest goal of each channel's servo, channel order (`None` before its first).
fn latest_goals(emu: &Emulator) -> Vec<Option<i32>> {
    let st = emu.state();
    channels()
        .iter()
        .map(|&(id, ..)| {
            st.events.iter().rev().find_map(|(_, e)| match e {
                Event::Goal { id: i, goal } if *i == id => Some(*goal),
                _ => None,
            })
        })
        .collect()
}

/// The largest distance of a latest goal from its neutral, ticks.
fn off_neutral(emu: &Emulator) -> i32 {
    latest_goals(emu)
        .iter()
        .zip(channels())
        .map(|(g, (_, _, n, _))| g.map_or(0, |g| (g - n).abs()))
        .max()
        .unwrap_or(0)
}

fn start(to: &str, control: Option<&str>) -> Running {
    let mut extra = vec!["--fps", "100", "--json"];
    if let Some(c) = control {
        extra.extend(["--control", c]);
    }
    perform_smile(to, &extra)
}

#[test]
fn ctrl_c_sends_every_servo_to_neutral_before_torque_off() {
    let emu = bus(None);
    let run = start(&address(&emu), None);
    if !wait_for(Duration::from_secs(120), || off_neutral(&emu) >= 30) {
        panic!("the servos never moved: {}", run.interrupt().stderr);
    }
    let out = run.interrupt();
    assert!(out.status.success(), "{}", out.stderr);
    let s: serde_json::Value = serde_json::from_str(&out.stdout).expect("JSON summary");
    assert_eq!(
        s["sinks"][0]["head"]["neutral_at_shutdown"], true,
        "{}",
        s["sinks"][0]
    );
    let st = emu.state();
    for (id, _, neutral, _) in channels() {
        assert_neutral_then_torque_off(&st, id, neutral);
    }
}

#[test]
fn estop_freezes_every_servo_with_torque_on_and_latches_then_neutral_ramps_home() {
    let emu = bus(None);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .unwrap()
        .port();
    let control = format!("127.0.0.1:{port}");
    let run = start(&address(&emu), Some(&control));
    if !wait_for(Duration::from_secs(120), || off_neutral(&emu) >= 30) {
        panic!("the servos never moved: {}", run.interrupt().stderr);
    }
    fapstream_ok(&["control", "estop", "--control", &control]);
    std::thread::sleep(Duration::from_millis(100));
    let frozen = latest_goals(&emu);
    let settled = emu.state().events.len();
    assert!(
        off_neutral(&emu) >= 10,
        "the stop came too late: {frozen:?}"
    );
    // Past the watchdog (100 ms): nothing moves, torque stays on, and a neutral does not
    // release the stop.
    std::thread::sleep(Duration::from_millis(600));
    fapstream_ok(&["control", "neutral", "--control", &control]);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(latest_goals(&emu), frozen, "a servo moved under the stop");
    {
        let st = emu.state();
        assert!(
            !st.events[settled..]
                .iter()
                .any(|(_, e)| matches!(e, Event::Torque { on: false, .. })),
            "torque released under the stop"
        );
        assert!(
            channels()
                .iter()
                .all(|&(id, ..)| st.servo(id).is_some_and(|s| s.torque()))
        );
    }
    fapstream_ok(&["control", "resume", "--control", &control]);
    fapstream_ok(&["control", "neutral", "--control", &control]);
    assert!(
        wait_for(Duration::from_secs(5), || off_neutral(&emu) == 0),
        "not at neutral: {:?}",
        latest_goals(&emu)
    );
    let out = run.interrupt();
    assert!(out.status.success(), "{}", out.stderr);
    let st = emu.state();
    for (id, _, neutral, _) in channels() {
        assert_neutral_then_torque_off(&st, id, neutral);
    }
}

#[test]
fn a_performer_that_stops_mid_run_behind_a_relay_brings_every_servo_to_neutral() {
    let emu = bus(None);
    let (relay, performer) = relay_with_performer(&address(&emu));
    if !wait_for(Duration::from_secs(120), || off_neutral(&emu) >= 30) {
        panic!("the servos never moved: {}", relay.interrupt().stderr);
    }
    // The performer dies (no goodbye); the relay lives on.
    // SAFETY: signalling our own child, which has not been waited for yet.
    unsafe { libc::kill(performer.pid() as i32, libc::SIGKILL) };
    let stopped = emu.state().events.len();
    assert!(
        wait_for(Duration::from_secs(5), || off_neutral(&emu) == 0),
        "not at neutral after the performer stopped: {:?}",
        latest_goals(&emu)
    );
    std::thread::sleep(Duration::from_millis(500));
    {
        // At neutral with torque on, the host still writing (no Bus Watchdog fired).
        let st = emu.state();
        assert!(
            channels()
                .iter()
                .all(|&(id, ..)| st.servo(id).is_some_and(|s| s.torque()))
        );
        assert!(!st.events[stopped..].iter().any(|(_, e)| matches!(
            e,
            Event::WatchdogFired { .. } | Event::Torque { on: false, .. }
        )));
    }
    assert_eq!(off_neutral(&emu), 0);
    drop(performer);
    let out = relay.interrupt();
    let s: serde_json::Value = serde_json::from_str(&out.stdout).expect("JSON summary");
    assert!(
        s["source"]["watchdog_neutral"].as_u64().unwrap_or(0) >= 1,
        "{}",
        s["source"]
    );
    let st = emu.state();
    for (id, _, neutral, _) in channels() {
        assert_neutral_then_torque_off(&st, id, neutral);
    }
}
