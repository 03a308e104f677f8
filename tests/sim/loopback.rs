//! A simulated head on the in-process `loopback` link (`sim::loopback::attach`): the host
//! side is opened through the real sink registry, streams a smile at 100 Hz in real time,
//! learns the head's identity and hears its Telemetry; the head applies the frames (none
//! corrupted on a lossy link) and returns to neutral when the host shuts down or goes
//! silent.

use std::time::{Duration, Instant};

use fapstream::head::{HeadOptions, Profile};
use fapstream::sim::head::sim_identity;
use fapstream::sim::loopback::LoopbackSim;
use fapstream::sim::realtime::RealTimeSummary;
use fapstream::sink::OutFrame;

use super::common::{Rig, moving_face, start_rig};

/// Frame rate of the stream.
const RATE_HZ: f64 = 100.0;
/// Frames streamed: 1.2 s, so the smile (peaking at 1 s) is well under way.
const FRAMES: u64 = 120;
/// Lenient bound for the head to come back to neutral: head3's watchdog (150 ms) plus the
/// slowest slew back from the smile (a few hundred ms), with room for a loaded machine.
const NEUTRAL_WITHIN: Duration = Duration::from_secs(2);

fn start(endpoint: &str, spec: &str, seed: u64) -> Rig {
    start_rig(endpoint, spec, seed, HeadOptions::default(), None, RATE_HZ)
}

/// Neutral position of each channel.
fn neutrals(profile: &Profile) -> Vec<f32> {
    profile
        .channels
        .iter()
        .map(|c| c.config.range.neutral)
        .collect()
}

/// Largest distance of any commanded position from its neutral.
fn off_neutral(profile: &Profile, s: &RealTimeSummary) -> f32 {
    assert_eq!(s.commanded.len(), profile.channels.len(), "{s:?}");
    s.commanded
        .iter()
        .zip(neutrals(profile))
        .map(|(c, n)| (c - n).abs())
        .fold(0.0, f32::max)
}

