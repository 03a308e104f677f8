//! The crash-safe recorder: a recording process killed at any moment leaves a file from
//! which every complete frame is read back; a normal close fixes the header's frame count;
//! a file cut at any byte yields every complete frame before the cut.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fapstream::fap::text::{
    FapFile, FapRecorder, Profile, WriteOptions, read_fap, read_fap_file, read_fap_strict,
    write_fap,
};
use fapstream::fap::{Expression, FapValues, Viseme};

const CHILD_ENV: &str = "FAPSTREAM_RECORDER_CHILD";

/// The deterministic frame `k` the child records.
fn frame(k: u64) -> FapValues {
    let mut v = FapValues::default();
    let k32 = (k % 10_000) as i32;
    v.set(3, k32 * 3 - 700);
    v.set(19, -k32);
    if !k.is_multiple_of(3) {
        v.set(48, k32 * 1000 - 99_999);
    }
    if k.is_multiple_of(4) {
        v.mask.set(1, true);
        v.viseme = Viseme {
            select1: (k % 15) as u8,
            select2: 2,
            blend: (k % 64) as u8,
            def: false,
        };
        v.mask.set(2, true);
        v.expression = Expression {
            select1: (k % 7) as u8,
            intensity1: 40,
            ..Expression::default()
        };
    }
    v
}

/// Runs in the child process only: records forever (the parent kills it).
#[test]
fn recorder_child() {
    let Ok(spec) = std::env::var(CHILD_ENV) else {
        return; // not the child: nothing to do
    };
    let (path, pause_us) = spec.split_once('|').expect("PATH|PAUSE_US");
    let pause = Duration::from_micros(pause_us.parse().expect("pause"));
    let opts = WriteOptions {
        profile: Profile::Xface,
        ..WriteOptions::default()
    };
    let mut rec = FapRecorder::create(Path::new(path), "killed", 25.0, &opts).expect("create");
    for k in 0.. {
        rec.record(&frame(k)).expect("record");
        if !pause.is_zero() {
            std::thread::sleep(pause);
        }
    }
}

fn complete_frames(path: &Path) -> usize {
    std::fs::read(path)
        .ok()
        .and_then(|b| read_fap(&b).ok())
        .map_or(0, |r| r.file.frames.len())
}

