//! `fapstream stream --to maestro://PTY?profile=...` through the real binary against an
//! emulated Pololu Maestro (`fapstream::sim::emulators::maestro`, written from Pololu's manual) on a real
//! pseudo-terminal: the smile moves the channels within their limits and slew rates, the
//! end of the stream brings every channel to neutral before the pulses stop, a `kill -9` of
//! the host leaves the board's serial timeout to fire, and a port nobody answers on is a
//! clear error.

#[path = "../cli_support/mod.rs"]
mod cli_support;
mod protocols;
mod safety;

use std::path::PathBuf;

use serialport::SerialPort;
use std::time::{Duration, Instant};

use cli_support::{fapstream, stderr};
use fapstream::head::Profile;
use fapstream::sim::emulators::maestro::{BoardConfig, ERR_TIMEOUT, Maestro, TargetEvent};

fn profile_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/heads/head12-maestro.toml")
}

fn profile() -> Profile {
    Profile::load(&profile_path(), &fapstream::fap::number_by_name)
        .expect("head12-maestro.toml loads")
}

/// A Mini Maestro 12 whose "on startup or error" homes are the profile's neutrals and
/// whose serial timeout is the profile's.
fn board(p: &Profile) -> Option<Maestro> {
    started(BoardConfig::homed(
        12,
        12,
        false,
        p.channels.iter().map(|c| c.config.range.neutral),
    ))
}

/// A board with `config`; `None` (SKIPPED printed) where no pseudo-terminal pair opens.
fn started(config: BoardConfig) -> Option<Maestro> {
    Maestro::start(config)
        .inspect_err(|e| println!("SKIPPED: no emulated Maestro ({e})"))
        .ok()
}

fn address(m: &Maestro) -> String {
    format!("maestro://{}?profile={}", m.path, profile_path().display())
}

/// When the host's first target reached the board.
fn first_host_target(history: &[TargetEvent]) -> Duration {
    history
        .iter()
        .find(|e| !e.by_board)
        .map(|e| e.at)
        .expect("the host sent targets")
}

fn host_events(history: &[TargetEvent], ch: usize) -> Vec<TargetEvent> {
    history
        .iter()
        .filter(|e| e.channel == ch && !e.by_board)
        .copied()
        .collect()
}