/// Waits (up to `NEUTRAL_WITHIN`) until every commanded position is back at neutral;
/// returns how long it took, or the last summary.
fn until_neutral(profile: &Profile, sim: &LoopbackSim) -> Result<Duration, Box<RealTimeSummary>> {
    let from = Instant::now();
    while from.elapsed() < NEUTRAL_WITHIN {
        if off_neutral(profile, &sim.summary()) < 0.5 {
            return Ok(from.elapsed());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let s = sim.summary();
    if off_neutral(profile, &s) < 0.5 {
        Ok(from.elapsed())
    } else {
        Err(Box::new(s))
    }
}

impl Rig {
    /// Streams the moving face at `RATE_HZ` in real time; returns the largest distance
    /// from neutral the head's commanded positions reached meanwhile.
    fn stream_smile(&self) -> f32 {
        let period = Duration::from_secs_f64(1.0 / RATE_HZ);
        let start = Instant::now();
        let mut furthest = 0.0f32;
        for i in 0..FRAMES {
            if let Some(wait) = (start + period * i as u32).checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            let ts = (i as f64 * 1e6 / self.stream.rate_hz) as u64;
            let values = moving_face(ts).expect("synthetic face");
            self.tx
                .send(OutFrame::new(values, i, ts))
                .expect("sink worker alive");
            furthest = furthest.max(off_neutral(&self.profile, &self.sim.summary()));
        }
        furthest
    }

    /// The host learned the simulated head's identity from its Hello and heard Telemetry.
    fn check_device_seen(&self) {
        let device = self.handle.device().expect("the host heard the device");
        let hello = device
            .hello
            .as_ref()
            .expect("the head's Hello reached the host");
        assert_eq!(hello.identity, sim_identity(&self.profile), "{device:?}");
        assert_eq!(
            usize::from(hello.channel_count),
            self.profile.channels.len()
        );
        assert_eq!(hello.max_rate_hz, self.profile.max_rate_hz);
        assert!(device.identity.is_some(), "{device:?}");
        assert!(device.telemetry.is_some(), "no Telemetry: {device:?}");
    }
}

#[test]
fn a_clean_link_follows_the_smile_and_goes_neutral_at_shutdown() {
    let rig = start("clean", "", 1);
    let furthest = rig.stream_smile();
    std::thread::sleep(Duration::from_millis(100));
    rig.check_device_seen();
    let s = rig.sim.summary();
    assert_eq!(s.frames_in, FRAMES, "{s:?}");
    assert!(
        s.frames_applied >= FRAMES * 9 / 10,
        "a perfect link loses no frame: {s:?}"
    );
    assert_eq!(s.frames_corrupted_detected, 0, "{s:?}");
    assert_eq!(
        (s.frames_corrupted_applied, s.frames_stale_applied),
        (0, 0),
        "{s:?}"
    );
    assert!(s.hellos_answered >= 1 && s.telemetry_sent >= 5, "{s:?}");
    assert!(
        furthest > 50.0,
        "the head barely moved ({furthest} µs): {s:?}"
    );
    assert_eq!(s.mode, 1, "following: {s:?}");
    assert_eq!(
        s.watchdog_trips, 0,
        "a 100 Hz stream keeps the watchdog fed: {s:?}"
    );

    // Shutdown sends neutral key frames: the head slews back and keeps following.
    let applied_before = s.frames_applied;
    let stats = rig.handle.shutdown();
    assert_eq!(stats.frames_in, FRAMES, "{stats:?}");
    let took = until_neutral(&rig.profile, &rig.sim)
        .unwrap_or_else(|s| panic!("still off neutral {NEUTRAL_WITHIN:?} after shutdown: {s:?}"));
    let s = rig.sim.stop();
    assert!(
        s.frames_applied > applied_before,
        "the neutral key frames were applied: {s:?}"
    );
    eprintln!(
        "clean: {} of {} frames applied, furthest {furthest:.0} µs, neutral {took:?} after \
         shutdown, latency {:?}",
        s.frames_applied, s.frames_in, s.latency_ms
    );
}

#[test]
fn a_lossy_link_applies_no_corrupted_frame_and_the_watchdog_parks_a_silent_host() {
    let rig = start("lossy", "latency=5ms,loss=0.2,ber=1e-4", 7);
    let furthest = rig.stream_smile();
    std::thread::sleep(Duration::from_millis(100));
    rig.check_device_seen();
    let s = rig.sim.summary();
    assert_eq!(s.frames_offered, FRAMES, "{s:?}");
    let down = s.link_to_head.messages;
    assert!(
        down.lost > 0 && down.damaged > 0,
        "the link was lossy and damaged frames: {s:?}"
    );
    assert!(
        s.frames_corrupted_detected > 0,
        "the head's receiver caught damaged messages: {s:?}"
    );
    assert_eq!(
        s.frames_corrupted_applied, 0,
        "a corrupted frame was applied: {s:?}"
    );
    assert_eq!(s.frames_stale_applied, 0, "{s:?}");
    assert!(
        s.frames_applied >= FRAMES / 2 && s.frames_applied < FRAMES,
        "about 80 % of the frames get through: {s:?}"
    );
    assert!(
        furthest > 50.0,
        "the head barely moved ({furthest} µs): {s:?}"
    );
    // The spec's 5 ms latency is applied between hand-in and application (measured on the
    // simulator's clock, which follows the real one).
    assert!(
        (4.9..10.0).contains(&s.latency_ms.p50),
        "hand-in to application: {:?}",
        s.latency_ms
    );

    // The host stays connected (heartbeats go on) but sends no more frames: the head's
    // frame watchdog brings it back to neutral.
    let took = until_neutral(&rig.profile, &rig.sim).unwrap_or_else(|s| {
        panic!("still off neutral {NEUTRAL_WITHIN:?} after the frames stopped: {s:?}")
    });
    let s = rig.sim.summary();
    assert!(s.watchdog_trips >= 1, "{s:?}");
    assert_eq!(s.mode, 2, "in watchdog mode: {s:?}");
    let stats = rig.handle.shutdown();
    assert_eq!(stats.frames_in, FRAMES, "{stats:?}");
    let s = rig.sim.stop();
    assert_eq!(s.frames_corrupted_applied, 0, "{s:?}");
    eprintln!(
        "lossy: {} of {} frames applied, {} rejected, {} lost, furthest {furthest:.0} µs, \
         neutral {took:?} after the last frame, latency {:?}",
        s.frames_applied, s.frames_in, s.frames_corrupted_detected, down.lost, s.latency_ms
    );
}
