//! A sink's own figures: published by the sink, carried by `SinkStatus::own`, serialised
//! under their key, and through the engine's status.

use std::time::{Duration, Instant};

use fapstream::engine::{ClockConfig, EngineConfig, FileSource, Pipeline};
use fapstream::protocol::FapValues;
use fapstream::sink::{OutFrame, SinkBase, StreamInfo, spawn};

use crate::probe::{Log, Probe};

#[test]
fn published_figures_reach_the_status_and_its_json() {
    let log = Log::default();
    let probe = Probe {
        tick_every: Some(Duration::from_millis(10)),
        ..Probe::new(&log)
    };
    let (_tx, rx) = crossbeam_channel::bounded::<OutFrame>(4);
    let handle = spawn(SinkBase::boxed(probe), rx, StreamInfo::default()).unwrap();
    let start = Instant::now();
    while handle.stats().own.is_none() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "nothing published"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = handle.shutdown();
    let own = status.own.clone().expect("figures");
    assert_eq!(own.key, "probe");
    let ticks = own.value["ticks"].as_u64().expect("ticks");
    assert!(ticks >= 1);
    assert_eq!(own.summary, format!("{ticks} ticks"));
    let json = serde_json::to_value(&status).unwrap();
    assert_eq!(json["probe"]["ticks"], ticks, "{json}");
    assert_eq!(json["address"], "probe://test");
    assert_eq!(
        json["offered"], 0,
        "the channel's side is flat in the JSON: {json}"
    );
}

fn frame(tick: u64) -> OutFrame {
    let mut v = FapValues::default();
    v.mask.set(3, true);
    v.values[2] = tick as i32;
    OutFrame::new(v, tick, tick * 40_000)
}

#[test]
fn a_recording_reports_its_file_and_the_frames_it_filled() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("take.fap");
    let address = format!("file://{}", path.display());
    let (tx, rx) = crossbeam_channel::bounded(16);
    let handle = fapstream::registry::sinks()
        .spawn(&address, rx, StreamInfo::default())
        .unwrap();
    // Ticks 0, 1 and 5: three skipped ticks are filled with the previous frame.
    for t in [0, 1, 5] {
        tx.send(frame(t)).unwrap();
    }
    drop(tx);
    let status = handle.shutdown();
    let own = status.own.clone().expect("the recording's figures");
    assert_eq!(own.key, "recording");
    assert_eq!(own.value["path"], path.display().to_string());
    assert_eq!(own.value["format"], "fap");
    assert_eq!(own.value["frames_written"], 6, "{own:?}");
    assert_eq!(own.value["frames_filled"], 3, "{own:?}");
    assert_eq!(own.value["closed"], true, "{own:?}");
    assert!(
        own.summary.contains("6 frames (3 filled), closed"),
        "{}",
        own.summary
    );
    let json = serde_json::to_value(&status).unwrap();
    assert_eq!(json["recording"]["frames_filled"], 3, "{json}");
}

#[test]
fn the_engine_status_carries_each_sinks_own_figures() {
    let dir = tempfile::tempdir().unwrap();
    let address = format!("file://{}", dir.path().join("run.fba").display());
    let frames: Vec<FapValues> = (0..40).map(|t| frame(t).values).collect();
    let cfg = EngineConfig {
        clock: ClockConfig {
            realtime: false,
            ..ClockConfig::at(200.0)
        },
        ..EngineConfig::default()
    };
    let source = FileSource::new(frames, 200.0).unwrap();
    let registry = fapstream::registry::sinks();
    let pipeline = Pipeline::start(
        Box::new(source),
        &registry,
        std::slice::from_ref(&address),
        &cfg,
    )
    .unwrap();
    let status = pipeline.wait();
    let sink = &status.sinks[0];
    assert_eq!(sink.address, address);
    let own = sink.own.as_ref().expect("figures in the engine's status");
    assert_eq!(own.value["format"], "fba");
    assert_eq!(
        own.value["frames_written"].as_u64(),
        Some(sink.sent + own.value["frames_filled"].as_u64().unwrap()),
        "{own:?}"
    );
    let json = serde_json::to_value(&status).unwrap();
    assert_eq!(json["sinks"][0]["recording"]["closed"], true, "{json}");
    assert_eq!(json["sinks"][0]["offered"], sink.channel.offered);
}
