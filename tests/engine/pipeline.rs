//! The pipeline with real sink workers: a sink that never reads its channel stalls neither
//! the clock nor the other sinks; the newest frame replaces the oldest, counted; key frames
//! come at the configured interval.

use std::time::Duration;

use fapstream::engine::{ClockConfig, EngineConfig, FileSource, Pipeline};
use fapstream::fap::FapValues;

use crate::support::test_registry;

fn ramp(n: usize) -> Vec<FapValues> {
    (0..n)
        .map(|i| {
            let mut v = FapValues::default();
            v.mask.set(3, true);
            v.values[2] = i as i32;
            v
        })
        .collect()
}

#[test]
fn a_stalled_sink_stalls_nothing_else() {
    let (registry, got, release) = test_registry();
    let cfg = EngineConfig {
        clock: ClockConfig {
            realtime: false,
            ..ClockConfig::at(200.0)
        },
        queue_depth: 4,
        key_interval: Duration::from_millis(250),
        ..EngineConfig::default()
    };
    // One second of frames at 200 Hz.
    let source = FileSource::new(ramp(200), 200.0).unwrap();
    let addresses = vec!["stall".to_string(), "record".to_string()];
    let pipeline = Pipeline::start(Box::new(source), &registry, &addresses, &cfg).unwrap();
    while pipeline.is_running() {
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = pipeline.status();
    drop(release); // let the stalled worker end so that shutdown does not wait for it
    let status_end = pipeline.wait();

    let c = &status.clock;
    assert!(c.ticks + c.skipped >= 195 && c.ticks <= 200, "{c:?}");
    assert!(c.skipped <= 20, "clock skipped {} ticks", c.skipped);
    assert!(
        c.lateness.p50_us < 2000.0,
        "median lateness {} µs",
        c.lateness.p50_us
    );

    let stalled = &status.sinks[0];
    assert_eq!(stalled.address, "stall");
    assert_eq!(stalled.channel.offered, c.ticks);
    assert_eq!(stalled.frames_in, 0);
    // Its channel filled after 4 frames; from then on every frame replaced the oldest.
    assert_eq!(stalled.channel.replaced_oldest, c.ticks - 4, "{stalled:?}");
    assert_eq!(stalled.channel.rejected, 0);

    let recorded = got.lock().unwrap().clone();
    assert_eq!(
        recorded.len() as u64,
        c.ticks,
        "the healthy sink got every frame"
    );
    assert_eq!(status_end.sinks[1].sent, c.ticks);
    // In order, each the frame of its tick (the file's frame i at tick i).
    for (_, f) in &recorded {
        assert_eq!(f.values.values[2] as u64, f.tick);
    }
    // Evenly spaced: 5 ms apart on average over the run.
    let span = recorded.last().unwrap().0 - recorded[0].0;
    let mean = span.as_secs_f64() / (recorded.len() - 1) as f64;
    assert!((0.004..0.007).contains(&mean), "mean spacing {mean} s");
    // Key frames: tick 0 (a mask change from nothing) and then every 50 ticks.
    let keys: Vec<u64> = recorded
        .iter()
        .filter(|(_, f)| f.key_frame)
        .map(|(_, f)| f.tick)
        .collect();
    assert_eq!(keys.first(), Some(&0));
    // Each is the first frame sent at or after 50 ticks since the one before (skipped ticks
    // may push it later, never earlier).
    let mut last_key = 0;
    for (_, f) in &recorded {
        if f.key_frame {
            assert!(
                f.tick == 0 || f.tick >= last_key + 50,
                "key frames {keys:?}"
            );
            last_key = f.tick;
        } else {
            assert!(
                f.tick < last_key + 50,
                "no key frame by tick {}: {keys:?}",
                f.tick
            );
        }
    }
}

#[test]
fn a_bad_address_starts_nothing() {
    let (registry, _, _release) = test_registry();
    let source = FileSource::new(ramp(10), 100.0).unwrap();
    let addresses = vec!["record".to_string(), "nosuch://x".to_string()];
    let err = Pipeline::start(
        Box::new(source),
        &registry,
        &addresses,
        &EngineConfig::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("nosuch"), "{err}");
}