/// Starts the child recorder, lets it write, kills it (SIGKILL) and checks the file.
fn kill_mid_recording(pause_us: u64, min_frames: usize, extra_wait: Duration) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.fap");
    let exe = std::env::current_exe().unwrap();
    // The test's name in the test binary is its module path below the crate root.
    let child_test = match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::recorder_child"),
        None => "recorder_child".to_string(),
    };
    let mut child = Command::new(exe)
        .args([
            "--exact",
            child_test.as_str(),
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, format!("{}|{pause_us}", path.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while complete_frames(&path) < min_frames {
        assert!(Instant::now() < deadline, "child recorded too little");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(extra_wait);
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "the child must have been killed, not finished"
    );
    let r = read_fap_file(&path).unwrap();
    let n = r.file.frames.len();
    assert!(n >= min_frames, "{n} frames");
    for (k, f) in r.file.frames.iter().enumerate() {
        assert_eq!(f.number, k as i64);
        assert_eq!(f.values, frame(k as u64), "frame {k}");
    }
    // The header count was kept up to date: at most one frame short.
    let declared = r.file.header.declared_frames.unwrap();
    assert!(
        declared as usize == n || declared as usize + 1 == n,
        "{declared} vs {n}"
    );
    // Only deviations a kill can cause (and the FAP 1/2 note of the xface profile).
    for w in &r.warnings {
        let c = w.first.deviation.code();
        assert!(
            [
                "truncated_frame",
                "frame_count_mismatch",
                "frame_number_beyond_count",
                "high_level_faps",
                "no_final_newline",
            ]
            .contains(&c),
            "unexpected {w}"
        );
    }
}

#[test]
fn killed_recording_keeps_every_complete_frame() {
    // Slow recorder: killed between frames most of the time.
    kill_mid_recording(2000, 20, Duration::from_millis(3));
    // Full speed: killed mid-write with high probability, at varying points.
    for wait_ms in [0, 1, 7] {
        kill_mid_recording(0, 50, Duration::from_millis(wait_ms));
    }
}

#[test]
fn normal_close_fixes_the_header_count() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("closed.fap");
    let mut rec = FapRecorder::create(&path, "closed", 25.0, &WriteOptions::default()).unwrap();
    for k in 0..12 {
        rec.record(&frame(k)).unwrap();
    }
    assert_eq!(rec.finish().unwrap(), 12);
    let bytes = std::fs::read(&path).unwrap();
    let head = String::from_utf8_lossy(&bytes[..bytes.iter().position(|&b| b == b'\n').unwrap()])
        .into_owned();
    assert_eq!(head.trim_end(), "2.1 closed 25 12");
    let file = read_fap_strict(&bytes).unwrap();
    assert_eq!(file.frames.len(), 12);
    assert_eq!(file.header.declared_frames, Some(12));
    // Dropping a recorder without finish still fixes the count.
    let path2 = dir.path().join("dropped.fap");
    {
        let mut rec =
            FapRecorder::create(&path2, "dropped", 25.0, &WriteOptions::default()).unwrap();
        for k in 0..3 {
            rec.record(&frame(k)).unwrap();
        }
    }
    let r = read_fap_file(&path2).unwrap();
    assert_eq!(r.file.header.declared_frames, Some(3));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    // Greta recordings must be at 25 fps.
    let greta = WriteOptions {
        profile: Profile::Greta,
        ..WriteOptions::default()
    };
    assert!(FapRecorder::create(&dir.path().join("g.fap"), "g", 10.0, &greta).is_err());
}

/// Byte offsets just after each frame's value line in `bytes` (LF or CRLF).
fn frame_ends(bytes: &[u8]) -> Vec<usize> {
    let nl: Vec<usize> = bytes
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'\n')
        .map(|(i, _)| i + 1)
        .collect();
    // Line 1 is the header; lines 3, 5, ... end frames.
    nl.iter().skip(2).step_by(2).copied().collect()
}

fn check_every_cut(bytes: &[u8], frames: &[FapValues]) {
    let ends = frame_ends(bytes);
    assert_eq!(ends.len(), frames.len());
    for cut in 0..=bytes.len() {
        let part = &bytes[..cut];
        let Ok(r) = read_fap(part) else {
            assert_eq!(cut, 0, "only the empty prefix may be rejected");
            continue;
        };
        let complete = ends.iter().filter(|&&e| e <= cut).count();
        let got = r.file.frames.len();
        assert!(
            got == complete || got == complete + 1,
            "cut {cut}: {got} frames, {complete} complete"
        );
        for (k, f) in r.file.frames.iter().take(complete).enumerate() {
            assert_eq!(f.values, frames[k], "cut {cut}, frame {k}");
        }
        if got == complete + 1 {
            // An unterminated last line with the right token count: accepted, but flagged.
            let codes = r.warning_codes();
            assert!(codes.contains(&"no_final_newline"), "cut {cut}: {codes:?}");
        }
    }
}

#[test]
fn a_file_cut_at_any_byte_yields_every_complete_frame() {
    let frames: Vec<FapValues> = (0..14).map(frame).collect();
    let file = FapFile::from_values("cut", 25.0, frames.clone());
    for profile in [Profile::Xface, Profile::Greta] {
        let opts = WriteOptions {
            profile,
            ..WriteOptions::default()
        };
        let (bytes, _) = write_fap(&file, &opts);
        let want: Vec<FapValues> = read_fap(&bytes).unwrap().file.values().copied().collect();
        check_every_cut(&bytes, &want);
        // The same file with CRLF line ends.
        let crlf: Vec<u8> = String::from_utf8(bytes)
            .unwrap()
            .replace('\n', "\r\n")
            .into_bytes();
        check_every_cut(&crlf, &want);
    }
}
