//! `LipReference`: jaw-relative and plain (neutral-relative) readings of the lower-face FAPs
//! differ exactly on the FAPs of points that ride on the jaw, and only while it is open.

use fapstream::face::FeaturePoint;
use fapstream::face::builtin;
use fapstream::fap::{
    DeformOptions, ExtractOptions, FAPS, FapDeformer, FapExtractor, FapValues, LipReference,
};

/// FAPs whose feature point is on the upper face: everything but the lower lip, the lip
/// corners, the chin and jaw (2.1) and the tongue.
fn upper_face(n: usize) -> bool {
    let Some(p) = FAPS[n - 1].feature_point else {
        return true;
    };
    let upper_lip = [(2, 2), (2, 6), (2, 7), (8, 1), (8, 5), (8, 6)];
    !matches!(p.group, 2 | 6 | 8) || upper_lip.contains(&(p.group, p.index))
}

fn extractors() -> (FapExtractor, FapExtractor, FapDeformer) {
    let neutral = builtin::neutral(0).to_flat();
    let features = builtin::features();
    let ex = |lip_reference| {
        let opts = ExtractOptions {
            lip_reference,
            ..ExtractOptions::default()
        };
        FapExtractor::new(&neutral, &features, opts).expect("extractor")
    };
    let topology = builtin::topology();
    let deformer = FapDeformer::new(
        &neutral,
        &features,
        Some(&topology),
        DeformOptions::default(),
    )
    .expect("deformer");
    (ex(LipReference::Jaw), ex(LipReference::Neutral), deformer)
}

/// A frame of the built-in face driven by `faps` (number, value).
fn driven(deformer: &FapDeformer, faps: &[(usize, i32)]) -> Vec<f64> {
    let mut v = FapValues::default();
    for &(n, x) in faps {
        v.set(n, x);
    }
    deformer.deform(&v)
}

/// FAP numbers whose values differ.
fn differing(a: &FapValues, b: &FapValues) -> Vec<usize> {
    (1..=68)
        .filter(|&n| a.values[n - 1] != b.values[n - 1])
        .collect()
}

#[test]
fn modes_differ_exactly_on_lower_face_faps_while_the_jaw_is_open() {
    let (jaw, neutral, deformer) = extractors();
    // The jaw open with a smile and raised brows on top.
    let open = driven(
        &deformer,
        &[(3, 600), (12, 120), (13, 120), (31, 80), (32, 80), (4, -60)],
    );
    let (a, b) = (jaw.extract(&open).unwrap(), neutral.extract(&open).unwrap());
    assert_eq!(a.mask, b.mask);
    let d = differing(&a, &b);
    assert!(
        !d.contains(&3),
        "open_jaw itself is read the same way: {d:?}"
    );
    for n in &d {
        assert!(
            !upper_face(*n),
            "FAP {n} ({}) of the upper face differs",
            FAPS[n - 1].name
        );
    }
    // The lower lip rides on the jaw: read from the jaw it barely moves, read from neutral it
    // drops with the jaw (raise_b_midlip and its outer twin negative, about FAP 3's size).
    for n in [5, 10, 11, 52, 57, 58] {
        assert!(
            d.contains(&n),
            "FAP {n} ({}) should differ: {d:?}",
            FAPS[n - 1].name
        );
        let (rel, plain) = (a.values[n - 1], b.values[n - 1]);
        assert!(plain < -200, "FAP {n} from neutral: {plain}");
        assert!(
            rel.abs() < plain.abs() / 3,
            "FAP {n}: jaw-relative {rel}, plain {plain}"
        );
    }
}

#[test]
fn modes_agree_while_the_jaw_is_closed() {
    let (jaw, neutral, deformer) = extractors();
    let closed = driven(
        &deformer,
        &[
            (12, 150),
            (13, 150),
            (6, 80),
            (7, 80),
            (5, 60),
            (31, 80),
            (19, 200),
        ],
    );
    let (a, b) = (
        jaw.extract(&closed).unwrap(),
        neutral.extract(&closed).unwrap(),
    );
    assert_eq!(a.values[2], 0, "the jaw is closed");
    assert_eq!(a, b);
    // And a point of a lower-face FAP moved by hand reads the same in both.
    let mut frame = builtin::neutral(0).to_flat();
    let v = builtin::features()
        .vertex(FeaturePoint::new(2, 3))
        .expect("2.3 mapped");
    frame[3 * v + 1] += 1.5;
    assert_eq!(
        jaw.extract(&frame).unwrap(),
        neutral.extract(&frame).unwrap()
    );
}
