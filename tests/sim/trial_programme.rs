//! Trials that exercise the whole head: the default programme of `fapstream trial` moves
//! every channel of head12, and the summary names a channel that cannot move.

use fapstream::head::Profile;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::trial::{TrialConfig, run_trial};

use crate::cli_support::fapstream_ok;
use crate::common::{by_name, head_path, moving_face};

/// head12's text with `eye_yaw` pinned (gain 0: no FAP moves it).
fn head12_pinned() -> String {
    let text = std::fs::read_to_string(head_path("head12.toml")).unwrap();
    let (before, after) = text.split_once("name = \"eye_yaw\"").unwrap();
    let pinned = after.replacen("gain = 0.008", "gain = 0.0", 1);
    assert_ne!(
        pinned, after,
        "head12's eye_yaw gain moved: update this test"
    );
    format!("{before}name = \"eye_yaw\"{pinned}")
}

#[test]
fn the_summary_names_the_channels_that_never_moved() {
    let config = TrialConfig {
        link: LinkSpec::parse("baud=115200").unwrap(),
        duration_us: 3_000_000,
        ..TrialConfig::default()
    };
    let profile = Profile::parse(&head12_pinned(), "pinned.toml", &by_name).unwrap();
    let s = run_trial(&profile, &config, &mut moving_face)
        .unwrap()
        .summary;
    assert_eq!(s.channels_never_moved, ["eye_yaw"], "{s:#?}");
    let yaw = s.channels.iter().find(|c| c.name == "eye_yaw").unwrap();
    assert!(!yaw.moved && yaw.travel <= 1.0, "{yaw:?}");
    assert_eq!(s.channels.iter().filter(|c| c.moved).count(), 11);
    let text = s.text_lines().join("\n");
    assert!(
        text.contains("never moved: 1 of 12 channels: eye_yaw"),
        "{text}"
    );
}

#[test]
fn the_default_trial_moves_every_channel_and_says_which_cannot() {
    let dir = tempfile::tempdir().unwrap();
    let args = |profile: &str| -> Vec<String> {
        [
            "trial",
            "--profile",
            profile,
            "--duration",
            "6s",
            "--people",
            "2",
        ]
        .map(String::from)
        .to_vec()
    };
    let head12 = head_path("head12.toml");
    let mut json = args(head12.to_str().unwrap());
    json.push("--json".into());
    let out = fapstream_ok(&json.iter().map(String::as_str).collect::<Vec<_>>());
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["channels_never_moved"], serde_json::json!([]), "{s}");
    for c in s["channels"].as_array().unwrap() {
        assert!(c["travel"].as_f64().unwrap() > 20.0, "{c}");
    }
    let pinned = dir.path().join("pinned.toml");
    std::fs::write(&pinned, head12_pinned()).unwrap();
    let text = args(pinned.to_str().unwrap());
    let out = fapstream_ok(&text.iter().map(String::as_str).collect::<Vec<_>>());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("never moved: 1 of 12 channels: eye_yaw"),
        "{stdout}"
    );
    let yaw_line = stdout.lines().find(|l| l.contains("eye_yaw")).unwrap();
    assert!(yaw_line.contains("(never moved)"), "{yaw_line}");
}
