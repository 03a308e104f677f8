//! Write then read gives back the same frames for every profile; FAP 1 and 2 survive the
//! profiles that carry them; the reader never panics on arbitrary or damaged input.

use fapstream::fap::FAPS;
use fapstream::fap::text::{FapFile, Profile, WriteOptions, read_fap, read_fap_strict, write_fap};
use fapstream::fap::text::{resample, visage_limit};
use fapstream::fap::{Expression, FapMask, FapValues, FapuDistances, Viseme};
use proptest::prelude::*;

fn frame_strategy() -> impl Strategy<Value = FapValues> {
    (
        any::<u128>(),
        proptest::collection::vec(-3000i32..3000, 68),
        (0u8..15, 0u8..15, 0u8..64, any::<bool>()),
        (
            0u8..7,
            0u8..64,
            0u8..7,
            0u8..64,
            any::<bool>(),
            any::<bool>(),
        ),
    )
        .prop_map(|(bits, vals, vi, ex)| {
            let mask = FapMask::from_bits(bits & FapMask::all().bits()).unwrap_or_default();
            let mut v = FapValues {
                mask,
                ..FapValues::default()
            };
            for n in mask.iter().filter(|&n| n >= 3) {
                v.values[n - 1] = vals[n - 1];
            }
            if mask.contains(1) {
                v.viseme = Viseme {
                    select1: vi.0,
                    select2: vi.1,
                    blend: vi.2,
                    def: vi.3,
                };
            }
            if mask.contains(2) {
                v.expression = Expression {
                    select1: ex.0,
                    intensity1: ex.1,
                    select2: ex.2,
                    intensity2: ex.3,
                    init_face: ex.4,
                    def: ex.5,
                };
            }
            v
        })
}

/// What a profile is expected to give back for `v`.
fn expected(v: &FapValues, profile: Profile) -> FapValues {
    let mut e = *v;
    if matches!(profile, Profile::Safe | Profile::Greta | Profile::Greta69) {
        e.mask.set(1, false);
        e.mask.set(2, false);
        e.viseme = Viseme::default();
        e.expression = Expression::default();
    }
    if profile == Profile::Visage {
        for n in e.mask.iter().filter(|&n| n >= 3) {
            let l = visage_limit(n) as i32;
            e.values[n - 1] = e.values[n - 1].clamp(-l, l);
        }
    }
    e
}

