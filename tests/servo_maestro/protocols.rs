//! The Pololu protocol (device number), the Micro Maestro's Set Target and CRC-7 in a
//! `fapstream stream` run on the emulated board, which checks the CRC and skips commands for
//! another device number as the User's Guide (§5.c, §5.d) says.

use super::cli_support::{smile_run, stderr};
use super::{host_events, peak_excursion_us, profile_path};
use fapstream::head::Profile;
use fapstream::sim::emulators::maestro::{BoardConfig, ERR_CRC, ERR_PROTOCOL, Maestro};

/// head12-maestro.toml cut to its first 6 channels on a Micro Maestro 6, spoken to in the
/// Pololu protocol with device number `device` and `crc`.
fn micro_profile(dir: &std::path::Path, device: u8, crc: bool) -> (std::path::PathBuf, Profile) {
    let text = std::fs::read_to_string(profile_path()).unwrap();
    let mut parts: Vec<&str> = text.split("\n[[channel]]").collect();
    parts.truncate(7);
    let text = parts
        .join("\n[[channel]]")
        .replace("model = \"mini12\"", "model = \"micro6\"")
        .replace(
            "protocol = \"compact\"",
            &format!("protocol = \"pololu\"\ndevice = {device}"),
        )
        .replace("crc = false", &format!("crc = {crc}"));
    let path = dir.join(format!("micro6-{device}-{crc}.toml"));
    std::fs::write(&path, &text).unwrap();
    let p = Profile::load(&path, &fapstream::fap::number_by_name).unwrap();
    assert_eq!(p.channels.len(), 6);
    (path, p)
}

fn micro_board(p: &Profile, device: u8, crc: bool) -> Option<Maestro> {
    super::started(BoardConfig::homed(
        6,
        device,
        crc,
        p.channels.iter().map(|c| c.config.range.neutral),
    ))
}

fn run(m: &Maestro, path: &std::path::Path, seconds: &str) -> std::process::Output {
    let to = format!("maestro://{}?profile={}", m.path, path.display());
    smile_run(&[&to], seconds)
}

#[test]
fn a_micro_maestro_on_the_pololu_protocol_with_crc_follows_the_smile() {
    let dir = tempfile::tempdir().unwrap();
    let (path, p) = micro_profile(dir.path(), 12, true);
    let Some(m) = micro_board(&p, 12, true) else {
        return;
    };
    let out = run(&m, &path, "3s");
    assert!(out.status.success(), "{}", stderr(&out));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let h = &s["sinks"][0]["head"];
    assert_eq!(h["neutral_at_shutdown"], true, "{h}");
    assert_eq!(h["counters"]["driver_errors"], 0, "{h}");
    let b = m.board();
    // Every command reached device 12 with a good CRC-7: none was refused or skipped.
    assert_eq!(
        b.errors_ever & (ERR_CRC | ERR_PROTOCOL),
        0,
        "{:#x}",
        b.errors_ever
    );
    // The Micro takes Set Target, one per channel; never Set Multiple Targets.
    assert!(b.commands[&0x84] > 6 * 50, "{:?}", b.commands);
    assert!(!b.commands.contains_key(&0x9F), "{:?}", b.commands);
    assert!(
        b.commands[&0xA1] >= 10 && b.commands[&0x90] >= 100,
        "{:?}",
        b.commands
    );
    assert_eq!(b.speeds[0], 140);
    for (ch, c) in p.channels.iter().enumerate() {
        let r = c.config.range;
        let ev = host_events(&b.history, ch);
        assert!(ev.len() >= 3, "{}: {} targets", c.name, ev.len());
        assert!(ev.iter().all(|e| {
            e.target == 0
                || (f64::from(r.min) - 0.5..=f64::from(r.max) + 0.5)
                    .contains(&(f64::from(e.target) / 4.0))
        }));
        assert_eq!(ev.last().unwrap().target, 0, "{} not released", c.name);
    }
    let moved = peak_excursion_us(&b.history, 1);
    assert!(moved > 40.0, "lip corners moved at most {moved} µs");
}

/// A 1-s run against `m` fails with no answer to Get Errors, and the board took no command.
fn assert_unanswered(m: &Maestro, path: &std::path::Path) {
    let out = run(m, path, "1s");
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("no answer to Get Errors"),
        "{}",
        stderr(&out)
    );
    assert!(m.board().commands.is_empty(), "{:?}", m.board().commands);
}

#[test]
fn a_board_with_another_device_number_or_crc_setting_does_not_answer() {
    let dir = tempfile::tempdir().unwrap();
    // The profile says device 13; the board is 12 and skips every command for 13.
    let (path, p) = micro_profile(dir.path(), 13, true);
    let Some(m) = micro_board(&p, 12, true) else {
        return;
    };
    assert_unanswered(&m, &path);
    // The board checks CRC-7; the profile sends none: the board waits for the CRC byte (and
    // would take the next command's first byte for it, wrong, dropping the command), so
    // nothing is answered.
    let (path, p) = micro_profile(dir.path(), 12, false);
    let Some(m) = micro_board(&p, 12, true) else {
        return;
    };
    assert_unanswered(&m, &path);
}
