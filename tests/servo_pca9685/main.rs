//! The PCA9685 driver against an emulated board behind a test double of the I²C bus
//! (`board.rs`, written from NXP's datasheet): the start sequence (MODE1 SLEEP before
//! PRE_SCALE, the restart, the AI bit), the 65-byte auto-increment write of all 16 outputs
//! from LED0_ON_L, the oscillator calibration, ALL_LED_OFF at the end; the head over it fed
//! as the engine feeds it (watchdog to neutral, estop, neutral then release); the profile's
//! refusals through the real binary; the real `/dev/i2c-*` bus as an opt-in test.

#[path = "../cli_support/mod.rs"]
mod cli_support;
// The bench (benches/servo_pca9685.rs) reads parts the tests do not.
#[allow(dead_code)]
mod board;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use board::{
    AI, ALL_LED_OFF_L, Board, FULL, LED0_ON_L, MODE1, MODE2, PRE_SCALE, RESTART, SLEEP, Transfer,
};
use fapstream::head::{HeadDriver, Profile};
use fapstream::protocol::FapValues;
use fapstream::servo::pca9685::{Pca9685Driver, Pca9685Settings};
use fapstream::sink::{Address, HeadCommand, OutFrame, SinkHandle, StreamInfo};

fn profile_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/heads/head12-pca9685.toml")
}

fn parse(text: &str) -> Profile {
    Profile::parse(text, "head12-pca9685.toml", &fapstream::fap::number_by_name)
        .expect("profile parses")
}

fn example() -> String {
    std::fs::read_to_string(profile_path()).unwrap()
}

fn driver(board: &Board, p: &Profile) -> Pca9685Driver<Board> {
    let settings = Pca9685Settings::from_profile(p).expect("settings");
    Pca9685Driver::new(board.clone(), 0x40, settings, "pca9685 double".into()).unwrap()
}

fn writes(log: &[Transfer]) -> Vec<Vec<u8>> {
    log.iter()
        .filter_map(|t| match t {
            Transfer::Write { bytes, .. } => Some(bytes.clone()),
            Transfer::Read { .. } => None,
        })
        .collect()
}

fn counts(us: f64, osc: f64) -> u16 {
    (us * osc / (122.0 * 1e6)).round() as u16
}

#[test]
fn the_start_sequence_follows_the_datasheet() {
    let p = parse(&example());
    // Left running by an earlier session: awake, pulses on, so stopping the oscillator
    // sets RESTART and the driver must restart the way §7.3.1.1 says.
    let board = Board::left_running(0x40, 25e6);
    let mut d = driver(&board, &p);
    assert_eq!(d.settings().prescale, 121);
    assert!(
        !d.capabilities().own_failsafe,
        "the PCA9685 has no failsafe"
    );
    d.set_torque(true).expect("start");
    let s = board.state();
    let w = writes(&s.log);
    // MODE1 with SLEEP first, then PRE_SCALE (accepted: SLEEP was set), 121 for 50 Hz.
    assert_eq!(w[0][0], MODE1, "{w:x?}");
    assert_ne!(w[0][1] & SLEEP, 0, "{w:x?}");
    let ps = w
        .iter()
        .position(|b| b[0] == PRE_SCALE)
        .expect("PRE_SCALE written");
    assert_eq!(w[ps], [PRE_SCALE, 121]);
    assert_eq!(s.blocked_prescale, 0);
    assert_eq!(s.regs[PRE_SCALE as usize], 121);
    assert!(
        w[..ps]
            .iter()
            .all(|b| b[0] != MODE1 || b.len() < 2 || b[1] & SLEEP != 0)
    );
    // Totem-pole outputs (MODE2 OUTDRV).
    assert!(w.iter().any(|b| b[..] == [MODE2, 0x04]), "{w:x?}");
    // Every output full off in one auto-increment write from LED0_ON_L, AI set before it,
    // all while still asleep (an old session's pulses never come back on waking).
    let all = w
        .iter()
        .position(|b| b[0] == LED0_ON_L)
        .expect("outputs written");
    assert_eq!(w[all].len(), 65);
    for ch in 0..16 {
        assert_eq!(w[all][1 + 4 * ch + 3], FULL, "output {ch} not full off");
    }
    let ai = w[..all]
        .iter()
        .rposition(|b| b[0] == MODE1)
        .expect("MODE1 before");
    assert_eq!(w[ai][1] & (AI | SLEEP), AI | SLEEP, "{w:x?}");
    // Then awake, and the restart: RESTART written 1 at least 500 µs after SLEEP cleared.
    let woke = s.woke_at.expect("woke");
    assert_eq!(s.restarts.len(), 1, "restarts {:?}", s.restarts);
    assert!(s.restarts[0] >= woke + Duration::from_micros(500));
    assert!(
        w.iter()
            .any(|b| b.len() == 2 && b[0] == MODE1 && b[1] & RESTART != 0)
    );
    assert_eq!(s.regs[MODE1 as usize] & (SLEEP | RESTART), 0);
    assert_ne!(s.regs[MODE1 as usize] & AI, 0);
    assert_eq!(s.early_pwm_writes, 0);
    assert!((0..16).all(|ch| s.pulse_us(ch) == 0.0));
}

