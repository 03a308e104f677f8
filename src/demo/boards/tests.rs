//! The boards' checks on hand-made records: what passes, and each reason to fail.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::*;
use crate::engine::EngineStatus;
use crate::sim::emulators::dynamixel::{Event, State};
use crate::sim::emulators::maestro::{Board, ERR_PROTOCOL, TargetEvent};

fn profile(text: &str) -> BoardProfile {
    BoardProfile {
        file: PathBuf::from("p.toml"),
        profile: Profile::parse(text, "p.toml", &crate::fap::number_by_name).unwrap(),
    }
}

/// A Maestro record in which the host moved every channel 10 µs off neutral, back to
/// neutral, then released it.
fn maestro() -> MaestroRecord {
    let profile = profile(MAESTRO_PROFILE);
    let mut board = Board::default();
    for (ch, c) in profile.profile.channels.iter().enumerate() {
        let n = (c.config.range.neutral * 4.0) as u16;
        for (k, target) in [n + 40, n, 0].into_iter().enumerate() {
            board.history.push(TargetEvent {
                at: Duration::from_millis(10 * k as u64 + 1),
                channel: ch,
                target,
                by_board: false,
            });
        }
        board.targets.push(0);
    }
    MaestroRecord {
        address: "maestro://pty".into(),
        pty: "pty".into(),
        channels: (0..profile.profile.channels.len()).collect(),
        profile,
        board,
        file: PathBuf::from("m.csv"),
    }
}

/// A bus record in which every servo took torque, a goal 10 ticks off neutral, neutral,
/// then lost torque.
fn bus() -> BusRecord {
    let profile = profile(DYNAMIXEL_PROFILE);
    let origin = Instant::now();
    let mut state = State::default();
    for (i, c) in profile.profile.channels.iter().enumerate() {
        let (id, n) = (i as u8 + 1, c.config.range.neutral as i32);
        state.servos.push(Servo::new(id, XL330_M288, n, 0, 4095));
        for e in [
            Event::Torque {
                id,
                on: true,
                present: n,
            },
            Event::Goal { id, goal: n + 10 },
            Event::Goal { id, goal: n },
            Event::Torque {
                id,
                on: false,
                present: n,
            },
        ] {
            state.events.push((origin, e));
        }
    }
    BusRecord {
        address: "dynamixel://pty".into(),
        pty: "pty".into(),
        ids: (1..=state.servos.len() as u8).collect(),
        profile,
        state,
        origin,
        file: PathBuf::from("d.csv"),
    }
}

fn failure(r: Result<String, DemoError>) -> String {
    match r {
        Ok(line) => panic!("passed: {line}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn boards_that_did_what_was_asked_pass_saying_what_they_took() {
    let status = EngineStatus::default();
    let line = maestro().line(&status).unwrap();
    assert!(
        line.contains("took 36 targets, 12 of 12 channels moved"),
        "{line}"
    );
    let line = bus().line(&status).unwrap();
    assert!(
        line.contains("took 24 Goal Positions, 12 of 12 servos moved"),
        "{line}"
    );
}

#[test]
fn a_maestro_that_took_nothing_overstepped_or_raised_errors_fails_saying_why() {
    let status = EngineStatus::default();
    let mut m = maestro();
    m.board.history.clear();
    assert!(failure(m.line(&status)).contains("took no targets"));
    let mut m = maestro();
    m.board.history[0].target = 4 * 2500;
    assert!(failure(m.line(&status)).contains("2500 µs, outside the profile's"));
    let mut m = maestro();
    m.board.errors_ever = ERR_PROTOCOL;
    assert!(failure(m.line(&status)).contains("error bits 0x0010"));
    let mut m = maestro();
    m.board.timeouts.push(Duration::from_millis(5));
    assert!(failure(m.line(&status)).contains("serial timeout fired"));
    let mut m = maestro();
    m.board
        .history
        .retain(|e| !(e.channel == 3 && e.target == 0));
    assert!(failure(m.line(&status)).contains("did not end at neutral"));
}

#[test]
fn a_dynamixel_chain_that_took_nothing_faulted_or_kept_torque_fails_saying_why() {
    let status = EngineStatus::default();
    let mut b = bus();
    b.state
        .events
        .retain(|(_, e)| !matches!(e, Event::Goal { .. }));
    assert!(failure(b.line(&status)).contains("took no Goal Position"));
    let mut b = bus();
    if let Some(s) = b.state.servo_mut(4) {
        s.raise_hardware_error(0x20);
    }
    assert!(failure(b.line(&status)).contains("hardware error 0x20"));
    let mut b = bus();
    b.state.events.retain(|(_, e)| {
        !matches!(
            e,
            Event::Torque {
                id: 7,
                on: false,
                ..
            }
        )
    });
    assert!(failure(b.line(&status)).contains("then torque off"));
    let mut b = bus();
    let origin = b.origin;
    b.state
        .events
        .push((origin, Event::GoalRefused { id: 2, goal: 9 }));
    assert!(failure(b.line(&status)).contains("GoalRefused"));
}
