//! `fapstream say` through the real binary: the Done-when command to a simulated
//! head12 on the loopback link, and the same sentence to `file://talk.fap?profile=xface`,
//! whose FAP 1 is read back by the FAP layer and by an independent reader written from
//! `../shared/reference/mpeg4-fap.md` §6.1 (four integers for FAP 1, six for FAP 2, one for
//! each other FAP whose mask bit is 1).

use std::path::Path;
use std::process::Command;

use super::cli_support::fapstream_bin;
use super::synthesise;
use fapstream::speech::viseme::{AA, PP};

const SENTENCE: &str = "Hello, I am a talking head";

/// The repository's head12 profile, absolute (the binary runs in a temporary directory).
fn head12() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/heads/head12.toml")
        .display()
        .to_string()
}

/// `fapstream say SENTENCE --expression smile --to TO EXTRA... --json` in `dir`.
fn say_sentence(dir: &Path, to: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["say", SENTENCE, "--expression", "smile", "--to", to];
    args.extend_from_slice(extra);
    args.push("--json");
    say_json(dir, &args)
}

/// Runs `fapstream args` in `dir`; its stdout as JSON.
fn say_json(dir: &Path, args: &[&str]) -> serde_json::Value {
    let out = Command::new(fapstream_bin())
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run fapstream");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "fapstream {args:?} failed:\n{err}");
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}):\n{err}"))
}

#[test]
fn the_done_when_command_talks_to_a_simulated_head12_in_sync() {
    if synthesise(SENTENCE).is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let to = format!("loopback?profile={}", head12());
    let v = say_sentence(dir.path(), &to, &[]);
    let speech = &v["speech"];
    let sync = &speech["lip_sync"];
    let (p50, max) = (
        sync["p50_ms"].as_f64().unwrap(),
        sync["max_ms"].as_f64().unwrap(),
    );
    eprintln!("lip sync: p50 {p50:.1} ms, max {max:.1} ms; {speech}");
    // The target: within 40 ms (a frame at 25 frames/s), p50 and max, measured by
    // speech::sync (each word's onset in the WAV's samples against the lips' gap as sent).
    // Measured at the commit of this line: p50 and max within 40 ms (see the README's
    // figures); the frames' phase against the audio changes from run to run, so the max
    // bound has 10 ms to spare, and a mouth a frame out of step fails it.
    assert!(p50 <= 40.0, "lip sync p50 beyond 40 ms: {sync}");
    assert!(max <= 50.0, "lip sync max beyond 50 ms: {sync}");
    let measured = sync["offsets_ms"].as_array().unwrap().len();
    let connected = sync["connected"].as_u64().unwrap() as usize;
    assert!(measured >= 3, "{measured} words measured: {sync}");
    assert_eq!(
        measured + connected + sync["unmeasured"].as_u64().unwrap() as usize,
        5,
        "{sync}"
    );
    // The audio is played, or the report says why not (this machine has no output device;
    // without the `audio` feature it says so), and the sync is then against the WAV.
    let audio = &speech["audio"];
    if audio["played"] == false {
        let why = audio["reason"].as_str().unwrap();
        assert!(!why.is_empty(), "{audio}");
        eprintln!("audio not played: {why}");
    } else {
        assert!(audio["frames_written"].as_u64().unwrap() > 0, "{audio}");
    }
    // The WAV is written where the command ran, and is espeak-ng's 22,050 Hz speech.
    let wav = fapstream::speech::wav::Audio::read_wav(&dir.path().join("say.wav")).unwrap();
    assert_eq!(wav.rate, 22050);
    let ms = speech["duration_ms"].as_f64().unwrap();
    assert!(
        (wav.duration_ms() - ms).abs() < 1.0,
        "{} vs {ms}",
        wav.duration_ms()
    );
    // The simulated head took the frames and answered.
    let sink = &v["sinks"][0];
    assert!(sink["sent"].as_u64().unwrap() > 25, "{sink}");
    assert!(
        sink["device_state"].is_object() || sink["sim_head"].is_object(),
        "{sink}"
    );
}

