//! FAP-driven deformation: extraction -> deformation round trips at the feature points and over
//! the whole mesh, lip segmentation, head pose, eyeballs.

use crate::fap_extract_toy;

use crate::fap_extract_toy::{face, vertex};
use fapstream::fap::{DeformOptions, FapDeformer, Side, complete};
use fapstream::fap::{ExtractOptions, FapExtractor, rotation_yxz};
use fapstream::fap::{FAPS, FapValues, FapuKind, MotionKind};

/// A frame of the toy face with every feature point moved by a few mm (jaw opening).
fn expression(neutral: &[f64]) -> Vec<f64> {
    let mut f = neutral.to_vec();
    for (k, (_, p)) in fap_extract_toy::POINTS.iter().enumerate() {
        let s = (k as f64 * 1.7).sin();
        let c = (k as f64 * 0.9).cos();
        f[3 * k] += 1.3 * s;
        f[3 * k + 1] += 2.1 * c - if p[1] < -66.0 { 3.0 } else { 0.0 };
        f[3 * k + 2] += 0.8 * s * c + 0.5;
    }
    // Unidirectional FAPs only go their positive way (the jaw opens and thrusts, the cheeks
    // lift); negative motion would be clamped to 0.
    let jaw = vertex(2, 1);
    f[3 * jaw + 1] = neutral[3 * jaw + 1] - 6.0;
    f[3 * jaw + 2] = neutral[3 * jaw + 2] + 1.0;
    for (g, i) in [(5, 3), (5, 4)] {
        let v = vertex(g, i);
        f[3 * v + 1] = neutral[3 * v + 1] + 1.5;
    }
    f
}

/// Every translation FAP of `values` puts its feature point within half a unit of `target`
/// along the FAP's axis in `got`.
fn assert_feature_points(
    target: &[f64],
    got: &[f64],
    values: &FapValues,
    ex: &FapExtractor,
    features: &fapstream::face::FeatureMap,
) -> usize {
    let mut checked = 0;
    for info in FAPS.iter() {
        let n = usize::from(info.number);
        if info.motion != MotionKind::Translation
            || !(3..=68).contains(&n)
            || (27..=30).contains(&n)
        {
            continue;
        }
        if values.get(n).is_none() {
            continue;
        }
        let Some(v) = info.feature_point.and_then(|p| features.vertex(p)) else {
            continue;
        };
        let i = 3 * v + info.axis.index();
        let unit = ex.fapu().unit(info.unit);
        let err = (got[i] - target[i]).abs();
        assert!(
            err <= 0.5 * unit + 1e-9,
            "FAP {n} ({}) at vertex {v}: error {err} mm > half a unit {}",
            info.name,
            0.5 * unit
        );
        checked += 1;
    }
    checked
}

#[test]
fn toy_round_trip_at_feature_points() {
    let (neutral, map) = face();
    let ex = FapExtractor::new(&neutral, &map, ExtractOptions::default()).unwrap();
    let de = FapDeformer::new(&neutral, &map, None, DeformOptions::default()).unwrap();
    let frame = expression(&neutral);
    let values = ex.extract(&frame).unwrap();
    let got = de.deform(&values);
    let checked = assert_feature_points(&frame, &got, &values, &ex, &map);
    assert_eq!(checked, 54, "every translation FAP of the toy face");
    // The neutral frame stays neutral.
    let zero = ex.extract(&neutral).unwrap();
    let same = de.deform(&zero);
    assert!(same.iter().zip(&neutral).all(|(a, b)| (a - b).abs() < 1e-9));
}

