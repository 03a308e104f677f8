//! Every dialect of reference §6 is read (and reported); strict mode names line and column
//! of every deviation.

use fapstream::fap::text::{FapReadError, ReadOutcome, read_fap, read_fap_strict};

/// A mask line with the given FAPs set (68 tokens unless `tokens` says otherwise).
fn mask(faps: &[usize], tokens: usize) -> String {
    (1..=tokens)
        .map(|n| if faps.contains(&n) { "1" } else { "0" })
        .collect::<Vec<_>>()
        .join(" ")
}

fn read(text: &str) -> ReadOutcome {
    read_fap(text.as_bytes()).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

#[test]
fn safe_subset_reads_clean_and_strict() {
    let m = mask(&[3, 19], 68);
    let text = format!("2.1 clean 25 2\n{m}\n0 120 -40\n{m}\n1 130 -41\n");
    let r = read(&text);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.file.frames.len(), 2);
    assert_eq!(r.file.frames[1].values.get(19), Some(-41));
    let strict = read_fap_strict(text.as_bytes()).unwrap();
    assert_eq!(strict, r.file);
}

#[test]
fn versions_2_0_and_2_2_and_unknown() {
    let m = mask(&[31], 68);
    for (v, code) in [
        ("2.0", "version"),
        ("2.2", "version"),
        ("3.5", "unknown_version"),
    ] {
        let r = read(&format!("{v} f 10 1\n{m}\n0 7\n"));
        assert_eq!(r.file.header.version, v);
        assert!(r.warning_codes().contains(&code), "{v}: {:?}", r.warnings);
        assert_eq!(r.file.frames[0].values.get(31), Some(7));
    }
}

#[test]
fn names_with_spaces_and_missing_names() {
    let m = mask(&[31], 68);
    let r = read(&format!("2.1 my file name.fap 30 1\n{m}\n0 7\n"));
    assert_eq!(r.file.header.name, "my file name.fap");
    assert_eq!(r.file.header.fps, 30.0);
    assert_eq!(r.file.header.declared_frames, Some(1));
    assert!(r.warning_codes().contains(&"name_with_spaces"));
    let r = read(&format!("2.1 30 1\n{m}\n0 7\n"));
    assert_eq!(r.file.header.name, "");
    assert!(r.warning_codes().contains(&"no_name"));
}

#[test]
fn sixty_nine_mask_tokens_including_a_set_69th_slot() {
    let m69 = mask(&[19, 20], 69);
    let r = read(&format!("2.1 g 25 1\n{m69}\n0 626 626\n"));
    assert!(r.warning_codes().contains(&"mask_69_tokens"));
    assert_eq!(r.file.frames[0].values.get(20), Some(626));
    // Greta's extra slot set: its value comes last and is dropped.
    let m69 = mask(&[19, 69], 69);
    let r = read(&format!("2.1 g 25 1\n{m69}\n0 5 999\n"));
    let v = &r.file.frames[0].values;
    assert_eq!(v.mask.iter().collect::<Vec<_>>(), vec![19]);
    assert_eq!(v.get(19), Some(5));
}

#[test]
fn frames_counted_from_one_gaps_and_beyond_count() {
    let m = mask(&[3], 68);
    let r = read(&format!("2.0 eyes 25 3\n{m}\n1 10\n{m}\n2 20\n{m}\n3 30\n"));
    let numbers: Vec<i64> = r.file.frames.iter().map(|f| f.number).collect();
    assert_eq!(numbers, vec![1, 2, 3]);
    let c = r.warning_codes();
    assert!(c.contains(&"frames_from_one"), "{c:?}");
    assert!(c.contains(&"frame_number_beyond_count"), "{c:?}");
    assert!(!c.contains(&"frame_number_gap"), "{c:?}");
    let r = read(&format!("2.1 gap 25 3\n{m}\n0 10\n{m}\n5 20\n"));
    assert!(r.warning_codes().contains(&"frame_number_gap"));
}

#[test]
fn tabs_crlf_multiple_spaces_and_decimals() {
    let m = mask(&[3, 4], 68).replace(' ', "\t");
    let text = format!("2.1\tt\t25\t1\r\n{m}\r\n0   12.6\t-3.5\r\n");
    let r = read(&text);
    let v = &r.file.frames[0].values;
    assert_eq!((v.get(3), v.get(4)), (Some(13), Some(-4)));
    let c = r.warning_codes();
    for want in ["tab", "crlf", "decimal_value"] {
        assert!(c.contains(&want), "{want} missing: {c:?}");
    }
}

#[test]
fn comments_and_blank_lines_anywhere() {
    let m = mask(&[3], 68);
    let text = format!(
        "# reconstructed fap file\n\n2.1 c 25 2\n# between header and frame\n{m}\n\n0 1\n   \n# x\n{m}\n1 2\n\n"
    );
    let r = read(&text);
    assert_eq!(r.file.frames.len(), 2);
    assert_eq!(r.file.frames[1].values.get(3), Some(2));
    let w = r
        .warnings
        .iter()
        .find(|w| w.first.deviation.code() == "comment")
        .unwrap();
    assert_eq!((w.first.line, w.occurrences), (1, 3));
    assert!(r.warning_codes().contains(&"blank_line"));
}

