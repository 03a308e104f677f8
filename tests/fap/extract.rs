//! FAP extraction: known displacements give known values; head pose; eyeballs; compact frames.

use crate::fap_extract_toy::{face, vertex};
use fapstream::face::FeaturePoint;
use fapstream::fap::{Expression, FapuKind, LipReference, Viseme};
use fapstream::fap::{
    ExtractError, ExtractOptions, EyeMode, FapExtractor, euler_yxz, head_pose_faps, quantise,
    rotation_yxz,
};
use nalgebra::{Point3, Translation3, Vector3};

/// (feature point, displacement in mm, FAP number, expected value).
type Case = ((u8, u8), [f64; 3], usize, i32);

fn extractor(opts: ExtractOptions) -> (Vec<f64>, FapExtractor) {
    let (neutral, map) = face();
    let ex = FapExtractor::new(&neutral, &map, opts).expect("extractor");
    (neutral, ex)
}

fn moved(neutral: &[f64], v: usize, d: [f64; 3]) -> Vec<f64> {
    let mut f = neutral.to_vec();
    for k in 0..3 {
        f[3 * v + k] += d[k];
    }
    f
}

#[test]
fn toy_face_units() {
    let (_, ex) = extractor(ExtractOptions::default());
    let d = ex.fapu().distances;
    assert_eq!(
        [d.irisd0, d.es0, d.ens0, d.mns0, d.mw0],
        [10.0, 64.0, 45.0, 20.0, 50.0]
    );
}

#[test]
fn rounding_is_half_away_from_zero() {
    assert_eq!(quantise(2.5), 3);
    assert_eq!(quantise(-2.5), -3);
    assert_eq!(quantise(2.49), 2);
    assert_eq!(quantise(-0.4), 0);
    assert_eq!(quantise(f64::NAN), 0);
    assert_eq!(quantise(1e20), i32::MAX);
    assert_eq!(quantise(-1e20), i32::MIN);
    assert_eq!(quantise(0.49999999999999994), 0);
    assert_eq!(quantise(-0.5), -1);
    assert_eq!(quantise(1234.5), 1235);
    for k in -2000..2000 {
        let x = f64::from(k) * 0.37;
        assert_eq!(quantise(x), x.round() as i32, "{x}");
    }
}

#[test]
fn translations_per_axis_and_sign() {
    // Without the jaw model every FAP is its point's displacement from neutral.
    let (neutral, ex) = extractor(ExtractOptions {
        lip_reference: LipReference::Neutral,
        ..Default::default()
    });
    let fapu = *ex.fapu();
    let mns = fapu.unit(FapuKind::Mns);
    let mw = fapu.unit(FapuKind::Mw);
    let ens = fapu.unit(FapuKind::Ens);
    let es = fapu.unit(FapuKind::Es);
    // (point, displacement, fap, expected)
    let cases: &[Case] = &[
        ((2, 1), [0.0, -100.0 * mns, 0.0], 3, 100), // open_jaw: down is positive
        ((2, 1), [0.0, 0.0, 40.0 * mns], 14, 40),   // thrust_jaw: forward
        ((2, 1), [-30.0 * mw, 0.0, 0.0], 15, 30),   // shift_jaw: towards the right (-x)
        ((2, 2), [0.0, -20.0 * mns, 0.0], 4, 20),   // lower_t_midlip: down
        ((2, 2), [0.0, 20.0 * mns, 0.0], 4, -20),   // bidirectional: up is negative
        ((2, 3), [0.0, 12.0 * mns, 0.0], 5, 12),    // raise_b_midlip: up
        ((2, 4), [7.5 * mw, 0.0, 0.0], 6, 8),       // stretch_l: left, half rounds away
        ((2, 4), [-7.5 * mw, 0.0, 0.0], 6, -8),
        ((2, 5), [-7.4 * mw, 0.0, 0.0], 7, 7), // stretch_r: right
        ((2, 4), [0.0, 9.0 * mns, 0.0], 12, 9),
        ((2, 3), [0.0, 0.0, 15.0 * mns], 16, 15),
        ((4, 1), [0.0, 33.0 * ens, 0.0], 31, 33),
        ((4, 1), [-21.0 * es, 0.0, 0.0], 37, 21), // squeeze_l: towards the right
        ((4, 2), [21.0 * es, 0.0, 0.0], 38, 21),  // squeeze_r: towards the left
        (
            (3, 1),
            [0.0, -50.0 * fapu.unit(FapuKind::Irisd), 0.0],
            19,
            50,
        ),
        (
            (3, 3),
            [0.0, 50.0 * fapu.unit(FapuKind::Irisd), 0.0],
            21,
            50,
        ),
        ((9, 3), [-5.0 * ens, 0.0, 0.0], 64, 5),
        ((10, 3), [6.0 * ens, 0.0, 0.0], 67, 6),
        ((8, 4), [0.0, 11.0 * mns, 0.0], 60, 11),
    ];
    for &((g, i), d, fap, want) in cases {
        let frame = moved(&neutral, vertex(g, i), d);
        let v = ex.extract(&frame).unwrap();
        assert_eq!(
            v.get(fap),
            Some(want),
            "FAP {fap} for {g}.{i} moved by {d:?}"
        );
        // Nothing else moved.
        for other in v.mask.iter().filter(|&n| n > 2 && n != fap) {
            let info = fapstream::fap::fap(other).unwrap();
            if info.feature_point != Some(FeaturePoint::new(g, i)) {
                assert_eq!(v.get(other), Some(0), "FAP {other} while moving {g}.{i}");
            }
        }
    }
}

