//! Synthesis controls (tau, gamma, mean style), the prepared fast path and the SVD sign
//! convention.

use crate::model_support::{Synth, dataset, max_diff};
use fapstream::model::{FaceModel, FitConfig, Style};
use nalgebra::{Isometry3, Vector3};

fn model() -> (FaceModel, Synth) {
    let s = Synth::default();
    (
        FaceModel::fit(&dataset(&s), &FitConfig::default()).expect("fit"),
        s,
    )
}

#[test]
fn tau_scales_motion_exactly() {
    let (m, s) = model();
    let p = s.people;
    let geo = m.geometry(&Style::person(p, 1).alpha, 1.0);
    let mut peak = 0.0f64;
    for theta in [0.3, 1.7, 3.1, 5.0] {
        let base = m.synthesize(0, &Style::person(p, 1), theta);
        let m1: Vec<f64> = base.iter().zip(&geo).map(|(v, g)| v - g).collect();
        peak = peak.max(m1.iter().map(|x| x.abs()).fold(0.0, f64::max));
        for tau in [0.0, 0.5, 1.25, 1.75] {
            let st = Style {
                tau,
                ..Style::person(p, 1)
            };
            let v = m.synthesize(0, &st, theta);
            let mt: Vec<f64> = v.iter().zip(&geo).map(|(v, g)| v - g).collect();
            let scaled: Vec<f64> = m1.iter().map(|x| tau * x).collect();
            assert!(max_diff(&mt, &scaled) < 1e-9, "tau {tau}");
        }
    }
    assert!(peak > 0.05, "motion too small to test: {peak}");
}

#[test]
fn gamma_zero_and_mean_style_give_the_mean_face() {
    let (m, s) = model();
    let data = dataset(&s);
    let d = 3 * s.vertices;
    // Arithmetic mean of the people's geometries (mean of each person's neutral frames).
    let mut mean = vec![0.0; d];
    for seq in &data.sequences {
        for (a, b) in mean.iter_mut().zip(seq.frames.neutral()) {
            *a += b / data.sequences.len() as f64;
        }
    }
    for i in 0..s.people {
        let g0 = m.geometry(&Style::person(s.people, i).alpha, 0.0);
        assert!(max_diff(&g0, &mean) < 1e-9, "gamma 0, person {i}");
    }
    let gm = m.geometry(&Style::mean(s.people).alpha, 1.0);
    assert!(max_diff(&gm, &mean) < 1e-9);
    // gamma = 1 is the person; a caricature moves away from the mean proportionally.
    let g1 = m.geometry(&Style::person(s.people, 2).alpha, 1.0);
    let g13 = m.geometry(&Style::person(s.people, 2).alpha, 1.3);
    for ((a, b), c) in g13.iter().zip(&g1).zip(&mean) {
        assert!((a - (c + 1.3 * (b - c))).abs() < 1e-9);
    }
    assert!(max_diff(&g1, &mean) > 0.1);
    // The mean style's motion is the mean of the people's motions.
    let theta = 2.5;
    let vm = m.synthesize(1, &Style::mean(s.people), theta);
    let mut avg = vec![0.0; d];
    for i in 0..s.people {
        let v = m.synthesize(1, &Style::person(s.people, i), theta);
        for (a, b) in avg.iter_mut().zip(&v) {
            *a += b / s.people as f64;
        }
    }
    assert!(max_diff(&vm, &avg) < 1e-9);
}

#[test]
fn prepared_matches_synthesize_on_a_subset() {
    let (m, s) = model();
    let verts = [0usize, 5, 17, 42, 199, 120];
    let mut style = Style::from_weights(
        &m,
        Some(&[("p0".into(), 0.5), ("p1".into(), 0.5)]),
        Some(&[("p2".into(), 0.7), ("p3".into(), 0.3)]),
        1.3,
        1.25,
    )
    .expect("style");
    for pose in [
        None,
        Some(Isometry3::new(
            Vector3::new(1.0, -2.0, 30.0),
            Vector3::new(0.1, 0.2, -0.05),
        )),
    ] {
        style.head_pose = pose;
        let prep = m.prepare(1, &style, Some(&verts));
        assert_eq!(prep.len(), 3 * verts.len());
        let full = m.prepare(1, &style, None);
        assert_eq!(full.len(), 3 * s.vertices);
        let mut out = vec![0.0f32; prep.len()];
        let mut out_full = vec![0.0f32; full.len()];
        for theta in [0.0, 0.9, 3.0, 4.4, 6.2] {
            let v = m.synthesize(1, &style, theta);
            prep.frame(theta, &mut out);
            full.frame(theta, &mut out_full);
            for (j, &vi) in verts.iter().enumerate() {
                for c in 0..3 {
                    let want = v[3 * vi + c];
                    assert!(
                        (out[3 * j + c] as f64 - want).abs() < 1e-3,
                        "subset {vi}.{c}"
                    );
                }
            }
            for (a, b) in out_full.iter().zip(&v) {
                assert!((*a as f64 - b).abs() < 1e-3);
            }
        }
    }
    assert!(m.try_prepare(0, &style, Some(&[s.vertices])).is_err());
    assert!(m.try_prepare(9, &style, None).is_err());
}

#[test]
fn sign_convention_is_deterministic() {
    let s = Synth::default();
    let data = dataset(&s);
    let a = FaceModel::fit(&data, &FitConfig::default()).expect("fit");
    let b = FaceModel::fit(&data, &FitConfig::default()).expect("fit");
    for e in 0..2 {
        let (ea, eb) = (&a.motion_basis(e).e, &b.motion_basis(e).e);
        assert_eq!(ea, eb);
        assert_eq!(a.motion_basis(e).styles, b.motion_basis(e).styles);
        for j in 0..ea.ncols() {
            let big = ea
                .col(j)
                .iter()
                .fold(0.0f64, |m, &x| if x.abs() > m.abs() { x } else { m });
            assert!(big > 0.0, "column {j}: largest entry {big}");
        }
    }
    let d = &a.geometry_basis().d;
    for j in 0..d.ncols() {
        let big = d
            .col(j)
            .iter()
            .fold(0.0f64, |m, &x| if x.abs() > m.abs() { x } else { m });
        assert!(big > 0.0);
    }
}

#[test]
fn style_weights_are_checked() {
    let (m, _) = model();
    let bad_sum = Style::from_weights(&m, Some(&[("p0".into(), 0.5)]), None, 1.0, 1.0);
    assert!(bad_sum.unwrap_err().to_string().contains("sum"));
    let unknown = Style::from_weights(&m, None, Some(&[("zz".into(), 1.0)]), 1.0, 1.0);
    assert!(unknown.unwrap_err().to_string().contains("zz"));
    assert!(Style::from_weights(&m, None, None, f64::NAN, 1.0).is_err());
    assert_eq!(
        Style::from_weights(&m, None, None, 1.0, 1.0).unwrap(),
        Style::mean(4)
    );
}