fn round_trip(frames: &[FapValues], profile: Profile) -> Result<(), TestCaseError> {
    let file = FapFile::from_values("prop test", 25.0, frames.to_vec());
    let opts = WriteOptions {
        profile,
        ..WriteOptions::default()
    };
    let (bytes, report) = write_fap(&file, &opts);
    let back = read_fap(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(back.file.frames.len(), frames.len());
    prop_assert_eq!(report.frames, frames.len());
    for (k, (got, want)) in back.file.frames.iter().zip(frames).enumerate() {
        prop_assert_eq!(got.number, k as i64);
        prop_assert_eq!(&got.values, &expected(want, profile));
    }
    let codes: Vec<&str> = back
        .warnings
        .iter()
        .map(|w| w.first.deviation.code())
        .collect();
    let allowed: &[&str] = match profile {
        Profile::Safe => &[],
        Profile::Xface => &["high_level_faps"],
        Profile::Greta => &[],
        Profile::Greta69 => &["mask_69_tokens"],
        Profile::Visage => &["version", "high_level_faps"],
    };
    for c in &codes {
        prop_assert!(
            allowed.contains(c),
            "{:?}: unexpected warning {}",
            profile,
            c
        );
    }
    if profile == Profile::Safe {
        prop_assert!(read_fap_strict(&bytes).is_ok());
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn write_then_read_every_profile(frames in proptest::collection::vec(frame_strategy(), 0..12)) {
        for p in [Profile::Safe, Profile::Xface, Profile::Greta, Profile::Greta69, Profile::Visage] {
            round_trip(&frames, p)?;
        }
    }

    #[test]
    fn reader_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = read_fap(&bytes);
        let _ = read_fap_strict(&bytes);
    }

    #[test]
    fn reader_never_panics_on_damaged_files(
        frames in proptest::collection::vec(frame_strategy(), 1..4),
        edits in proptest::collection::vec((any::<usize>(), prop_oneof![
            Just(b' '), Just(b'\n'), Just(b'\t'), Just(b'\r'), Just(b'#'), Just(b'-'),
            Just(b'.'), Just(b'0'), Just(b'1'), Just(b'9'), Just(b'e'), any::<u8>()
        ]), 1..12),
    ) {
        let file = FapFile::from_values("x", 25.0, frames);
        let (mut bytes, _) = write_fap(&file, &WriteOptions { profile: Profile::Xface, ..Default::default() });
        for (pos, b) in edits {
            let i = pos % (bytes.len() + 1);
            match pos % 3 {
                0 => bytes.insert(i, b),
                1 if i < bytes.len() => bytes[i] = b,
                _ if i < bytes.len() => { bytes.remove(i); }
                _ => {}
            }
        }
        if let Ok(r) = read_fap(&bytes) {
            // Whatever it recovers is well formed.
            for f in &r.file.frames {
                prop_assert!(f.values.mask.count() <= 68);
            }
        }
        let _ = read_fap_strict(&bytes);
    }
}

#[test]
fn fap1_fap2_round_trip_in_xface_and_visage_files() {
    let mut frames = Vec::new();
    for k in 0..15u8 {
        let mut v = FapValues::default();
        v.mask.set(1, true);
        v.mask.set(2, true);
        v.viseme = Viseme {
            select1: k,
            select2: 14 - k,
            blend: k * 4,
            def: k == 3,
        };
        v.expression = Expression {
            select1: k % 7,
            intensity1: 63 - k,
            select2: (k + 1) % 7,
            intensity2: k * 2,
            init_face: k == 0,
            def: k == 14,
        };
        v.set(3, i32::from(k) * 10);
        frames.push(v);
    }
    let file = FapFile::from_values("visemes", 25.0, frames.clone());
    for profile in [Profile::Xface, Profile::Visage] {
        let opts = WriteOptions {
            profile,
            ..WriteOptions::default()
        };
        let (bytes, report) = write_fap(&file, &opts);
        assert!(report.notes.is_empty(), "{:?}", report.notes);
        let back = read_fap(&bytes).unwrap();
        let got: Vec<FapValues> = back.file.values().copied().collect();
        assert_eq!(got, frames, "{profile:?}");
        // The value line carries 4 + 6 fields for FAP 1 and 2.
        let text = String::from_utf8(bytes).unwrap();
        assert!(
            text.lines()
                .nth(2)
                .unwrap()
                .starts_with("0 0 14 0 0 0 63 1 0 1 0 0"),
            "{text}"
        );
    }
    // The safe profile drops them and says so.
    let (bytes, report) = write_fap(&file, &WriteOptions::default());
    assert!(
        report
            .notes
            .iter()
            .any(|n| n.contains("FAP 1/2 dropped from 15 frames"))
    );
    let back = read_fap(&bytes).unwrap();
    assert!(
        back.file
            .values()
            .all(|v| !v.mask.contains(1) && !v.mask.contains(2))
    );
}

#[test]
fn safe_profile_output_follows_the_safe_subset() {
    let mut v = FapValues::default();
    v.set(19, 5);
    let mut file = FapFile::from_values("name with spaces", 29.97, vec![v; 3]);
    file.frames[1].number = 7;
    let (bytes, report) = write_fap(&file, &WriteOptions::default());
    let text = String::from_utf8(bytes.clone()).unwrap();
    assert!(text.starts_with("2.1 name_with_spaces 30 3\n"), "{text}");
    assert!(!text.contains('\r') && !text.contains('#') && !text.contains("  "));
    assert!(
        text.lines()
            .skip(1)
            .step_by(2)
            .all(|l| l.split(' ').count() == 68)
    );
    let numbers: Vec<&str> = text.lines().skip(2).step_by(2).map(|l| &l[..1]).collect();
    assert_eq!(numbers, vec!["0", "1", "2"]);
    assert!(read_fap_strict(&bytes).is_ok());
    assert_eq!(report.notes.len(), 3, "{:?}", report.notes); // fps, name, renumbering
}

#[test]
fn greta_profile_resamples_to_25_fps_with_68_tokens() {
    let frames: Vec<FapValues> = (0..11)
        .map(|k| {
            let mut v = FapValues::default();
            v.set(31, k * 100);
            v
        })
        .collect();
    let file = FapFile::from_values("g", 10.0, frames.clone());
    let (bytes, report) = write_fap(
        &file,
        &WriteOptions {
            profile: Profile::Greta,
            ..Default::default()
        },
    );
    let back = read_fap(&bytes).unwrap().file;
    assert_eq!(back.header.fps, 25.0);
    assert_eq!(back.frames.len(), 26); // 1 s at 25 fps, both ends included
    // Linear in time: frame k at 25 fps is value 100 * k * 10 / 25 = 40 k.
    for (k, f) in back.frames.iter().enumerate() {
        assert_eq!(f.values.get(31), Some(40 * k as i32), "frame {k}");
    }
    assert!(report.notes[0].contains("resampled 11 frames at 10 fps to 26 frames"));
    let text = String::from_utf8(bytes).unwrap();
    assert_eq!(text.lines().nth(1).unwrap().split(' ').count(), 68);
    assert_eq!(resample(&frames, 10.0, 10.0), frames);
}

#[test]
fn visage_profile_clamps_to_the_codec_ranges_and_writes_2_2() {
    let mut v = FapValues::default();
    v.set(3, 100_000);
    v.set(49, -1_000_000);
    let file = FapFile::from_values("v", 25.0, vec![v]);
    let (bytes, report) = write_fap(
        &file,
        &WriteOptions {
            profile: Profile::Visage,
            ..Default::default()
        },
    );
    let back = read_fap(&bytes).unwrap().file;
    assert_eq!(back.header.version, "2.2");
    let f = &back.frames[0].values;
    assert_eq!(f.get(3), Some(1080 * 4));
    assert_eq!(f.get(49), Some(-1860 * 170));
    assert!(report.notes.iter().any(|n| n.contains("2 values clamped")));
}

#[test]
fn xface_profile_can_undo_xfaces_fap19_scaling() {
    let mut v = FapValues::default();
    v.set(19, 300);
    v.set(20, 300);
    let file = FapFile::from_values("x", 25.0, vec![v]);
    let fapu = FapuDistances {
        irisd0: 16.0,
        es0: 69.0,
        ens0: 51.0,
        mns0: 30.0,
        mw0: 50.0,
    };
    let (bytes, _) = write_fap(
        &file,
        &WriteOptions {
            profile: Profile::Xface,
            xface_fapu: Some(fapu),
        },
    );
    let f = read_fap(&bytes).unwrap().file.frames[0].values;
    // Xface multiplies FAP 19 by MNS0/1024: 160 x 30 = 300 x 16, the intended IRISD motion.
    assert_eq!((f.get(19), f.get(20)), (Some(160), Some(300)));
    assert_eq!(FAPS[18].name, "close_t_l_eyelid");
}