/// One frame as the independent reader sees it: frame number, FAP 1 fields (if masked in),
/// low-level values by FAP number.
#[derive(Debug, PartialEq)]
struct Frame {
    number: i64,
    fap1: Option<[i64; 4]>,
    values: Vec<(usize, i64)>,
}

/// Reads a `.fap` text as §6.1 describes it (header, then mask/value line pairs).
fn independent_read(text: &str) -> (f64, usize, Vec<Frame>) {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
    assert_eq!(header.len(), 4, "header {header:?}");
    assert!(header[0] == "2.1", "{header:?}");
    let fps: f64 = header[2].parse().unwrap();
    let count: usize = header[3].parse().unwrap();
    let mut frames = Vec::new();
    while let Some(mask_line) = lines.next() {
        let mask: Vec<bool> = mask_line
            .split(' ')
            .map(|t| match t {
                "0" => false,
                "1" => true,
                other => panic!("mask token {other:?}"),
            })
            .collect();
        assert_eq!(mask.len(), 68, "exactly 68 mask tokens (Xface)");
        let mut tok = lines
            .next()
            .expect("a value line after each mask line")
            .split(' ')
            .map(|t| t.parse::<i64>().expect("integers only (Greta)"));
        let number = tok.next().unwrap();
        let mut fap1 = None;
        let mut values = Vec::new();
        for (i, &on) in mask.iter().enumerate() {
            if !on {
                continue;
            }
            match i + 1 {
                1 => fap1 = Some([0; 4].map(|_| tok.next().unwrap())),
                2 => {
                    for _ in 0..6 {
                        tok.next().unwrap();
                    }
                }
                n => values.push((n, tok.next().unwrap())),
            }
        }
        assert!(tok.next().is_none(), "frame {number}: tokens left over");
        frames.push(Frame {
            number,
            fap1,
            values,
        });
    }
    (fps, count, frames)
}

#[test]
fn fap1_in_an_xface_fap_file_reads_back_the_same_in_two_readers() {
    let Some(u) = synthesise(SENTENCE) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("talk.fap");
    let to = format!("file://{}?profile=xface", path.display());
    say_sentence(dir.path(), &to, &["--people", "2"]);
    let text = std::fs::read_to_string(&path).unwrap();
    let (fps, count, mine) = independent_read(&text);
    assert_eq!(fps, 25.0);
    assert_eq!(count, mine.len());
    let theirs = fapstream::fap::text::read_fap_file(&path).unwrap().file;
    assert_eq!(theirs.frames.len(), mine.len());
    let mut selects = Vec::new();
    for (i, (a, b)) in mine.iter().zip(&theirs.frames).enumerate() {
        assert_eq!(a.number as usize, i, "frames numbered 0, 1, 2, ...");
        assert_eq!(a.number, b.number);
        for &(n, x) in &a.values {
            assert_eq!(
                i64::from(b.values.values[n - 1]),
                x,
                "frame {} FAP {n}",
                a.number
            );
        }
        // FAP 1 is sent while an utterance plays (the lead, the words, the last frame).
        let Some(f1) = a.fap1 else {
            assert!(!b.values.mask.contains(1));
            continue;
        };
        let v = &b.values.viseme;
        assert_eq!(
            f1,
            [v.select1, v.select2, v.blend, u8::from(v.def)].map(i64::from),
            "frame {}",
            a.number
        );
        assert!(
            (0..=14).contains(&f1[0]) && (0..=14).contains(&f1[1]) && (0..=63).contains(&f1[2])
        );
        selects.push(f1[0] as u8);
    }
    // The visemes play in the sentence's order: each of the utterance's visemes long enough
    // for a frame is FAP 1's select1 in some frame, and PP and AA are among them.
    let speech_frames = (u.duration_ms() / 40.0) as usize;
    assert!(
        selects.len() >= speech_frames,
        "FAP 1 in {} frames",
        selects.len()
    );
    assert!(
        selects.contains(&PP) && selects.contains(&AA),
        "{selects:?}"
    );
    // The jaw moves with the words while the smile holds: over the words (after the 200 ms
    // lead), the raised lip corners (FAP 12) stay above half their peak.
    let words: Vec<_> = theirs.frames[6..6 + speech_frames - 2]
        .iter()
        .map(|f| &f.values)
        .collect();
    let corner: Vec<i32> = words.iter().map(|v| v.values[11]).collect();
    let jaw: Vec<i32> = words.iter().map(|v| v.values[2]).collect();
    let peak = *corner.iter().max().unwrap();
    assert!(peak > 20, "no smile: {corner:?}");
    assert!(
        corner.iter().all(|&c| 2 * c > peak),
        "the smile dropped: {corner:?}"
    );
    let (lo, hi) = (jaw.iter().min().unwrap(), jaw.iter().max().unwrap());
    assert!(
        hi - lo > 100,
        "the jaw did not move with the words: {jaw:?}"
    );
    let mut at = 0;
    for p in u
        .phones
        .iter()
        .filter(|p| p.viseme != 0 && p.duration_ms() >= 80.0)
    {
        let found = selects[at..].iter().position(|&s| s == p.viseme);
        assert!(
            found.is_some(),
            "viseme {} ({}) after frame {at}: {selects:?}",
            p.viseme,
            p.symbol
        );
        at += found.unwrap();
    }
}

