//! `fapstream stream --to loopback?profile=HEAD.toml[&link=SPEC]` through the binary: a
//! simulated head on the in-process loopback link, its figures in the stream summary.

use crate::cli_support::{fapstream, smile_summary, stderr};
use crate::common::head_path;

#[test]
fn stream_to_a_simulated_head_on_the_loopback_link() {
    let head3 = head_path("head3.toml");
    let head12 = head_path("head12.toml");
    let clean = format!("loopback://clean?profile={}", head3.display());
    let lossy = format!(
        "loopback://lossy?hb=0&profile={}&link=loss=0.2,latency=5ms&seed=3",
        head12.display()
    );
    let s = smile_summary(&[&clean, &lossy], "2s");
    let sinks = s["sinks"].as_array().unwrap();
    assert_eq!(sinks.len(), 2, "{s}");

    // The simulator's keys are not the link's: the sink is the loopback link addressed to the
    // profile's head id.
    let a = &sinks[0];
    assert_eq!(a["address"], "loopback://clean?head=3", "{a}");
    let sent = a["sent"].as_u64().unwrap();
    // 200 ticks in 2 s; a loaded machine skips some (counted by the clock, never burst).
    assert!((150..=205).contains(&sent), "{a}");
    let h = &a["sim_head"];
    assert_eq!(h["profile"], "head3", "{h}");
    assert_eq!(h["profile_path"], head3.display().to_string());
    // A perfect in-process link: every frame reaches the head and is applied (the clock's
    // frames and the two neutral frames the session sends at shutdown).
    assert_eq!(h["frames_in"], sent + 2, "{h}");
    assert_eq!(h["frames_applied"], sent + 2, "{h}");
    assert_eq!(h["frames_corrupted_detected"], 0);
    assert_eq!(h["frames_corrupted_applied"], 0);
    assert_eq!(h["frames_stale_applied"], 0);
    assert!(h["hellos_answered"].as_u64().unwrap() >= 1, "{h}");
    assert!(h["telemetry_sent"].as_u64().unwrap() >= 5, "{h}");
    let names: Vec<&str> = h["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["jaw", "smile", "brows"]);
    // The host learned the head through the link: its Hello and Telemetry.
    assert_eq!(a["device"]["hello"]["channels"], 3, "{a}");
    assert!(a["device"]["telemetry"].is_object(), "{a}");

    let b = &sinks[1];
    assert_eq!(b["address"], "loopback://lossy?hb=0&head=1", "{b}");
    let h = &b["sim_head"];
    assert_eq!(h["profile"], "head12", "{h}");
    assert_eq!(h["link"], "latency=5ms,loss=0.2", "{h}");
    let sent = b["sent"].as_u64().unwrap();
    let lost = h["link_to_head"]["fap_frames"]["lost"].as_u64().unwrap();
    let applied = h["frames_applied"].as_u64().unwrap();
    // 20% loss: about 40 of ~200 frames lost, the rest applied, nothing damaged applied.
    assert!((10..=80).contains(&lost), "{h}");
    assert!(applied + lost <= sent + 2 && applied >= sent / 2, "{h}");
    assert_eq!(h["frames_corrupted_applied"], 0);
    assert_eq!(h["frames_stale_applied"], 0);
    assert_eq!(h["positions"].as_array().unwrap().len(), 12);
    assert!(h["latency_ms"]["p50"].as_f64().unwrap() >= 5.0, "{h}");
}

#[test]
fn stream_refuses_a_bad_simulated_head_before_fitting() {
    let out = fapstream(&[
        "stream",
        "--to",
        "loopback?link=loss=0.1",
        "--duration",
        "1s",
    ]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("add profile=PATH"),
        "{}",
        stderr(&out)
    );
    let out = fapstream(&[
        "stream",
        "--to",
        "loopback?profile=/nonexistent/head.toml",
        "--duration",
        "1s",
    ]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("/nonexistent/head.toml"),
        "{}",
        stderr(&out)
    );
    let head3 = head_path("head3.toml");
    let out = fapstream(&[
        "stream",
        "--to",
        &format!("loopback?profile={}&link=loss=7", head3.display()),
        "--duration",
        "1s",
    ]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("loss=7"), "{}", stderr(&out));
}