/// The farthest the host moved channel `ch` from 1500 µs (targets, µs; releases left out).
fn peak_excursion_us(history: &[TargetEvent], ch: usize) -> f64 {
    host_events(history, ch)
        .iter()
        .filter(|e| e.target != 0)
        .map(|e| (f64::from(e.target) / 4.0 - 1500.0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn stream_moves_the_maestro_along_the_smile_and_ends_at_neutral() {
    let p = profile();
    let Some(m) = board(&p) else { return };
    let to = address(&m);
    let s = cli_support::smile_summary(&[&to], "3s");
    let h = &s["sinks"][0]["head"];
    assert_eq!(h["neutral_at_shutdown"], true, "{h}");
    assert_eq!(h["counters"]["torque_engaged"], false, "{h}");
    assert_eq!(h["counters"]["driver_errors"], 0, "{h}");
    let b = m.board();
    // The board's serial timeout fires after power-up when nobody speaks (the host fits its
    // model before it opens the port), as a real board's does; once the host spoke, never.
    // What the board raised before the host spoke is reported as such, not as this run's.
    let spoke = first_host_target(&b.history);
    assert!(
        b.timeouts.iter().all(|&t| t < spoke),
        "the serial timeout fired while the host lived: {:?}, host's first target at {spoke:?}",
        b.timeouts
    );
    assert_eq!(h["controller_faults"], 0, "{h}");
    if b.timeouts.is_empty() {
        assert!(h["faults"].is_null(), "{h}");
    } else {
        assert_eq!(
            h["faults"], "board errors raised before the port was opened: serial timeout",
            "{h}"
        );
    }
    assert!(h["frames_applied"].as_u64().unwrap() >= 150, "{h}");

    // A Mini Maestro: Set Multiple Targets, never one Set Target per channel; the speeds and
    // accelerations the profile sets (3 channels); errors and positions polled.
    assert!(b.commands[&0x9F] > 50, "{:?}", b.commands);
    assert!(!b.commands.contains_key(&0x84), "{:?}", b.commands);
    assert_eq!(b.commands[&0x87], 3);
    assert_eq!(b.commands[&0x89], 3);
    assert!(b.commands[&0xA1] >= 10, "{:?}", b.commands);
    assert!(b.commands[&0x90] >= 100, "{:?}", b.commands);
    assert_eq!(
        (b.speeds[0], b.speeds[10], b.accelerations[11]),
        (140, 40, 6)
    );
    assert_eq!(b.errors_ever & !ERR_TIMEOUT, 0, "{:#x}", b.errors_ever);

    for (ch, c) in p.channels.iter().enumerate() {
        let r = c.config.range;
        let ev = host_events(&b.history, ch);
        assert!(ev.len() >= 3, "channel {ch}: {} targets", ev.len());
        // Within limits (0 = pulses off, the release at the very end).
        for e in &ev {
            let us = f64::from(e.target) / 4.0;
            assert!(
                e.target == 0 || (f64::from(r.min) - 0.5..=f64::from(r.max) + 0.5).contains(&us),
                "{}: {us} us outside {}..{}",
                c.name,
                r.min,
                r.max
            );
        }
        // Within the slew rate over every 50 ms or more (arrival times jitter on a pty).
        let v = f64::from(c.config.limits.max_velocity);
        let live: Vec<&TargetEvent> = ev.iter().filter(|e| e.target != 0).collect();
        for (i, a) in live.iter().enumerate() {
            if let Some(b2) = live[i..]
                .iter()
                .find(|e| e.at >= a.at + Duration::from_millis(50))
            {
                let dt = (b2.at - a.at).as_secs_f64() + 0.03;
                let dus = (f64::from(b2.target) - f64::from(a.target)).abs() / 4.0;
                assert!(dus <= v * dt + 2.0, "{}: {dus} us in {dt} s", c.name);
            }
        }
        // Neutral reached, then the pulses stopped.
        let last = ev.last().unwrap();
        assert_eq!(last.target, 0, "{}: not released", c.name);
        let before = live.last().unwrap();
        let neutral = f64::from(r.neutral);
        assert!(
            (f64::from(before.target) / 4.0 - neutral).abs() <= 1.0,
            "{}: last target {} before release, neutral {neutral}",
            c.name,
            before.target
        );
    }
    // The smile moved the lip corners well away from neutral.
    let peak = peak_excursion_us(&b.history, 1);
    assert!(peak > 40.0, "lip corners moved at most {peak} us");
}

#[test]
fn a_killed_host_leaves_the_boards_serial_timeout_to_fire() {
    let p = profile();
    let Some(m) = board(&p) else { return };
    let to = address(&m);
    let host = cli_support::perform_smile(&to, &[]);
    // Wait until the face is moving (the model is fitted first).
    let until = Instant::now() + Duration::from_secs(60);
    while Instant::now() < until {
        let moved = host_events(&m.board().history, 1)
            .iter()
            .any(|e| (f64::from(e.target) / 4.0 - 1500.0).abs() > 20.0);
        if moved {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(host); // kill -9, and wait for it
    let killed = m.board().history.last().map(|e| e.at).unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    let b = m.board();
    // Before the host spoke, the power-up one at most; while it lived, none; after the kill,
    // exactly one (the bit stays set until someone asks).
    let spoke = first_host_target(&b.history);
    let before = b.timeouts.iter().filter(|&&t| t < spoke).count();
    assert!(before <= 1, "timeouts at {:?}", b.timeouts);
    assert_eq!(
        b.timeouts.len(),
        before + 1,
        "timeouts at {:?}, host's first target at {spoke:?}, killed after {killed:?}",
        b.timeouts
    );
    let fired = *b.timeouts.last().unwrap();
    assert!(
        fired >= killed + Duration::from_millis(450)
            && fired <= killed + Duration::from_millis(800),
        "serial timeout at {fired:?}, last command at {killed:?}"
    );
    assert_ne!(b.errors & ERR_TIMEOUT, 0);
    // Every channel was sent home (its neutral) by the board itself.
    for (ch, c) in p.channels.iter().enumerate() {
        assert_eq!(
            f64::from(b.targets[ch]) / 4.0,
            f64::from(c.config.range.neutral),
            "{}",
            c.name
        );
    }
}

#[test]
fn a_port_nobody_answers_on_is_a_clear_error() {
    let Ok((_master, slave)) = serialport::TTYPort::pair() else {
        println!("SKIPPED: no pseudo-terminal pair");
        return;
    };
    let to = format!(
        "maestro://{}?profile={}",
        slave.name().unwrap(),
        profile_path().display()
    );
    let out = cli_support::smile_run(&[&to], "1s");
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(e.contains("no answer to Get Errors"), "{e}");
}

#[test]
fn a_profile_without_the_boards_timeout_is_refused_naming_the_field() {
    let text = std::fs::read_to_string(profile_path())
        .unwrap()
        .replace("serial_timeout_ms = 500", "");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let to = format!("maestro:///dev/null?profile={}", path.display());
    let out = fapstream(&["stream", "--to", &to, "--duration", "1s", "--people", "3"]);
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(e.contains("controller.serial_timeout_ms: missing"), "{e}");
    assert!(e.contains("line "), "{e}");
}
