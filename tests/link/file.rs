//! `file://` recordings read back by the FAP layer's readers: `.fap` and `.fba` equal to what
//! was streamed; a recording whose process is killed still readable up to its last frame.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use fapstream::fap::fba::{FbaOptions, decode_fba, encode_fba};
use fapstream::fap::text::{FapFile, read_fap_file};

use super::common::{pace, stream, values, wait_for};

fn record(address: &str, n: u64) -> fapstream::sink::SinkStatus {
    let s = stream(50.0);
    let (tx, frames) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(address, frames, s.clone())
        .unwrap();
    assert!(!handle.supports_commands());
    assert!(
        handle
            .command(fapstream::sink::HeadCommand::Neutral)
            .is_err()
    );
    pace(&tx, 0..n, Duration::ZERO, &s);
    handle.shutdown()
}

#[test]
fn fap_recording_reads_back_equal() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.fap");
    let stats = record(&format!("file://{}", path.display()), 40);
    assert_eq!((stats.frames_in, stats.sent), (40, 40), "{stats:?}");
    assert!(stats.bytes > 0);
    let out = read_fap_file(&path).unwrap();
    assert!(out.warnings.is_empty(), "{:?}", out.warnings);
    assert_eq!(out.file.header.fps, 50.0);
    assert_eq!(out.file.header.declared_frames, Some(40));
    let read: Vec<_> = out.file.values().copied().collect();
    assert_eq!(read, (0..40).map(values).collect::<Vec<_>>());
}

#[test]
fn fba_recording_matches_the_reference_encoder() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.fba");
    let stats = record(&format!("file://{}?intra=10", path.display()), 40);
    assert_eq!(stats.sent, 40);
    let bytes = std::fs::read(&path).unwrap();
    let reference = FapFile::from_values("link-test", 50.0, (0..40).map(values));
    let (expected, _) = encode_fba(
        &reference,
        &FbaOptions {
            fap_quant: 1,
            intra_period: 10,
        },
    );
    assert_eq!(
        bytes, expected,
        "frame-by-frame recording = whole-file encoding"
    );
    let stream = decode_fba(&bytes).unwrap();
    assert!(stream.complete);
    assert_eq!(stream.frames.len(), 40);
    assert_eq!(stream.fps, 50.0);
}

#[test]
fn a_missing_directory_is_a_clear_error() {
    let (_tx, frames) = crossbeam_channel::bounded(1);
    let err = fapstream::registry::sinks()
        .spawn("file:///no/such/dir/rec.fap", frames, stream(25.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("/no/such/dir/rec.fap"), "{err}");
}

/// The child half of [`killed_recordings_stay_readable`]: records `FRAMES` frames to both
/// files, waits until they are written, and aborts (no shutdown, no destructors).
#[test]
#[ignore = "run by killed_recordings_stay_readable in a child process"]
fn crash_child() {
    let Ok(dir) = std::env::var("FAPSTREAM_CRASH_DIR") else {
        return;
    };
    let dir = Path::new(&dir);
    let s = stream(50.0);
    let registry = fapstream::registry::sinks();
    let mut handles = Vec::new();
    let mut senders = Vec::new();
    for name in ["crash.fap", "crash.fba"] {
        let (tx, frames) = crossbeam_channel::bounded(64);
        let address = format!("file://{}", dir.join(name).display());
        handles.push(registry.spawn(&address, frames, s.clone()).unwrap());
        senders.push(tx);
    }
    for tx in &senders {
        pace(tx, 0..FRAMES, Duration::ZERO, &s);
    }
    for h in &handles {
        assert!(wait_for(Duration::from_secs(5), || h.stats().sent == FRAMES));
    }
    std::process::abort();
}

const FRAMES: u64 = 33;

#[test]
fn killed_recordings_stay_readable() {
    let dir = tempfile::tempdir().unwrap();
    let status = Command::new(std::env::current_exe().unwrap())
        .args(["file::crash_child", "--exact", "--ignored", "--nocapture"])
        .env("FAPSTREAM_CRASH_DIR", dir.path())
        .output()
        .unwrap();
    assert!(!status.status.success(), "the child aborts");
    let fap = read_fap_file(&dir.path().join("crash.fap")).unwrap();
    let read: Vec<_> = fap.file.values().copied().collect();
    assert_eq!(read, (0..FRAMES).map(values).collect::<Vec<_>>());
    let bytes = std::fs::read(dir.path().join("crash.fba")).unwrap();
    let fba = decode_fba(&bytes).unwrap();
    assert!(!fba.complete, "no end code: the process died");
    assert_eq!(fba.frames.len() as u64, FRAMES, "{:?}", fba.error);
    let reference = decode_fba(
        &encode_fba(
            &FapFile::from_values("x", 50.0, (0..FRAMES).map(values)),
            &FbaOptions::default(),
        )
        .0,
    )
    .unwrap();
    for (got, want) in fba.frames.iter().zip(&reference.frames) {
        assert_eq!(got.values, want.values);
    }
}
