//! The findings of issue #24, fixed, on the real sample files (`../shared/data/fap-samples`,
//! SKIPPED where absent) through the real binary's `fap convert` and `stream`:
//! - the `greta` profile writes 68 mask tokens (69 only as `greta69`), resamples to 25 fps,
//!   and never writes FAP 1/2;
//! - `--source vreng` (or a 2.0 file, detected) turns VREng's 2.0 values into 2.1 meaning;
//! - a non-integer rate is resampled to an integer one (`fap convert`) or refused with a
//!   clear message (a live recording), never rounded silently;
//! - each profile's help says which readers take it.

use std::path::{Path, PathBuf};

use fapstream::fap::text::{FapFile, Profile, WriteOptions, read_fap, read_fap_file, write_fap};
use fapstream_protocol::FapValues;

use crate::cli_support::{fapstream, fapstream_ok, stderr};

fn sample(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/fap-samples")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        println!("SKIPPED: ../shared/data/fap-samples/{name} not found");
        None
    }
}

fn convert(input: &Path, output: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "fap",
        "convert",
        input.to_str().unwrap(),
        output.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    stderr(&fapstream_ok(&args))
}

fn mask_lines(text: &str) -> Vec<&str> {
    text.lines().skip(1).step_by(2).collect()
}

fn read(path: &Path) -> FapFile {
    read_fap_file(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .file
}

#[test]
fn the_greta_profile_writes_68_tokens_at_25_fps_and_greta69_only_when_asked() {
    let Some(greta) = sample("greta_AU_Interpolation_1131.fap") else {
        return;
    };
    let Some(joy) = sample("vreng_joy.fap") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // Greta's own file (69 tokens, a name with spaces) written for every reader.
    let out = dir.path().join("greta.fap");
    convert(&greta, &out, &["--profile", "greta"]);
    let text = std::fs::read_to_string(&out).unwrap();
    let masks = mask_lines(&text);
    assert!(!masks.is_empty());
    for m in &masks {
        assert_eq!(m.split(' ').count(), 68, "{m:?}");
    }
    assert_eq!(read(&out).frames[0].values, read(&greta).frames[0].values);
    // greta69 on request: 69 tokens, the same values for Greta.
    let out69 = dir.path().join("greta69.fap");
    convert(&greta, &out69, &["--profile", "greta69"]);
    let text69 = std::fs::read_to_string(&out69).unwrap();
    assert!(
        mask_lines(&text69)
            .iter()
            .all(|m| m.split(' ').count() == 69)
    );
    assert_eq!(read(&out69).frames[0].values, read(&greta).frames[0].values);

    // VREng's joy.fap is 10 fps, 20 frames: Greta would play it 2.5 times too fast, so the
    // profile resamples it to 25 fps, saying so: samples from the first to the last (1.9 s),
    // both ends included, are 48 frames.
    let out = dir.path().join("joy_greta.fap");
    let note = convert(&joy, &out, &["--profile", "greta"]);
    assert!(
        note.contains("resampled 20 frames at 10 fps to 48 frames at 25 fps"),
        "{note}"
    );
    let f = read(&out);
    assert_eq!((f.header.fps, f.frames.len()), (25.0, 48));
    let src = read(&joy);
    // Frame 10 at 25 fps is t = 0.4 s, frame 4 of the source.
    assert_eq!(f.frames[10].values.get(31), src.frames[4].values.get(31));
}

#[test]
fn the_greta_profile_never_writes_fap_1_or_2() {
    let dir = tempfile::tempdir().unwrap();
    let mut v = FapValues::default();
    v.set(3, 120);
    v.set(19, -40);
    v.mask.set(1, true);
    v.mask.set(2, true);
    let file = FapFile::from_values("visemes", 25.0, [v, v]);
    let xface = WriteOptions {
        profile: Profile::Xface,
        xface_fapu: None,
    };
    let (bytes, _) = write_fap(&file, &xface);
    let input = dir.path().join("visemes.fap");
    std::fs::write(&input, &bytes).unwrap();
    assert!(
        read(&input).frames[0].values.mask.contains(1),
        "the input has FAP 1"
    );
    for profile in ["greta", "greta69"] {
        let out = dir.path().join(format!("{profile}.fap"));
        convert(&input, &out, &["--profile", profile]);
        let text = std::fs::read_to_string(&out).unwrap();
        for m in mask_lines(&text) {
            assert!(m.starts_with("0 0 1 "), "{profile}: {m:?}");
        }
        // One token per masked FAP (what Greta reads): the frame number and two values.
        let values = text.lines().nth(2).unwrap();
        assert_eq!(
            values.split_whitespace().count(),
            3,
            "{profile}: {values:?}"
        );
        assert_eq!(read(&out).frames[0].values.get(19), Some(-40));
    }
}

/// VREng divides a 2.0 file's values by 20: converted for VREng's meaning, `eyes.fap`'s
/// frame 5 FAP 19 of 1080 becomes 54. `eyes.fap` itself is not among the samples, so the 2.0
/// file is a real VREng sample (joy.fap) with its header's version set to 2.0, plus the
/// frame of `eyes.fap` the finding names.
#[test]
fn vreng_2_0_values_are_converted_to_2_1_meaning() {
    let Some(joy) = sample("vreng_joy.fap") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(&joy).unwrap();
    let v20 = dir.path().join("joy20.fap");
    std::fs::write(&v20, text.replacen("2.1", "2.0", 1)).unwrap();
    let src = read(&joy);
    for (extra, divided) in [
        (&["--source", "vreng"][..], true),
        (&[][..], true),
        (&["--source", "auto"][..], true),
        (&["--source", "standard"][..], false),
    ] {
        let out = dir.path().join("out.fap");
        let note = convert(&v20, &out, extra);
        let f = read(&out);
        assert_eq!(f.header.version, "2.1");
        assert_eq!(f.frames.len(), src.frames.len());
        for (a, b) in f.frames.iter().zip(&src.frames) {
            for n in b.values.mask.iter() {
                let want = b.values.get(n).unwrap();
                let want = if divided {
                    (f64::from(want) / 20.0).round() as i32
                } else {
                    want
                };
                assert_eq!(a.values.get(n), Some(want), "{extra:?} FAP {n}");
            }
        }
        assert_eq!(note.contains("divided by 20"), divided, "{extra:?}: {note}");
    }
    // A 2.1 VREng file means what it says: --source vreng leaves it.
    let out = dir.path().join("joy21.fap");
    let note = convert(&joy, &out, &["--source", "vreng"]);
    assert_eq!(read(&out).frames[5].values, src.frames[5].values, "{note}");

    // eyes.fap's frame 5 (numbered 1.. as VREng writes it), FAP 19 = 1080.
    let mask: Vec<&str> = (1..=68).map(|n| if n == 19 { "1" } else { "0" }).collect();
    let mask = mask.join(" ");
    let eyes: String = std::iter::once("2.0 eyes 25 6\n".to_string())
        .chain((1..=6).map(|i| format!("{mask}\n{i} {}\n", if i == 5 { 1080 } else { 0 })))
        .collect();
    let input = dir.path().join("eyes.fap");
    std::fs::write(&input, eyes).unwrap();
    let out = dir.path().join("eyes21.fap");
    convert(&input, &out, &["--source", "vreng"]);
    assert_eq!(read(&out).frames[4].values.get(19), Some(54));
}

#[test]
fn a_non_integer_rate_is_resampled_or_refused_never_rounded() {
    let Some(joy) = sample("vreng_joy.fap") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // joy.fap at 12.5 fps: 20 frames, 1.6 s.
    let text = std::fs::read_to_string(&joy).unwrap();
    let input = dir.path().join("joy125.fap");
    std::fs::write(&input, text.replacen(" 10 ", " 12.5 ", 1)).unwrap();
    assert_eq!(read(&input).header.fps, 12.5);
    for profile in ["safe", "xface"] {
        let out = dir.path().join(format!("{profile}.fap"));
        let note = convert(&input, &out, &["--profile", profile]);
        let f = read(&out);
        assert_eq!(f.header.fps, 13.0, "{profile}");
        assert!(
            note.contains("resampled 20 frames at 12.5 fps to"),
            "{note}"
        );
        // The same 1.52 s (frame 0 to frame 19) at 13 fps: 20 frames.
        assert!((20..=21).contains(&f.frames.len()), "{}", f.frames.len());
    }
    // visage takes any rate as it is.
    let out = dir.path().join("visage.fap");
    convert(&input, &out, &["--profile", "visage"]);
    assert_eq!(read(&out).header.fps, 12.5);

    // A live recording cannot be resampled: the 12.5 fps file relayed into a .fap
    // recording is refused, with what to do instead.
    let rec = dir.path().join("live.fap");
    let from = format!("file://{}", input.display());
    let to = format!("file://{}", rec.display());
    let out = fapstream(&["relay", "--from", &from, "--to", &to, "--no-realtime"]);
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(
        e.contains("integer frame rate") && e.contains("12.5"),
        "{e}"
    );
    assert!(e.contains("fap convert"), "{e}");
    // A clock rate is a whole number wherever it is given.
    for args in [
        &["stream", "--to", &to, "--fps", "12.5"][..],
        &["relay", "--from", &from, "--to", &to, "--fps", "12.5"][..],
    ] {
        let out = fapstream(args);
        assert!(!out.status.success());
        assert!(
            stderr(&out).contains("whole number"),
            "{args:?}: {}",
            stderr(&out)
        );
    }
}

#[test]
fn every_profile_s_help_names_the_readers_that_take_it() {
    let help = String::from_utf8(fapstream_ok(&["fap", "convert", "--help"]).stdout).unwrap();
    // Wrapped lines joined: each value's description up to the next value.
    let flat = help.split_whitespace().collect::<Vec<_>>().join(" ");
    for (profile, readers) in [
        ("safe", "Xface, Greta, VREng and the visage encoder"),
        ("xface", "read by Xface and the visage encoder"),
        ("greta", "read by every reader"),
        ("greta69", "Greta only"),
        ("visage", "read by the visage encoder and Xface"),
    ] {
        let at = flat
            .find(&format!("- {profile}: "))
            .unwrap_or_else(|| panic!("{profile} not in:\n{help}"));
        let text = &flat[at + 3..];
        let text = &text[..text.find(" - ").unwrap_or(text.len())];
        assert!(text.contains(readers), "{profile}: {text}");
    }
    assert!(help.contains("breaks other readers"), "{help}");
}

#[test]
fn a_greta_reader_reads_the_68_token_output_of_every_sample_alike() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "copperdong-xface_test.fap",
        "xface-new_joy.fap",
        "vreng_sad.fap",
        "greta_AU_Interpolation_1131.fap",
    ] {
        let Some(p) = sample(name) else { return };
        let out = dir.path().join(name);
        convert(&p, &out, &["--profile", "greta"]);
        let text = std::fs::read_to_string(&out).unwrap();
        // Greta's reader: header skipped, then line pairs.
        let body = text.split_once('\n').unwrap().1;
        let greta = crate::greta_peer::greta_reads(body);
        let ours = read_fap(text.as_bytes()).unwrap().file;
        assert_eq!(greta.len(), ours.frames.len(), "{name}");
        for (g, o) in greta.iter().zip(&ours.frames) {
            let o: Vec<(usize, i32)> = o
                .values
                .mask
                .iter()
                .map(|n| (n, o.values.get(n).unwrap()))
                .collect();
            let g: Vec<(usize, i32)> = g.values.iter().map(|(&k, &v)| (k, v)).collect();
            assert_eq!(g, o, "{name}");
        }
    }
}