#[test]
fn each_tick_writes_all_16_outputs_in_one_auto_increment_write() {
    let p = parse(&example());
    let board = Board::new(0x40, 25e6);
    let mut d = driver(&board, &p);
    d.set_torque(true).unwrap();
    let before = board.state().log.len();
    let neutrals = p.neutrals();
    d.write(&neutrals, 10_000).unwrap();
    {
        let s = board.state();
        let w = writes(&s.log[before..]);
        assert_eq!(w.len(), 1, "one transaction per tick: {w:x?}");
        let frame = &w[0];
        // LED0_ON_L = 0x06, then ON_L, ON_H, OFF_L, OFF_H of outputs 0..=15.
        assert_eq!((frame[0], frame.len()), (LED0_ON_L, 65));
        for (i, c) in p.channels.iter().enumerate() {
            let out: usize = i; // the example's channel i is output i
            let n = counts(f64::from(c.config.range.neutral), 25e6);
            assert_eq!(
                frame[1 + 4 * out..5 + 4 * out],
                [0, 0, n as u8, (n >> 8) as u8],
                "{}",
                c.name
            );
            let us = s.pulse_us(out);
            assert!(
                (us - f64::from(c.config.range.neutral)).abs() <= 2.5,
                "{}: {us} µs",
                c.name
            );
        }
        // Outputs 12..=15 are driven by no channel: full off.
        for out in 12..16 {
            assert_eq!(frame[4 + 4 * out], FULL, "output {out}");
            assert_eq!(s.pulse_us(out), 0.0);
        }
    }
    // Unchanged targets send nothing; a change is sent, paced to half the bus.
    d.write(&neutrals, 20_000).unwrap();
    let mut moved = neutrals.clone();
    moved[0] += 100.0;
    d.write(&moved, 30_000).unwrap();
    moved[0] += 10.0;
    d.write(&moved, 30_000 + d.min_interval_us() / 2).unwrap();
    assert_eq!(writes(&board.state().log[before..]).len(), 2);
    d.write(&moved, 40_000).unwrap();
    assert_eq!(writes(&board.state().log[before..]).len(), 3);
    assert!((board.state().pulse_us(0) - f64::from(moved[0])).abs() <= 2.5);
    // Released: ALL_LED_OFF full off, every output without pulses.
    d.set_torque(false).unwrap();
    let s = board.state();
    let w = writes(&s.log);
    assert_eq!(w.last().unwrap()[..], [ALL_LED_OFF_L, 0x00, FULL]);
    assert!((0..16).all(|ch| s.pulse_us(ch) == 0.0));
}

#[test]
fn the_oscillator_correction_calibrates_the_pulse_widths() {
    // A board whose oscillator runs at 26 MHz, 4 % above nominal.
    let measure = |text: &str| {
        let p = parse(text);
        let board = Board::new(0x40, 26e6);
        let mut d = driver(&board, &p);
        d.set_torque(true).unwrap();
        d.write(&p.neutrals(), 0).unwrap();
        board.state().pulse_us(1)
    };
    let nominal = measure(&example());
    // Uncalibrated, every pulse is 4 % short (the period is): 1500 -> ~1442 µs.
    assert!((nominal - 1442.3).abs() < 3.0, "uncalibrated: {nominal} µs");
    let calibrated = measure(&example().replace("25_000_000", "26_000_000"));
    assert!(
        (calibrated - 1500.0).abs() < 2.5,
        "calibrated: {calibrated} µs"
    );
}

#[test]
fn a_board_that_does_not_answer_is_a_clear_error() {
    let p = parse(&example());
    let board = Board::new(0x41, 25e6);
    let mut d = driver(&board, &p);
    let e = d.set_torque(true).unwrap_err().to_string();
    assert!(e.contains("is a PCA9685 at this address"), "{e}");
    assert!(e.contains("0x40"), "{e}");
    assert!(e.to_lowercase().contains("acknowledge"), "{e}");
}