#[test]
fn unidirectional_faps_clamp_unless_told_not_to() {
    let (neutral, ex) = extractor(ExtractOptions::default());
    let mns = ex.fapu().unit(FapuKind::Mns);
    let up = moved(&neutral, vertex(2, 1), [0.0, 10.0 * mns, 0.0]);
    assert_eq!(ex.extract(&up).unwrap().get(3), Some(0));
    let back = moved(&neutral, vertex(2, 1), [0.0, 0.0, -10.0 * mns]);
    assert_eq!(ex.extract(&back).unwrap().get(14), Some(0));
    let (_, raw) = extractor(ExtractOptions {
        clamp_unidirectional: false,
        ..Default::default()
    });
    assert_eq!(raw.extract(&up).unwrap().get(3), Some(-10));
    // A bidirectional FAP keeps its sign.
    let lip = moved(&neutral, vertex(2, 3), [0.0, -10.0 * mns, 0.0]);
    assert_eq!(ex.extract(&lip).unwrap().get(5), Some(-10));
}

#[test]
fn mask_follows_feature_points_and_threshold() {
    let (neutral, mut map) = face();
    let full = FapExtractor::new(&neutral, &map, ExtractOptions::default()).unwrap();
    let m = full.mask();
    for n in 3..=68 {
        let expect = !matches!(n, 29 | 30 | 47 | 48 | 49 | 50);
        assert_eq!(m.contains(n), expect, "FAP {n}");
    }
    assert!(!m.contains(1) && !m.contains(2));
    // Without the ears' feature points, the ear FAPs leave the mask.
    let mut reduced = fapstream::face::FeatureMap::new();
    for (p, fv) in map.iter() {
        if p.group != 10 {
            reduced.insert(p, fv.vertex, fv.estimated);
        }
    }
    map = reduced;
    let ex = FapExtractor::new(&neutral, &map, ExtractOptions::default()).unwrap();
    assert!((65..=68).all(|n| !ex.mask().contains(n)));
    assert!(ex.mask().contains(64));
    // Threshold: only what moved more than 2 units.
    let th = FapExtractor::new(
        &neutral,
        &map,
        ExtractOptions {
            moved_threshold: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
    let mns = th.fapu().unit(FapuKind::Mns);
    let mut frame = moved(&neutral, vertex(2, 2), [0.0, -5.0 * mns, 0.0]);
    frame[3 * vertex(2, 3) + 1] += 2.0 * mns; // exactly 2: not beyond the threshold
    let v = th.extract(&frame).unwrap();
    assert_eq!(v.mask.iter().collect::<Vec<_>>(), vec![4]);
    assert_eq!(v.get(4), Some(5));
}

#[test]
fn compact_frame_matches_full_frame() {
    let (neutral, ex) = extractor(ExtractOptions::default());
    let mut frame = neutral.clone();
    for (k, x) in frame.iter_mut().enumerate() {
        *x += ((k * 37) % 11) as f64 * 0.13 - 0.6;
    }
    let full = ex.extract(&frame).unwrap();
    let compact: Vec<f32> = ex
        .vertices()
        .iter()
        .flat_map(|&v| (0..3).map(move |k| v * 3 + k))
        .map(|i| frame[i] as f32)
        .collect();
    let mut out = fapstream::fap::FapValues::default();
    ex.extract_compact(&compact, &mut out).unwrap();
    assert_eq!(out.mask, full.mask);
    for n in out.mask.iter() {
        let (a, b) = (out.get(n).unwrap(), full.get(n).unwrap());
        assert!((a - b).abs() <= 1, "FAP {n}: {a} vs {b} (f32 vs f64)");
    }
    assert!(matches!(
        ex.extract_compact(&compact[1..], &mut out),
        Err(ExtractError::FrameLength { .. })
    ));
    assert!(ex.extract(&frame[3..]).is_err());
}

#[test]
fn head_pose_from_known_rotations() {
    let deg = std::f64::consts::PI / 180.0;
    for &(p, y, r) in &[
        (10.0, 0.0, 0.0),
        (0.0, -25.0, 0.0),
        (0.0, 0.0, 7.0),
        (12.0, -30.0, 5.0),
        (-20.0, 40.0, -15.0),
    ] {
        let rot = rotation_yxz(p * deg, y * deg, r * deg);
        let (pp, yy, rr) = euler_yxz(&rot);
        assert!((pp - p * deg).abs() < 1e-12 && (yy - y * deg).abs() < 1e-12);
        assert!((rr - r * deg).abs() < 1e-12);
        let faps = head_pose_faps(&rot);
        let want = [p, y, r].map(|a| (a * deg / 1e-5).round() as i32);
        assert_eq!(faps, want);
    }
    // Signs: positive pitch turns the face down, positive yaw to its left (+x), positive roll
    // tilts the top of the head to its right (-x).
    let nose = Vector3::new(0.0, 0.0, 1.0);
    let top = Vector3::new(0.0, 1.0, 0.0);
    assert!((rotation_yxz(0.2, 0.0, 0.0) * nose).y < 0.0);
    assert!((rotation_yxz(0.0, 0.2, 0.0) * nose).x > 0.0);
    assert!((rotation_yxz(0.0, 0.0, 0.2) * top).x < 0.0);

    // Through a 4x4 face -> world pose with a translation, relative to a reference pose.
    let (_, mut ex) = extractor(ExtractOptions::default());
    let reference = Translation3::new(5.0, -3.0, 100.0).to_homogeneous()
        * rotation_yxz(0.0, 0.1, 0.0).to_homogeneous();
    let pose = Translation3::new(1.0, 2.0, 3.0).to_homogeneous()
        * rotation_yxz(0.05, 0.1 + 0.0, 0.0).to_homogeneous();
    let mut v = fapstream::fap::FapValues::default();
    ex.add_head_pose(&pose, &mut v);
    assert_eq!(v.get(48), Some(5000));
    assert_eq!(v.get(49), Some(10000));
    ex.set_reference_pose(&reference);
    ex.add_head_pose(&reference, &mut v);
    assert_eq!([v.get(48), v.get(49), v.get(50)], [Some(0); 3]);
}

#[test]
fn eyeballs_from_pupil_motion() {
    let (neutral, ex) = extractor(ExtractOptions {
        eyeball_radius: Some(12.0),
        ..Default::default()
    });
    let pupil = vertex(3, 5);
    let p0 = Point3::new(
        neutral[3 * pupil],
        neutral[3 * pupil + 1],
        neutral[3 * pupil + 2],
    );
    let centre = p0 - Vector3::new(0.0, 0.0, 12.0);
    let (pitch, yaw) = (0.1, -0.2);
    let p = centre + rotation_yxz(pitch, yaw, 0.0) * (p0 - centre);
    let mut frame = neutral.clone();
    frame[3 * pupil..3 * pupil + 3].copy_from_slice(&[p.x, p.y, p.z]);
    let v = ex.extract(&frame).unwrap();
    assert_eq!(v.get(23), Some(-20000));
    assert_eq!(v.get(25), Some(10000));
    assert_eq!(v.get(27), Some(0));
    assert_eq!([v.get(24), v.get(26), v.get(28)], [Some(0); 3]);
    // Without eyes, no eyeball FAPs.
    let (n2, map) = face();
    let off = FapExtractor::new(
        &n2,
        &map,
        ExtractOptions {
            eyes: EyeMode::Off,
            ..Default::default()
        },
    )
    .unwrap();
    assert!((23..=28).all(|n| !off.mask().contains(n)));
}

#[test]
fn viseme_and_expression_are_set_by_the_caller() {
    let (neutral, mut ex) = extractor(ExtractOptions::default());
    let vis = Viseme {
        select1: 3,
        select2: 7,
        blend: 40,
        def: false,
    };
    let expr = Expression {
        select1: 1,
        intensity1: 50,
        select2: 6,
        intensity2: 10,
        init_face: false,
        def: false,
    };
    ex.set_viseme(Some(vis));
    ex.set_expression(Some(expr));
    let v = ex.extract(&neutral).unwrap();
    assert!(v.mask.contains(1) && v.mask.contains(2));
    assert_eq!((v.viseme, v.expression), (vis, expr));
    ex.set_viseme(None);
    let v = ex.extract(&neutral).unwrap();
    assert!(!v.mask.contains(1) && v.mask.contains(2));
}

#[test]
fn bad_feature_map_is_an_error() {
    let (neutral, mut map) = face();
    map.insert(FeaturePoint::new(5, 1), 999_999, false);
    assert!(FapExtractor::new(&neutral, &map, ExtractOptions::default()).is_err());
    assert!(FapExtractor::new(&neutral[..10], &map, ExtractOptions::default()).is_err());
}

#[test]
fn lower_face_faps_are_relative_to_the_jaw() {
    use fapstream::fap::{DeformOptions, FapDeformer};
    let (neutral, map) = face();
    let ex = FapExtractor::new(&neutral, &map, ExtractOptions::default()).unwrap();
    let de = FapDeformer::new(&neutral, &map, None, DeformOptions::default()).unwrap();
    let mut v = fapstream::fap::FapValues::default();
    v.set(3, 400);
    let opened = de.deform(&v);
    // The chin dropped by 400 MNS and moved back on its arc; the lower lip went with it.
    let mns = ex.fapu().unit(FapuKind::Mns);
    let chin = vertex(2, 1);
    assert!((neutral[3 * chin + 1] - opened[3 * chin + 1] - 400.0 * mns).abs() < 1e-6);
    assert!(opened[3 * chin + 2] < neutral[3 * chin + 2] - 0.5);
    let lip = vertex(2, 3);
    assert!(neutral[3 * lip + 1] - opened[3 * lip + 1] > 2.0);
    let back = ex.extract(&opened).unwrap();
    assert_eq!(back.get(3), Some(400));
    for n in [5, 10, 11, 14, 16, 18, 52, 57, 58] {
        let x = back.get(n).unwrap();
        assert!(
            x.abs() <= 1,
            "FAP {n} = {x}: the jaw alone should not move it"
        );
    }
    // Measured from neutral instead, the lower lip reads as moving down.
    let (_, abs) = extractor(ExtractOptions {
        lip_reference: LipReference::Neutral,
        ..Default::default()
    });
    assert!(abs.extract(&opened).unwrap().get(5).unwrap() < -50);
}
