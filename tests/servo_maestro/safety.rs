//! The operator's and the process's safety paths through the real binary on the emulated
//! Maestro: `estop` over `--control` freezes every channel where it is (pulses kept) and
//! latches, `neutral` ramps home; Ctrl-C sends the head to neutral and only then stops the
//! pulses; a performer that stops mid-run behind `fapstream relay` (the process alive)
//! brings the face to neutral; a board error fails the run.

use std::time::{Duration, Instant};

use super::cli_support::{
    fapstream_ok, perform_smile, relay_with_performer, smile_start, wait_for,
};
use super::{address, board, host_events, profile};
use fapstream::sim::emulators::maestro::{ERR_SIGNAL, Maestro, TargetEvent};

/// Waits (the model is fitted first) until some channel's latest host target is at least
/// `us` away from its neutral.
fn wait_moving(m: &Maestro, neutrals: &[f64], us: f64) {
    let until = Instant::now() + Duration::from_secs(120);
    while Instant::now() < until {
        if off_neutral(m, neutrals) >= us {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("the face never moved {us} µs away from neutral");
}

/// The largest distance of a channel's current target from its neutral, µs.
fn off_neutral(m: &Maestro, neutrals: &[f64]) -> f64 {
    let b = m.board();
    neutrals
        .iter()
        .zip(&b.targets)
        .map(|(n, &t)| (f64::from(t) / 4.0 - n).abs())
        .fold(0.0, f64::max)
}

fn neutrals() -> Vec<f64> {
    profile()
        .channels
        .iter()
        .map(|c| f64::from(c.config.range.neutral))
        .collect()
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .unwrap()
        .port()
}

/// Host targets of `ch` from `from` on.
fn events_since(m: &Maestro, ch: usize, from: Duration) -> Vec<TargetEvent> {
    host_events(&m.board().history, ch)
        .into_iter()
        .filter(|e| e.at >= from)
        .collect()
}

fn at_neutral(m: &Maestro, neutrals: &[f64]) -> bool {
    let b = m.board();
    neutrals
        .iter()
        .zip(&b.targets)
        .all(|(n, &t)| t != 0 && (f64::from(t) / 4.0 - n).abs() <= 1.0)
}

#[test]
fn estop_freezes_every_channel_and_latches_then_neutral_ramps_home() {
    let p = profile();
    let Some(m) = board(&p) else { return };
    let n = neutrals();
    let to = address(&m);
    let control = format!("127.0.0.1:{}", free_tcp_port());
    let run = perform_smile(&to, &["--control", &control, "--json"]);
    wait_moving(&m, &n, 40.0);
    fapstream_ok(&["control", "estop", "--control", &control]);
    // Bytes already on the pty may land just after the answer: settle, then take what the
    // board holds as the frozen pose.
    std::thread::sleep(Duration::from_millis(100));
    let settled = m.origin.elapsed();
    let frozen: Vec<u16> = m.board().targets.clone();
    assert!(
        off_neutral(&m, &n) >= 20.0,
        "the stop came too late to freeze anything: {frozen:?}"
    );
    // Well past the watchdog (100 ms) and the board's keep-alive: the host keeps sending
    // the same targets (pulses kept, no serial timeout), nothing moves.
    std::thread::sleep(Duration::from_millis(700));
    fapstream_ok(&["control", "neutral", "--control", &control]);
    std::thread::sleep(Duration::from_millis(300));
    for (ch, &f) in frozen.iter().enumerate() {
        let ev = events_since(&m, ch, settled);
        assert!(!ev.is_empty(), "channel {ch}: no keep-alive under the stop");
        assert!(
            ev.iter().all(|e| e.target == f),
            "channel {ch} moved under the stop (a neutral must not release it): frozen {f}, then {:?}",
            ev.iter().map(|e| e.target).collect::<Vec<_>>()
        );
    }
    assert!(m.board().timeouts.iter().all(|&t| t < settled));
    // Released by the operator, then sent home: a ramp, not a jump.
    fapstream_ok(&["control", "resume", "--control", &control]);
    let asked = m.origin.elapsed();
    fapstream_ok(&["control", "neutral", "--control", &control]);
    assert!(
        wait_for(Duration::from_secs(5), || at_neutral(&m, &n)),
        "not at neutral: {:?}",
        m.board().targets
    );
    // The lip corners (max_velocity 2000 µs/s) took their time: no step above the slew rate.
    let corners = events_since(&m, 1, asked);
    for w in corners.windows(2) {
        let dt = (w[1].at - w[0].at).as_secs_f64() + 0.03;
        let dus = (f64::from(w[1].target) - f64::from(w[0].target)).abs() / 4.0;
        assert!(
            dus <= 2000.0 * dt + 2.0,
            "lip corners jumped {dus} µs in {dt} s"
        );
    }
    let out = run.interrupt();
    let s: serde_json::Value = serde_json::from_str(&out.stdout).expect("JSON summary");
    assert!(out.status.success(), "{}", out.stderr);
    assert_eq!(
        s["sinks"][0]["head"]["neutral_at_shutdown"], true,
        "{}",
        s["sinks"][0]
    );
}

#[test]
fn ctrl_c_sends_the_head_to_neutral_and_only_then_stops_the_pulses() {
    let p = profile();
    let Some(m) = board(&p) else { return };
    let n = neutrals();
    let to = address(&m);
    let run = perform_smile(&to, &["--json"]);
    wait_moving(&m, &n, 40.0);
    let out = run.interrupt();
    assert!(out.status.success(), "{}", out.stderr);
    let s: serde_json::Value = serde_json::from_str(&out.stdout).expect("JSON summary");
    let h = &s["sinks"][0]["head"];
    assert_eq!(h["neutral_at_shutdown"], true, "{h}");
    assert_eq!(h["counters"]["torque_engaged"], false, "{h}");
    let b = m.board();
    // The release: target 0 on every channel, the last thing the host sent.
    let release = (0..n.len())
        .map(|ch| {
            let ev = host_events(&b.history, ch);
            let last = ev.last().expect("targets");
            assert_eq!(last.target, 0, "channel {ch} not released");
            last.at
        })
        .fold(Duration::MAX, Duration::min);
    for (ch, &neutral) in n.iter().enumerate() {
        let before: Vec<TargetEvent> = host_events(&b.history, ch)
            .into_iter()
            .filter(|e| e.at < release && e.target != 0)
            .collect();
        let last = before.last().expect("a target before the release");
        assert!(
            (f64::from(last.target) / 4.0 - neutral).abs() <= 1.0,
            "channel {ch}: {} µs when the pulses stopped, neutral {neutral}",
            f64::from(last.target) / 4.0
        );
        // The board itself reached neutral before the release (Get Position read back).
        assert!((b.positions[ch] / 4.0 - neutral).abs() <= 1.0 || b.targets[ch] == 0);
    }
}

#[test]
fn a_performer_that_stops_mid_run_behind_a_relay_brings_the_face_to_neutral() {
    let p = profile();
    let Some(m) = board(&p) else { return };
    let n = neutrals();
    let to = address(&m);
    let (relay, upstream) = relay_with_performer(&to);
    wait_moving(&m, &n, 40.0);
    // The performer dies (no goodbye); the relay lives on.
    // SAFETY: signalling our own child, which has not been waited for yet.
    unsafe { libc::kill(upstream.pid() as i32, libc::SIGKILL) };
    let stopped = m.origin.elapsed();
    assert!(
        wait_for(Duration::from_secs(5), || at_neutral(&m, &n)),
        "not at neutral after the performer stopped: {:?}",
        m.board().targets
    );
    // Still alive, still talking to the board (its serial timeout never fired).
    std::thread::sleep(Duration::from_millis(700));
    assert!(at_neutral(&m, &n));
    assert!(
        m.board().timeouts.iter().all(|&t| t < stopped),
        "{:?}",
        m.board().timeouts
    );
    // The keep-alive (every 100 ms at most) goes on.
    let recent = m.origin.elapsed() - Duration::from_millis(400);
    assert!(!events_since(&m, 0, recent).is_empty(), "no keep-alive");
    drop(upstream);
    let out = relay.interrupt();
    assert!(out.status.success(), "{}", out.stderr);
    let s: serde_json::Value = serde_json::from_str(&out.stdout).expect("JSON summary");
    assert!(
        s["source"]["watchdog_neutral"].as_u64().unwrap_or(0) >= 1,
        "the relay's source never saw its performer fall silent: {}",
        s["source"]
    );
    assert_eq!(
        s["sinks"][0]["head"]["neutral_at_shutdown"], true,
        "{}",
        s["sinks"][0]
    );
}

#[test]
fn a_board_error_fails_the_run_and_is_named() {
    let p = profile();
    let Some(m) = board(&p) else { return };
    let n = neutrals();
    let to = address(&m);
    let mut run = smile_start(&[&to], "6s");
    wait_moving(&m, &n, 20.0);
    // Noise on the line: the board raises a serial signal error (and sends its channels
    // home, as its "on error" setting says).
    m.board().inject = ERR_SIGNAL;
    let out = run.finish();
    assert!(
        !out.status.success(),
        "a board error left the exit code at 0"
    );
    assert!(
        out.stderr.contains("destination(s) failed"),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("serial signal error"), "{}", out.stderr);
    let s: serde_json::Value = serde_json::from_str(&out.stdout).expect("JSON summary");
    let h = &s["sinks"][0]["head"];
    assert_eq!(h["controller_faults"].as_u64().unwrap() & 1, 1, "{h}");
    // The head still went to neutral and released at the end.
    assert_eq!(h["neutral_at_shutdown"], true, "{h}");
}