/// The head over the double, spawned as the engine spawns a sink.
fn spawn_head(
    board: &Board,
    p: Profile,
    rate: f64,
) -> (crossbeam_channel::Sender<OutFrame>, SinkHandle, Instant) {
    let address = Address::parse(&format!(
        "pca9685:///dev/i2c-double?profile={}",
        profile_path().display()
    ))
    .unwrap();
    let d = driver(board, &p);
    let sink = fapstream::servo::servo_head_sink(&address, p, d, 1).unwrap();
    let (tx, rx) = crossbeam_channel::bounded(4);
    let origin = Instant::now();
    let stream = StreamInfo {
        rate_hz: rate,
        name: "test".into(),
        origin,
    };
    (
        tx,
        fapstream::sink::spawn(sink, rx, stream).unwrap(),
        origin,
    )
}

/// A frame with the jaw open by `mns` (FAP 3).
fn jaw(mns: i32) -> FapValues {
    let mut v = FapValues::default();
    v.set(3, mns);
    v
}

fn send_for(
    tx: &crossbeam_channel::Sender<OutFrame>,
    origin: Instant,
    rate: f64,
    d: Duration,
    mns: i32,
) {
    let until = Instant::now() + d;
    let mut i = 0u64;
    while Instant::now() < until {
        let _ = tx.try_send(OutFrame::new(
            jaw(mns),
            i,
            origin.elapsed().as_micros() as u64,
        ));
        i += 1;
        std::thread::sleep(Duration::from_secs_f64(1.0 / rate));
    }
}

fn jaw_now(board: &Board) -> f64 {
    board.state().pulse_us(0)
}

fn head_figures(status: &fapstream::sink::SinkStatus) -> serde_json::Value {
    status.own.as_ref().expect("head figures").value.clone()
}

#[test]
fn the_watchdog_returns_the_jaw_to_neutral_while_the_host_lives() {
    let p = parse(&example());
    let neutral = f64::from(p.channels[0].config.range.neutral);
    let board = Board::new(0x40, 25e6);
    let (tx, handle, origin) = spawn_head(&board, p, 50.0);
    send_for(&tx, origin, 50.0, Duration::from_millis(800), 200);
    let open = jaw_now(&board);
    assert!(
        open > neutral + 250.0,
        "jaw at {open} µs, neutral {neutral}"
    );
    // The performer stops; the sink lives on. 200 ms watchdog, then a 2500 µs/s ramp.
    std::thread::sleep(Duration::from_millis(900));
    let after = jaw_now(&board);
    assert!(
        (after - neutral).abs() <= 2.5,
        "jaw at {after} µs after the watchdog"
    );
    assert!(handle.is_running());
    let h = head_figures(&handle.stats());
    assert!(h["watchdog_trips"].as_u64().unwrap() >= 1, "{h}");
    drop(tx);
    let status = handle.shutdown();
    let h = head_figures(&status);
    assert_eq!(h["neutral_at_shutdown"], true, "{h}");
    assert_eq!(h["counters"]["torque_engaged"], false, "{h}");
    assert_eq!(h["counters"]["driver_errors"], 0, "{h}");
    let s = board.state();
    // Every output write was the 65-byte frame or the final ALL_LED_OFF.
    let w = writes(&s.log);
    let start = w.iter().position(|b| b[0] == LED0_ON_L).unwrap();
    for b in &w[start + 1..w.len() - 1] {
        assert!(
            b[0] == LED0_ON_L && b.len() == 65 || b[0] == MODE1,
            "{b:x?}"
        );
    }
    assert_eq!(w.last().unwrap()[..], [ALL_LED_OFF_L, 0, FULL]);
    // The jaw was at neutral before the pulses stopped.
    let last_on = s.outputs.iter().rev().find(|o| o.us[0] > 0.0).unwrap();
    assert!((last_on.us[0] - neutral).abs() <= 2.5, "{:?}", last_on.us);
}

