//! `fapstream trial` through the real binary: frames synthesised from the built-in model.

use crate::cli_support::{fapstream, fapstream_ok, stderr};
use crate::common::head_path;

#[test]
fn trial_json_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("trial.png");
    let profile = head_path("head12.toml");
    let out = fapstream_ok(&[
        "trial",
        "--profile",
        profile.to_str().unwrap(),
        "--link",
        "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s",
        "--duration",
        "10s",
        "--json",
        "--plot",
        png.to_str().unwrap(),
        "--seed",
        "5",
    ]);
    let s: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is the JSON summary");
    for key in [
        "frames_sent",
        "frames_applied",
        "frames_corrupted_detected",
        "frames_corrupted_applied",
        "frames_stale_applied",
        "watchdog_trips",
        "time_to_neutral_ms",
        "resumed_after_ms",
    ] {
        assert!(s.get(key).is_some(), "{key} missing from {s}");
    }
    assert_eq!(s["frames_sent"], 1000);
    assert_eq!(s["frames_corrupted_applied"], 0);
    assert_eq!(s["frames_stale_applied"], 0);
    assert!(s["frames_applied"].as_u64().unwrap() > 500);
    assert!(s["frames_corrupted_detected"].as_u64().unwrap() > 0);
    assert!(s["resumed_after_ms"].as_f64().unwrap() < 1000.0);
    let ttn = s["time_to_neutral_ms"].as_f64().unwrap();
    assert!(
        ttn < s["watchdog_timeout_ms"].as_f64().unwrap() + 1000.0,
        "{ttn}"
    );
    let lat = &s["latency_ms"];
    assert!(lat["p50"].as_f64().unwrap() <= lat["p99"].as_f64().unwrap());
    assert!(lat["p99"].as_f64().unwrap() <= lat["max"].as_f64().unwrap());
    let channels = s["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 12);
    // The model moves the face: at least the mouth channels follow a real expression.
    let moved = channels
        .iter()
        .filter(|c| c["max_error"].as_f64().unwrap() > 1.0)
        .count();
    assert!(moved >= 2, "{channels:?}");
    // The default programme exercises the whole head: brows, eyelids, eyes and neck too.
    assert_eq!(s["channels_never_moved"], serde_json::json!([]), "{s}");
    assert!(channels.iter().all(|c| c["moved"] == true), "{channels:?}");
    // The plot is a real PNG of the stated size.
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let reader = decoder.read_info().unwrap();
    assert_eq!(reader.info().width, 1400);
    assert!(reader.info().height > 400);
}

#[test]
fn trial_refuses_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[[channel]]\nname = \"jaw\"\nfap = \"open_jaw\"\nmin = 2000\nneutral = 1500\nmax = 1000\nmax_velocity = 1\nmax_acceleration = 1\n",
    )
    .unwrap();
    let out = fapstream(&[
        "trial",
        "--profile",
        bad.to_str().unwrap(),
        "--duration",
        "1s",
    ]);
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(
        e.contains("bad.toml: line 4:") && e.contains("min = 2000 is above max = 1000"),
        "{e}"
    );
    let profile = head_path("head3.toml");
    let out = fapstream(&[
        "trial",
        "--profile",
        profile.to_str().unwrap(),
        "--link",
        "loss=7",
    ]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("loss=7"), "{}", stderr(&out));
    // --play is the engine's clip grammar (`stream --play`), refused before any fitting.
    for (clip, says) in [
        ("smile:speed=2", "unknown clip key"),
        ("smile:ms=100,hold=200ms", "longer than the clip"),
    ] {
        let out = fapstream(&[
            "trial",
            "--profile",
            profile.to_str().unwrap(),
            "--play",
            clip,
        ]);
        assert!(!out.status.success());
        assert!(stderr(&out).contains(says), "{clip}: {}", stderr(&out));
    }
}
