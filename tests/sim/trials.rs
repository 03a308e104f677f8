//! Trials in virtual time: the acceptance criteria of the simulator.

use std::time::Instant;

use fapstream::sim::link::LinkSpec;
use fapstream::sim::trial::{TrialConfig, TrialSummary, run_trial};
use fapstream_protocol::{budget, samples};

use crate::common::{head, moving_face};

const ISSUE_LINK: &str = "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s";

fn trial(profile: &str, link: &str, secs: u64, seed: u64) -> TrialSummary {
    let config = TrialConfig {
        link: LinkSpec::parse(link).unwrap(),
        duration_us: secs * 1_000_000,
        fps: 100,
        seed,
        trace_interval_us: 0,
    };
    run_trial(&head(profile), &config, &mut moving_face)
        .unwrap()
        .summary
}

#[test]
fn the_issue_trial_applies_nothing_corrupted_or_stale_and_recovers() {
    let t0 = Instant::now();
    let s = trial("head12.toml", ISSUE_LINK, 10, 1);
    let wall = t0.elapsed().as_secs_f64();
    assert!(wall < 10.0, "a 10 s trial took {wall:.1} s of wall time");
    assert_eq!(s.frames_sent, 1000);
    assert_eq!(s.frames_corrupted_applied, 0, "{s:#?}");
    assert_eq!(s.frames_stale_applied, 0, "{s:#?}");
    // The faults were real: frames were damaged, caught, lost and reordered.
    assert!(
        s.frames_damaged > 0 && s.frames_corrupted_detected > 0,
        "{s:#?}"
    );
    assert!(s.frames_lost > 100, "{s:#?}");
    assert!(s.link_to_head.fap_frames.reordered > 10, "{s:#?}");
    assert!(
        s.frames_stale_dropped > 0,
        "reordered frames should arrive late: {s:#?}"
    );
    assert!(s.frames_applied > 500, "{s:#?}");
    assert!(s.watchdog_trips >= 1, "{s:#?}");

    // After the disconnect every channel is at neutral within the watchdog time plus its
    // slew time (1 ms: the trial's step).
    let o = &s.outages[0];
    let ttn = o.time_to_neutral_ms.expect("reached neutral");
    let slowest = s
        .channels
        .iter()
        .map(|c| c.slew_bound_ms)
        .fold(0.0, f64::max);
    assert!(
        ttn <= s.watchdog_timeout_ms + slowest + 1.0,
        "{ttn} ms > {} + {slowest}",
        s.watchdog_timeout_ms
    );
    for c in &s.channels {
        let at = c.neutral_after_ms.expect("channel reached neutral");
        assert!(
            at <= s.watchdog_timeout_ms + c.slew_bound_ms + 1.0,
            "{}: {at} ms",
            c.name
        );
    }
    assert!(o.watchdog_tripped_after_ms.unwrap() <= s.watchdog_timeout_ms + 1.0);
    assert!(
        o.actual_time_to_neutral_ms.is_some(),
        "servos never settled at neutral: {o:?}"
    );
    // After the link returns, streaming resumes within a second.
    let resumed = s.resumed_after_ms.expect("resumed");
    assert!(resumed < 1000.0, "resumed after {resumed} ms");
    assert_eq!(s.time_to_neutral_ms, o.time_to_neutral_ms);
    // Telemetry came back over the faulty link too.
    assert!(
        s.telemetry_received > 30 && s.telemetry_received < s.telemetry_sent,
        "{s:#?}"
    );
    assert!(s.device_hello_after_ms.is_some());
    assert!(s.latency_ms.p50 > 0.0 && s.latency_ms.p50 <= s.latency_ms.p99);
    assert!(
        s.channels
            .iter()
            .all(|c| c.rms_error > 0.0 && c.rms_error < 100.0),
        "{:#?}",
        s.channels
    );
}

#[test]
fn harsher_links_on_many_seeds_still_apply_nothing_bad() {
    for (i, link) in [
        "baud=115200,loss=0.2,ber=1e-3,reorder=0.2,dup=0.1",
        "can=classic,loss=0.02,ber=1e-3,reorder=0.2,dup=0.1",
        "can=fd,loss=0.2,ber=1e-3,reorder=0.2,dup=0.1,jitter=5ms",
        "loss=0.2,ber=1e-3,reorder=0.3,dup=0.2,jitter=20ms,latency=3ms",
    ]
    .iter()
    .enumerate()
    {
        for seed in 0..3 {
            let s = trial("head3.toml", link, 3, seed * 10 + i as u64);
            assert_eq!(s.frames_corrupted_applied, 0, "{link} seed {seed}: {s:#?}");
            assert_eq!(s.frames_stale_applied, 0, "{link} seed {seed}: {s:#?}");
            assert!(
                s.frames_corrupted_detected > 0,
                "{link}: nothing was damaged"
            );
            assert!(s.frames_applied > 0, "{link}: nothing applied");
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_summary_byte_for_byte() {
    let a = serde_json::to_string(&trial("head12.toml", ISSUE_LINK, 6, 7)).unwrap();
    let b = serde_json::to_string(&trial("head12.toml", ISSUE_LINK, 6, 7)).unwrap();
    assert_eq!(a, b);
    let c = serde_json::to_string(&trial("head12.toml", ISSUE_LINK, 6, 8)).unwrap();
    assert_ne!(a, c);
}

#[test]
fn at_115200_baud_full_frames_that_do_not_fit_are_dropped_at_the_sender() {
    let config = TrialConfig {
        link: LinkSpec::parse("baud=115200").unwrap(),
        duration_us: 5_000_000,
        fps: 100,
        seed: 1,
        trace_interval_us: 0,
    };
    let mut full = |_t: u64| Ok(samples::full_frame());
    let s = run_trial(&head("head3.toml"), &config, &mut full)
        .unwrap()
        .summary;
    let fits = budget::serial(137, 115_200).max_rate_hz;
    // Hello and Telemetry share nothing with the frames but the host's direction carries
    // the Hellos until the head answered: allow one frame per second for them.
    assert!(
        (s.applied_rate_hz - fits).abs() <= 1.0,
        "applied {}/s, §8: {fits:.1}/s",
        s.applied_rate_hz
    );
    assert!(s.frames_dropped_at_sender >= 70, "{s:#?}");
    let link = s.link_to_head.fap_frames;
    assert_eq!(link.offered, s.frames_sent);
    // Every frame offered was transmitted or dropped at the sender, except at most the one
    // waiting in the queue (queue=1) when the trial ended.
    assert!(
        s.frames_sent - (link.transmitted + link.dropped_at_sender) <= 1,
        "{link:?}"
    );
    assert!(s.frames_applied <= link.transmitted);
    assert_eq!(s.frames_corrupted_applied + s.frames_stale_applied, 0);
    // Queued frames are never old: the 99th percentile stays below three frame times.
    assert!(s.latency_ms.p99 < 3.0 * 1e3 / fits, "{:?}", s.latency_ms);
    assert_eq!(s.watchdog_trips, 0);
}