#[test]
fn estop_freezes_the_outputs_and_neutral_ramps_home() {
    let p = parse(&example());
    let neutral = f64::from(p.channels[0].config.range.neutral);
    let board = Board::new(0x40, 25e6);
    let (tx, handle, origin) = spawn_head(&board, p, 50.0);
    send_for(&tx, origin, 50.0, Duration::from_millis(400), 250);
    handle.command(HeadCommand::EmergencyStop).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let frozen = jaw_now(&board);
    assert!(frozen > neutral + 50.0, "jaw at {frozen} µs");
    // Frames keep coming (the performer goes on) and time passes beyond the watchdog: the
    // stop latches, the pulses stay (torque kept).
    send_for(&tx, origin, 50.0, Duration::from_millis(500), 0);
    let still = jaw_now(&board);
    assert!(
        (still - frozen).abs() <= 2.5,
        "jaw moved from {frozen} to {still} µs under estop"
    );
    let h = head_figures(&handle.stats());
    assert_eq!(h["mode"], 4, "{h}");
    assert_eq!(h["counters"]["torque_engaged"], true, "{h}");
    handle.command(HeadCommand::Resume).unwrap();
    handle.command(HeadCommand::Neutral).unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let home = jaw_now(&board);
    assert!(
        (home - neutral).abs() <= 2.5,
        "jaw at {home} µs after neutral"
    );
    drop(tx);
    handle.shutdown();
}

#[test]
fn a_profile_that_relaxes_the_watchdog_is_refused_naming_the_field() {
    let text = example().replace("timeout_ms = 200", "timeout_ms = 5000");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lax.toml");
    std::fs::write(&path, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l.starts_with("timeout_ms"))
        .unwrap()
        + 1;
    let to = format!("pca9685:///dev/null?profile={}", path.display());
    let out = cli_support::fapstream(&["stream", "--to", &to, "--duration", "1s", "--people", "3"]);
    assert!(!out.status.success());
    let e = cli_support::stderr(&out);
    assert!(e.contains("watchdog.timeout_ms = 5000"), "{e}");
    assert!(e.contains("no failsafe"), "{e}");
    assert!(e.contains(&format!("line {line}")), "{e}");
    // A bad address is named too.
    let to = format!(
        "pca9685:///dev/null?address=0x90&profile={}",
        profile_path().display()
    );
    let out = cli_support::fapstream(&["stream", "--to", &to, "--duration", "1s", "--people", "3"]);
    assert!(!out.status.success());
    assert!(
        cli_support::stderr(&out).contains("address"),
        "{}",
        cli_support::stderr(&out)
    );
}

/// Opt-in: `FAPSTREAM_PCA9685_BUS=/dev/i2c-1` (and `FAPSTREAM_PCA9685_ADDRESS=0x40`) with a
/// real board on that bus, servos unplugged or free to move: start, neutral, release.
#[test]
fn the_real_i2c_bus_when_asked() {
    let Ok(bus) = std::env::var("FAPSTREAM_PCA9685_BUS") else {
        println!("SKIPPED: set FAPSTREAM_PCA9685_BUS=/dev/i2c-N to test a real PCA9685");
        return;
    };
    let address = std::env::var("FAPSTREAM_PCA9685_ADDRESS").unwrap_or_else(|_| "0x40".into());
    let address = u8::from_str_radix(address.trim_start_matches("0x"), 16).expect("hex address");
    let p = parse(&example());
    let settings = Pca9685Settings::from_profile(&p).unwrap();
    let i2c = linux_embedded_hal::I2cdev::new(&bus).expect("open the bus");
    let mut d = Pca9685Driver::new(i2c, address, settings, bus.clone()).unwrap();
    d.set_torque(true).expect("start the board");
    d.write(&p.neutrals(), 0).expect("neutral");
    std::thread::sleep(Duration::from_millis(500));
    d.set_torque(false).expect("ALL_LED_OFF");
    assert_eq!(d.writes(), 1);
}

#[test]
fn a_board_that_stops_acknowledging_mid_run_fails_the_run() {
    let p = parse(&example());
    let board = Board::new(0x40, 25e6);
    let (tx, handle, origin) = spawn_head(&board, p, 50.0);
    send_for(&tx, origin, 50.0, Duration::from_millis(300), 100);
    assert!(handle.stats().own.unwrap().failure.is_none());
    // Unplugged (or browned out): every transfer now goes unacknowledged.
    board.state().unplugged = true;
    send_for(&tx, origin, 50.0, Duration::from_millis(300), 250);
    drop(tx);
    let status = handle.shutdown();
    let own = status.own.clone().expect("head figures");
    let why = own.failure.expect("the run must fail");
    assert!(why.contains("driver error"), "{why}");
    assert!(why.to_lowercase().contains("acknowledge"), "{why}");
    assert!(own.value["counters"]["driver_errors"].as_u64().unwrap() >= 1);
    assert!(status.errors >= 1, "{status:?}");
}