#[test]
fn fap1_and_fap2_multi_field_and_single_token() {
    let m = mask(&[1, 2, 3], 68);
    let r = read(&format!("2.1 v 25 1\n{m}\n0 4 7 40 1 1 50 6 20 1 0 -100\n"));
    let v = &r.file.frames[0].values;
    assert_eq!(
        (
            v.viseme.select1,
            v.viseme.select2,
            v.viseme.blend,
            v.viseme.def
        ),
        (4, 7, 40, true)
    );
    let e = &v.expression;
    assert_eq!(
        (
            e.select1,
            e.intensity1,
            e.select2,
            e.intensity2,
            e.init_face,
            e.def
        ),
        (1, 50, 6, 20, true, false)
    );
    assert_eq!(v.get(3), Some(-100));
    assert!(r.warning_codes().contains(&"high_level_faps"));
    // Greta/VRENG dialect: one token each.
    let r = read(&format!("2.1 v 25 1\n{m}\n0 4 1 -100\n"));
    let v = &r.file.frames[0].values;
    assert_eq!((v.viseme.select1, v.viseme.blend), (4, 63));
    assert_eq!((v.expression.select1, v.expression.intensity1), (1, 63));
    assert_eq!(v.get(3), Some(-100));
    assert!(r.warning_codes().contains(&"single_token_high_level"));
    // Out-of-range fields are clamped and reported.
    let r = read(&format!(
        "2.1 v 25 1\n{m}\n0 40 7 99 1 9 50 6 20 1 0 -100\n"
    ));
    let v = &r.file.frames[0].values;
    assert_eq!(
        (v.viseme.select1, v.viseme.blend, v.expression.select1),
        (14, 63, 6)
    );
    assert!(r.warning_codes().contains(&"out_of_range"));
}

#[test]
fn joined_mask_and_values_and_no_header() {
    let m = mask(&[31, 32], 68);
    let r = read(&format!("2.1 udp 10 2\n{m} 0 5 6\n{m} 1 7 8\n"));
    assert_eq!(r.file.frames.len(), 2);
    assert_eq!(r.file.frames[1].values.get(32), Some(8));
    assert!(r.warning_codes().contains(&"joined_mask_values"));
    // Greta's ActiveMQ payload: mask/value pairs with no header.
    let r = read(&format!("\n{m}\n0 5 6\n"));
    assert_eq!(r.file.frames.len(), 1);
    assert_eq!(r.file.header.fps, 25.0);
    assert!(r.warning_codes().contains(&"no_header"));
}

#[test]
fn wrong_frame_counts_and_out_of_step_lines() {
    let m = mask(&[3], 68);
    let r = read(&format!("2.1 n 25 0         \n{m}\n0 1\n{m}\n1 2\n"));
    assert_eq!(r.file.frames.len(), 2);
    assert!(r.warning_codes().contains(&"frame_count_mismatch"));
    // A value line with too many tokens is skipped; the next frame is read.
    let r = read(&format!("2.1 n 25 2\n{m}\n0 1 2\n{m}\n1 3\n"));
    assert_eq!(r.file.frames.len(), 1);
    assert_eq!(r.file.frames[0].number, 1);
    assert!(r.warning_codes().contains(&"value_count"));
    // Two masks in a row: the second one is used.
    let r = read(&format!("2.1 n 25 1\n{m}\n{}\n0 4 5\n", mask(&[3, 4], 68)));
    assert_eq!(r.file.frames[0].values.get(4), Some(5));
    assert!(r.warning_codes().contains(&"missing_value_line"));
    // A bad number skips only its frame.
    let r = read(&format!("2.1 n 25 2\n{m}\n0 x1\n{m}\n1 9\n"));
    assert_eq!(r.file.frames.len(), 1);
    assert!(r.warning_codes().contains(&"bad_number"));
}

#[test]
fn not_a_fap_file_is_an_error_with_position() {
    let e = read_fap(b"<?xml version=\"1.0\"?>\n").unwrap_err();
    let s = e.to_string();
    assert!(s.contains("line 1, column 1: not a FAP file"), "{s}");
    assert!(read_fap(b"").is_err());
    // Found by cargo-fuzz: a lone vertical tab (a separator, not ASCII whitespace).
    assert!(read_fap(b"\x0b").unwrap().file.frames.is_empty());
}

#[test]
fn strict_mode_names_line_and_column_of_every_deviation() {
    let m = mask(&[3], 68);
    let m69 = mask(&[3], 69);
    let text = format!("2.2 two words 25.5 3\n{m}\n1 10\n# c\n{m69}\n2 2.5\n\n{m}\n3\t4\n");
    let Err(FapReadError::Strict { deviations, .. }) = read_fap_strict(text.as_bytes()) else {
        panic!("strict mode accepted a deviating file");
    };
    let found: Vec<(usize, usize, &str)> = deviations
        .iter()
        .map(|d| (d.line, d.column, d.deviation.code()))
        .collect();
    let expected = [
        (1, 1, "version"),
        (1, 5, "name_with_spaces"),
        (1, 15, "fractional_fps"),
        (3, 1, "frames_from_one"),
        (4, 1, "comment"),
        (5, 137, "mask_69_tokens"),
        (6, 3, "decimal_value"),
        (7, 1, "blank_line"),
        (9, 2, "tab"),
        (9, 1, "frame_number_beyond_count"),
    ];
    for e in expected {
        assert!(found.contains(&e), "{e:?} not in {found:?}");
    }
    assert_eq!(found.len(), expected.len(), "{found:?}");
    // The error text lists them as "line L, column C: ...".
    let msg = read_fap_strict(text.as_bytes()).unwrap_err().to_string();
    assert!(msg.contains("line 6, column 3: decimal value 2.5"), "{msg}");
}