#[test]
fn pho_and_cues_inputs_talk_through_the_command() {
    let dir = tempfile::tempdir().unwrap();
    // An MBROLA .pho of "bob" (SAMPA, durations in ms, one pitch point) with no audio.
    let pho = dir.path().join("bob.pho");
    std::fs::write(&pho, "_ 100\nb 80 50 120\nQ 200\nb 90\n_ 100\n").unwrap();
    let fap = dir.path().join("bob.fap");
    let to = format!("file://{}?profile=xface", fap.display());
    let v = say_json(
        dir.path(),
        &[
            "say",
            "--pho",
            pho.to_str().unwrap(),
            "--to",
            &to,
            "--people",
            "2",
            "--json",
        ],
    );
    let speech = &v["speech"];
    assert_eq!(
        speech["visemes"],
        serde_json::json!(["PP", "oh", "PP"]),
        "{speech}"
    );
    assert!(
        speech["lip_sync"].is_null(),
        "no audio, no lip sync: {speech}"
    );
    let file = fapstream::fap::text::read_fap_file(&fap).unwrap().file;
    assert!(
        file.frames
            .iter()
            .any(|f| f.values.mask.contains(1) && f.values.viseme.select1 == PP),
        "no PP in FAP 1"
    );
    // Rhubarb cues (TSV) with a recording: silence, a tone under "A" (closed) then "D"
    // (open), silence; the lip sync is measured against that recording's samples.
    let rate = 22050u32;
    let ms = |n: u32| (n * rate / 1000) as usize;
    let mut samples = vec![0i16; ms(200)];
    samples.extend((0..ms(300)).map(|i| if i % 20 < 10 { 6000 } else { -6000 }));
    samples.extend(vec![0i16; ms(300)]);
    let wav = dir.path().join("rec.wav");
    fapstream::speech::wav::Audio { rate, samples }
        .write_wav(&wav)
        .unwrap();
    let cues = dir.path().join("rec.tsv");
    std::fs::write(&cues, "0.00\tX\n0.15\tA\n0.20\tD\n0.50\tX\n").unwrap();
    let v = say_json(
        dir.path(),
        &[
            "say",
            "--cues",
            cues.to_str().unwrap(),
            "--audio",
            wav.to_str().unwrap(),
            "--to",
            "loopback",
            "--one-way",
            "--people",
            "2",
            "--json",
        ],
    );
    let speech = &v["speech"];
    assert_eq!(
        speech["visemes"],
        serde_json::json!(["PP", "AA"]),
        "{speech}"
    );
    assert_eq!(
        speech["wav"],
        serde_json::Value::Null,
        "a recording is not rewritten"
    );
    let sync = &speech["lip_sync"];
    assert_eq!(sync["offsets_ms"].as_array().unwrap().len(), 1, "{sync}");
    assert!(sync["max_ms"].as_f64().unwrap() <= 40.0, "{sync}");
}
