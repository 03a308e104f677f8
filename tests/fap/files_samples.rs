//! The real `.fap` files in ../shared/data/fap-samples parse with their true frame counts and
//! values (values checked by hand against the files).

use fapstream::fap::text::{ReadOutcome, read_fap_file, read_fap_strict};

use crate::cli_support::fap_sample as sample;

fn read(name: &str) -> Option<ReadOutcome> {
    let p = sample(name)?;
    Some(read_fap_file(&p).unwrap_or_else(|e| panic!("{name}: {e}")))
}

/// Frame count, fps, header count and FAPs-per-frame of every sample.
#[test]
fn every_sample_parses_with_its_frame_count() {
    let expected: [(&str, usize, f64, usize); 7] = [
        ("copperdong-xface_test.fap", 43, 25.0, 48),
        ("greta_AU_Interpolation_1131.fap", 1, 25.0, 4),
        ("vreng_joy.fap", 20, 10.0, 18),
        ("vreng_sad.fap", 14, 10.0, 18),
        ("vreng_surp.fap", 15, 10.0, 18),
        ("xface-new_anger.fap", 108, 25.0, 48),
        ("xface-new_joy.fap", 108, 25.0, 42),
    ];
    for (name, frames, fps, faps) in expected {
        let Some(r) = read(name) else { return };
        let f = &r.file;
        assert_eq!(f.frames.len(), frames, "{name}");
        assert_eq!(f.header.declared_frames, Some(frames as u64), "{name}");
        assert_eq!(f.header.fps, fps, "{name}");
        assert_eq!(f.header.version, "2.1", "{name}");
        for (i, fr) in f.frames.iter().enumerate() {
            assert_eq!(fr.number, i as i64, "{name} frame {i}");
            assert_eq!(fr.values.mask.count() as usize, faps, "{name} frame {i}");
        }
        // None of these files is cut or out of step.
        for bad in [
            "truncated_frame",
            "value_count",
            "frame_count_mismatch",
            "bad_number",
        ] {
            assert!(
                !r.warning_codes().contains(&bad),
                "{name}: {:?}",
                r.warnings
            );
        }
    }
}

#[test]
fn greta_file_values_and_warnings() {
    let Some(r) = read("greta_AU_Interpolation_1131.fap") else {
        return;
    };
    let f = &r.file;
    assert_eq!(f.header.name, "AU Interpolation_1131.fap");
    let v = &f.frames[0].values;
    assert_eq!(v.mask.iter().collect::<Vec<_>>(), vec![19, 20, 21, 22]);
    assert_eq!(
        [v.get(19), v.get(20), v.get(21), v.get(22)],
        [Some(626), Some(626), Some(133), Some(133)]
    );
    let c = r.warning_codes();
    assert!(c.contains(&"name_with_spaces"), "{c:?}");
    assert!(c.contains(&"mask_69_tokens"), "{c:?}");
    // Strict mode names the header name (line 1, column 5) and the 69th token (column 137).
    let text = std::fs::read(sample("greta_AU_Interpolation_1131.fap").unwrap()).unwrap();
    let err = read_fap_strict(&text).unwrap_err().to_string();
    assert!(err.contains("line 1, column 5: header name"), "{err}");
    assert!(
        err.contains("line 2, column 137: mask line has 69 tokens"),
        "{err}"
    );
}

#[test]
fn vreng_sad_values_by_hand() {
    let Some(r) = read("vreng_sad.fap") else {
        return;
    };
    let f = &r.file;
    assert_eq!(f.header.name, "sad.fap");
    let mask: Vec<usize> = f.frames[0].values.mask.iter().collect();
    let want: Vec<usize> = (31..=38).chain(51..=60).collect();
    assert_eq!(mask, want);
    // Line 5: "1 0 0 0 0 0 0 0 0 0 -19 -14 0 0 19 -19 0 0 -19"
    let v = &f.frames[1].values;
    let got: Vec<i32> = want.iter().map(|&n| v.get(n).unwrap()).collect();
    assert_eq!(
        got,
        vec![
            0, 0, 0, 0, 0, 0, 0, 0, 0, -19, -14, 0, 0, 19, -19, 0, 0, -19
        ]
    );
    // Last line: "13 68 135 -68 23 23 0 33 11 57 -77 -55 -83 134 153 -96 -57 -134 -153"
    let v = &f.frames[13].values;
    let got: Vec<i32> = want.iter().map(|&n| v.get(n).unwrap()).collect();
    assert_eq!(
        got,
        vec![
            68, 135, -68, 23, 23, 0, 33, 11, 57, -77, -55, -83, 134, 153, -96, -57, -134, -153
        ]
    );
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn copperdong_last_frame_by_hand() {
    let Some(r) = read("copperdong-xface_test.fap") else {
        return;
    };
    let v = &r.file.frames[42].values;
    let pairs = [
        (3, 80),
        (5, -103),
        (14, 8),
        (17, -9),
        (19, -100),
        (23, 689),
        (25, -946),
        (37, 70),
        (41, 15),
        (48, 1764),
        (49, -3816),
        (50, -1684),
        (51, -86),
        (58, -103),
        (63, 0),
    ];
    for (n, want) in pairs {
        assert_eq!(v.get(n), Some(want), "FAP {n}");
    }
    assert_eq!(v.get(21), None);
    assert_eq!(v.get(64), None);
    assert!(r.file.header.name.starts_with("C:\\Users\\balci"));
}

#[test]
fn xface_new_files_are_crlf_and_values_by_hand() {
    let Some(r) = read("xface-new_joy.fap") else {
        return;
    };
    assert!(r.warning_codes().contains(&"crlf"));
    let w = r
        .warnings
        .iter()
        .find(|w| w.first.deviation.code() == "crlf")
        .unwrap();
    assert_eq!(w.occurrences, 217);
    // Frame 0 (line 3): "0 0 10 10 0 0 10 10 10 10 0 ..." -> FAPs 3.. in mask order.
    let v = &r.file.frames[0].values;
    assert_eq!(
        [v.get(3), v.get(4), v.get(5), v.get(6)],
        [Some(0), Some(10), Some(10), Some(0)]
    );
    // Last frame (line 217): "107 0 10 10 0 0 10 10 10 10 0 ..."
    let v = &r.file.frames[107].values;
    assert_eq!(
        [v.get(3), v.get(4), v.get(5), v.get(9)],
        [Some(0), Some(10), Some(10), Some(10)]
    );
    let Some(a) = read("xface-new_anger.fap") else {
        return;
    };
    // anger frame 1 (line 5): "1 0 8 10 1 1 8 8 10 10 0 0 0 0 0 0 0 -2 -2 1 1 -1 -1 ..."
    let v = &a.file.frames[1].values;
    assert_eq!(
        [
            v.get(3),
            v.get(4),
            v.get(5),
            v.get(19),
            v.get(20),
            v.get(23),
            v.get(24)
        ],
        [
            Some(0),
            Some(8),
            Some(10),
            Some(-2),
            Some(-2),
            Some(1),
            Some(1)
        ]
    );
}
