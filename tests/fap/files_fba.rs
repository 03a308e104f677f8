//! `.fba` bitstream: encode then decode gives back the frames (within each FAP's quantiser
//! step), FAP 1/2 survive, sample files convert, and the decoder never panics.

use fapstream::fap::FAPS;
use fapstream::fap::fba::{FbaEncoder, FbaOptions, decode_fba, encode_fba};
use fapstream::fap::text::{FapFile, read_fap_file};
use fapstream::fap::{Expression, FapValues, Viseme};
use proptest::prelude::*;

fn wave(frames: usize, mask_faps: &[usize]) -> Vec<FapValues> {
    (0..frames)
        .map(|k| {
            let mut v = FapValues::default();
            for &n in mask_faps {
                let amp = f64::from(FAPS[n - 1].i_range) * f64::from(FAPS[n - 1].quant_step) * 0.8;
                let x = (k as f64 * 0.21 + n as f64).sin() * amp;
                v.set(n, x.round() as i32);
            }
            v
        })
        .collect()
}

fn assert_close(a: &FapValues, b: &FapValues, fap_quant: u8, what: &str) {
    assert_eq!(a.mask, b.mask, "{what}");
    for n in a.mask.iter().filter(|&n| n >= 3) {
        let step = i64::from(FAPS[n - 1].quant_step) * i64::from(fap_quant);
        let err = (i64::from(a.values[n - 1]) - i64::from(b.values[n - 1])).abs();
        assert!(
            err <= step / 2,
            "{what}: FAP {n}: {} vs {}",
            a.values[n - 1],
            b.values[n - 1]
        );
    }
}

#[test]
fn round_trip_all_faps_within_quantisation() {
    let all: Vec<usize> = (3..=68).collect();
    let frames = wave(120, &all);
    let file = FapFile::from_values("wave", 25.0, frames.clone());
    for opts in [
        FbaOptions::default(),
        FbaOptions {
            fap_quant: 3,
            intra_period: 0,
        },
    ] {
        let (bytes, report) = encode_fba(&file, &opts);
        assert_eq!(&bytes[..4], &[0, 0, 1, 0xBA]);
        assert_eq!(&bytes[bytes.len() - 4..], &[0, 0, 1, 0xB1]);
        assert_eq!(report.frames, 120);
        assert_eq!(report.clamped, 0);
        let s = decode_fba(&bytes).unwrap();
        assert!(s.complete, "{:?}", s.error);
        assert_eq!(s.fps, 25.0);
        assert_eq!(s.frames.len(), 120);
        for (k, (f, v)) in s.frames.iter().zip(&frames).enumerate() {
            assert_eq!(f.number, k as u64);
            assert_close(&f.values, v, opts.fap_quant, &format!("frame {k}"));
        }
        // Inter frames are actually used (the stream is predictive, not all intra).
        assert!(s.frames.iter().filter(|f| !f.intra).count() > 60);
    }
}

#[test]
fn decoder_reproduces_the_encoders_reconstruction_exactly() {
    let frames = wave(60, &[3, 4, 19, 23, 31, 48, 49, 50, 51, 59]);
    let mut enc = FbaEncoder::new(30.0, &FbaOptions::default());
    let recon: Vec<FapValues> = frames.iter().map(|f| enc.encode_frame(f, 0)).collect();
    let (bytes, _) = enc.finish();
    let s = decode_fba(&bytes).unwrap();
    let got: Vec<FapValues> = s.frames.iter().map(|f| f.values).collect();
    assert_eq!(got, recon);
}

#[test]
fn viseme_and_expression_round_trip_and_mask_changes() {
    let mut frames = Vec::new();
    for k16 in 0..40u16 {
        let k = k16 as u8;
        let m = |x: u16, r: u16| (x % r) as u8;
        let mut v = FapValues::default();
        v.mask.set(1, true);
        v.viseme = Viseme {
            select1: k % 15,
            select2: m(k16 * 3, 15),
            blend: m(k16 * 7, 64),
            def: k.is_multiple_of(5),
        };
        if k >= 10 {
            v.mask.set(2, true);
            v.expression = Expression {
                select1: k % 7,
                intensity1: m(k16 * 5, 64),
                select2: (k + 3) % 7,
                intensity2: 63 - (k % 64),
                init_face: k.is_multiple_of(2),
                def: k.is_multiple_of(3),
            };
        }
        if k >= 20 {
            v.set(3, i32::from(k) * 37 - 500);
        }
        frames.push(v);
    }
    let file = FapFile::from_values("ve", 25.0, frames.clone());
    let (bytes, report) = encode_fba(&file, &FbaOptions::default());
    assert!(report.intra_frames >= 3, "mask changes force intra frames");
    let s = decode_fba(&bytes).unwrap();
    assert!(s.complete);
    for (f, v) in s.frames.iter().zip(&frames) {
        assert_eq!(f.values.viseme, v.viseme);
        assert_eq!(f.values.expression, v.expression);
        assert_close(&f.values, v, 1, "ve");
    }
}