#[test]
fn upper_lip_does_not_drag_the_lower_lip() {
    let (neutral, map) = face();
    let de = FapDeformer::new(&neutral, &map, None, DeformOptions::default()).unwrap();
    let ex = FapExtractor::new(&neutral, &map, ExtractOptions::default()).unwrap();
    let mns = ex.fapu().unit(FapuKind::Mns);
    let mut v = FapValues::default();
    v.set(51, 300); // outer upper lip middle down by 300 MNS (about 6 mm)
    v.set(4, 300);
    let out = de.deform(&v);
    let dy = |u: usize| out[3 * u + 1] - neutral[3 * u + 1];
    assert!((dy(vertex(8, 1)) + 300.0 * mns).abs() < 1e-6);
    assert!((dy(vertex(2, 2)) + 300.0 * mns).abs() < 1e-6);
    // Lower lip points and every vertex below the lip line between the corners stay put.
    for (g, i) in [(2, 3), (8, 2), (8, 7), (8, 8), (2, 8), (2, 9)] {
        assert!(
            dy(vertex(g, i)).abs() < 1e-9,
            "{g}.{i} moved {}",
            dy(vertex(g, i))
        );
    }
    let n = neutral.len() / 3;
    for u in 0..n {
        let (x, y) = (neutral[3 * u], neutral[3 * u + 1]);
        if de.side(u) == Some(Side::Lower) && x.abs() < 20.0 {
            assert!(dy(u).abs() < 1e-9, "lower vertex {u} at ({x}, {y}) moved");
        }
    }
    // Without the segmentation the lower lip would follow.
    let flat = FapDeformer::new(
        &neutral,
        &map,
        None,
        DeformOptions {
            segment_lips: false,
            fill_lips: false,
            ..Default::default()
        },
    )
    .unwrap();
    let mut w = FapValues::default();
    w.set(51, 300);
    let out = flat.deform(&w);
    let below = vertex(8, 2);
    let _ = out[3 * below + 1];
    // The toy grid has vertices just below the lip line near the middle; some of them move.
    let moved = (0..n).filter(|&u| {
        neutral[3 * u + 1] < -67.0
            && neutral[3 * u].abs() < 10.0
            && (out[3 * u + 1] - neutral[3 * u + 1]).abs() > 0.05
    });
    assert!(moved.count() > 0);
}

#[test]
fn head_pose_turns_about_the_pivot() {
    let (neutral, map) = face();
    let de = FapDeformer::new(
        &neutral,
        &map,
        None,
        DeformOptions {
            bake_head_pose: true,
            ..Default::default()
        },
    )
    .unwrap();
    let mut v = FapValues::default();
    assert!(de.head_pose(&v).is_none());
    v.set(48, 10000);
    v.set(49, -20000);
    v.set(50, 5000);
    let m = de.head_pose(&v).unwrap();
    let r = rotation_yxz(0.1, -0.2, 0.05);
    let pivot = nalgebra::Point3::from(de.pivot());
    let out = de.deform(&v);
    for u in [0usize, 10, 77, 300] {
        let p = nalgebra::Point3::new(neutral[3 * u], neutral[3 * u + 1], neutral[3 * u + 2]);
        let want = pivot + r * (p - pivot);
        let got = m.transform_point(&p);
        assert!((want - got).norm() < 1e-9);
        assert!((out[3 * u] - want.x).abs() < 1e-9 && (out[3 * u + 1] - want.y).abs() < 1e-9);
    }
    // And extraction recovers FAPs 48-50 from that pose.
    let ex = FapExtractor::new(&neutral, &map, ExtractOptions::default()).unwrap();
    let mut back = FapValues::default();
    ex.add_head_pose(&m, &mut back);
    assert_eq!(
        [back.get(48), back.get(49), back.get(50)],
        [Some(10000), Some(-20000), Some(5000)]
    );
}

#[test]
fn eyeballs_round_trip_without_topology() {
    let (neutral, map) = face();
    let opts = ExtractOptions {
        eyeball_radius: Some(12.0),
        ..Default::default()
    };
    let ex = FapExtractor::new(&neutral, &map, opts).unwrap();
    let de = FapDeformer::new(
        &neutral,
        &map,
        None,
        DeformOptions {
            eyeball_radius: Some(12.0),
            ..Default::default()
        },
    )
    .unwrap();
    let mut v = FapValues::default();
    v.set(23, 15000);
    v.set(25, -8000);
    let out = de.deform(&v);
    let back = ex.extract(&out).unwrap();
    assert!((back.get(23).unwrap() - 15000).abs() <= 1);
    assert!((back.get(25).unwrap() + 8000).abs() <= 1);
    assert_eq!(back.get(24), Some(0));
}

#[test]
fn lips_and_twins_fill_in() {
    let mut v = FapValues::default();
    v.set(51, 40);
    v.set(6, 12);
    let c = complete(&v, true, false);
    assert_eq!((c.get(4), c.get(53)), (Some(40), Some(12)));
    assert_eq!(c.get(7), None);
    let t = complete(&v, true, true);
    assert_eq!((t.get(7), t.get(54)), (Some(12), Some(12)));
    assert_eq!(t.get(5), None);
}