#[test]
fn frame_gaps_become_skips_and_come_back() {
    let frames = wave(5, &[31, 32]);
    let mut file = FapFile::from_values("gaps", 10.0, frames);
    for (f, n) in file.frames.iter_mut().zip([0, 1, 5, 6, 40]) {
        f.number = n;
    }
    let (bytes, _) = encode_fba(&file, &FbaOptions::default());
    let s = decode_fba(&bytes).unwrap();
    let numbers: Vec<u64> = s.frames.iter().map(|f| f.number).collect();
    assert_eq!(numbers, vec![0, 1, 5, 6, 40]);
    assert_eq!(s.fps, 10.0);
}

#[test]
fn large_motion_widens_ranges_instead_of_failing() {
    // Head yaw swinging across its whole range every frame.
    let frames: Vec<FapValues> = (0..30)
        .map(|k| {
            let mut v = FapValues::default();
            v.set(49, if k % 2 == 0 { 300_000 } else { -300_000 });
            v.set(3, if k % 2 == 0 { 4000 } else { -4000 });
            v
        })
        .collect();
    let file = FapFile::from_values("swing", 25.0, frames.clone());
    let (bytes, _) = encode_fba(&file, &FbaOptions::default());
    let s = decode_fba(&bytes).unwrap();
    assert!(s.complete);
    for (f, v) in s.frames.iter().zip(&frames) {
        assert_close(&f.values, v, 1, "swing");
    }
}

#[test]
fn sample_files_convert_to_fba_and_back() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/fap-samples/");
    let Ok(entries) = std::fs::read_dir(dir) else {
        eprintln!("SKIPPED: ../shared/data/fap-samples not found");
        return;
    };
    let mut n = 0;
    for e in entries.flatten() {
        let p = e.path();
        if p.extension().and_then(|x| x.to_str()) != Some("fap") {
            continue;
        }
        let file = read_fap_file(&p).unwrap().file;
        let (bytes, _) = encode_fba(&file, &FbaOptions::default());
        let s = decode_fba(&bytes).unwrap();
        assert!(s.complete, "{}: {:?}", p.display(), s.error);
        assert_eq!(s.frames.len(), file.frames.len(), "{}", p.display());
        for (f, orig) in s.frames.iter().zip(&file.frames) {
            assert_close(&f.values, &orig.values, 1, &p.display().to_string());
        }
        n += 1;
    }
    assert_eq!(n, 7);
}

#[test]
fn rejects_non_fba_input_with_position() {
    let e = decode_fba(b"2.1 x 25 1\n").unwrap_err();
    assert!(e.to_string().contains("not the FBA start code"), "{e}");
    assert!(decode_fba(&[0, 0]).is_err());
    // Start code only: no end code, no frames, a clear error and no panic.
    let s = decode_fba(&[0, 0, 1, 0xBA]).unwrap();
    assert!(!s.complete && s.frames.is_empty() && s.error.is_some());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn decoder_never_panics_on_arbitrary_bytes(tail in proptest::collection::vec(any::<u8>(), 0..400)) {
        let mut bytes = vec![0, 0, 1, 0xBA];
        bytes.extend(tail);
        let _ = decode_fba(&bytes);
    }

    #[test]
    fn decoder_never_panics_on_damaged_streams(flips in proptest::collection::vec((0usize..4000, 0u8..8), 1..8), cut in 0usize..4000) {
        let frames = wave(20, &[3, 19, 31, 48, 53]);
        let file = FapFile::from_values("d", 25.0, frames);
        let (mut bytes, _) = encode_fba(&file, &FbaOptions::default());
        for (pos, bit) in flips {
            let i = pos % bytes.len();
            bytes[i] ^= 1 << bit;
        }
        bytes.truncate(cut.max(4).min(bytes.len()));
        let _ = decode_fba(&bytes);
    }
}
