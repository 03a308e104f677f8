//! The built-in face's geometry: size, topology, feature points and identities.

use fapstream::face::builtin;
use fapstream::face::{FeaturePoint, Mesh};

fn fp(s: &str) -> FeaturePoint {
    s.parse().unwrap()
}

fn at(m: &Mesh, s: &str) -> [f64; 3] {
    let f = builtin::features();
    let v = f
        .vertex(fp(s))
        .unwrap_or_else(|| panic!("feature point {s} missing"));
    m.vertices[v]
}

/// Every feature point FAPs 3-68 move (except the tongue, group 6, which the built-in face
/// does not model), plus those the FAPU need.
const NEEDED: &[&str] = &[
    "2.1", "2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9", "2.10", "3.1", "3.2", "3.3",
    "3.4", "3.5", "3.6", "4.1", "4.2", "4.3", "4.4", "4.5", "4.6", "5.1", "5.2", "5.3", "5.4",
    "8.1", "8.2", "8.3", "8.4", "8.5", "8.6", "8.7", "8.8", "9.1", "9.2", "9.3", "9.15", "10.1",
    "10.2", "10.3", "10.4",
];

#[test]
fn mesh_is_large_and_topology_valid() {
    let m = builtin::neutral(0);
    assert!(m.len() >= 2000, "only {} vertices", m.len());
    assert!(m.len() <= 6000, "{} vertices", m.len());
    let topo = builtin::topology();
    assert!(topo.len() > 3000);
    let mut used = vec![false; m.len()];
    for t in &topo {
        assert_eq!(t.len(), 3);
        assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);
        for &i in t {
            used[i as usize] = true;
        }
    }
    assert!(used.iter().all(|&u| u), "every vertex is in a triangle");
    assert!(m.vertices.iter().flatten().all(|c| c.is_finite()));
    // Realistic size: face ~140 mm wide, head ~200-260 mm tall in the mesh.
    let xs: Vec<f64> = m.vertices.iter().map(|v| v[0]).collect();
    let width =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!((120.0..180.0).contains(&width), "width {width}");
}

#[test]
fn feature_points_present_and_placed() {
    for p in [0usize, 1, 5, 7, 11] {
        let m = builtin::neutral(p);
        for s in NEEDED {
            at(&m, s);
        }
        let x = |s: &str| at(&m, s)[0];
        let y = |s: &str| at(&m, s)[1];
        // Left (+x) / right (-x) pairs.
        for (l, r) in [
            ("2.4", "2.5"),
            ("2.6", "2.7"),
            ("2.8", "2.9"),
            ("3.1", "3.2"),
            ("3.3", "3.4"),
            ("3.5", "3.6"),
            ("4.1", "4.2"),
            ("4.3", "4.4"),
            ("4.5", "4.6"),
            ("5.1", "5.2"),
            ("5.3", "5.4"),
            ("8.3", "8.4"),
            ("8.5", "8.6"),
            ("8.7", "8.8"),
            ("9.1", "9.2"),
            ("10.1", "10.2"),
            ("10.3", "10.4"),
            ("3.7", "3.12"),
            ("3.11", "3.8"),
        ] {
            assert!(
                x(l) > 1.0 && x(r) < -1.0,
                "person {p}: {l} x={} {r} x={}",
                x(l),
                x(r)
            );
        }
        for s in ["2.1", "2.2", "2.3", "2.10", "8.1", "8.2", "9.3", "9.15"] {
            assert!(
                x(s).abs() < 1.0,
                "person {p}: {s} off the midline: {}",
                x(s)
            );
        }
        // Vertical order down the face.
        let chain = [
            "4.3", "3.1", "3.5", "3.3", "9.3", "9.15", "8.1", "2.2", "8.2", "2.10", "2.1",
        ];
        for w in chain.windows(2) {
            assert!(
                y(w[0]) > y(w[1]),
                "person {p}: {} (y={}) not above {} (y={})",
                w[0],
                y(w[0]),
                w[1],
                y(w[1])
            );
        }
        assert!(y("4.1") > y("3.1") && y("4.5") > y("3.7") - 1.0);
        assert!(y("2.2") >= y("2.3"));
        // Brow inner end is nearer the midline than its outer end; eye corners around pupils.
        assert!(x("4.1") < x("4.3") && x("4.3") < x("4.5"));
        assert!(x("3.11") < x("3.5") && x("3.5") < x("3.7"));
        // The nose tip projects furthest forward.
        let m2 = &m;
        let tip = at(m2, "9.3")[2];
        let front = m.vertices.iter().map(|v| v[2]).fold(f64::MIN, f64::max);
        assert!(
            tip > front - 1.0,
            "person {p}: 9.3 (z={tip}) is not at the front (z={front})"
        );
        // Ears on the sides.
        assert!(x("10.1") > 55.0 && x("10.2") < -55.0);
        // The outer lip corner lies outside the inner one.
        assert!(x("8.3") > x("2.4") && x("8.4") < x("2.5"));
    }
}

#[test]
fn fapu_distances_are_realistic() {
    for p in 0..8 {
        let m = builtin::neutral(p);
        let es = at(&m, "3.5")[0] - at(&m, "3.6")[0];
        let irisd = at(&m, "3.1")[1] - at(&m, "3.3")[1];
        let ens = at(&m, "3.5")[1] - at(&m, "9.15")[1];
        let mns = at(&m, "9.15")[1] - at(&m, "2.2")[1];
        let mw = at(&m, "8.3")[0] - at(&m, "8.4")[0];
        let (lo, hi) = (m.vertices.iter()).fold((f64::MAX, f64::MIN), |(lo, hi), v| {
            (lo.min(v[0]), hi.max(v[0]))
        });
        println!(
            "p{p}: ES0 {es:.1}, IRISD0 {irisd:.1}, ENS0 {ens:.1}, MNS0 {mns:.1}, MW0 {mw:.1}, head width with the ears {:.0} mm",
            hi - lo
        );
        assert!((55.0..72.0).contains(&es), "p{p} ES0 {es}");
        assert!((6.0..14.0).contains(&irisd), "p{p} IRISD0 {irisd}");
        assert!((40.0..62.0).contains(&ens), "p{p} ENS0 {ens}");
        assert!((14.0..28.0).contains(&mns), "p{p} MNS0 {mns}");
        assert!((42.0..62.0).contains(&mw), "p{p} MW0 {mw}");
    }
}

#[test]
fn people_differ_and_are_deterministic() {
    let faces: Vec<Mesh> = (0..10).map(builtin::neutral).collect();
    assert_eq!(builtin::neutral(9), faces[9]);
    for i in 0..faces.len() {
        for j in i + 1..faces.len() {
            let rms = (faces[i]
                .vertices
                .iter()
                .zip(&faces[j].vertices)
                .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>())
                .sum::<f64>()
                / faces[i].len() as f64)
                .sqrt();
            assert!(rms > 0.8, "people {i} and {j} differ by only {rms} mm RMS");
        }
    }
}

#[test]
fn eyeballs_sit_behind_the_lids() {
    let m = builtin::neutral(0);
    // The pupil is in the eye opening, between the lid centres and behind the brow.
    for (pupil, up, lo, brow) in [("3.5", "3.1", "3.3", "4.3"), ("3.6", "3.2", "3.4", "4.4")] {
        let p = at(&m, pupil);
        assert!(at(&m, up)[1] > p[1] && at(&m, lo)[1] < p[1]);
        assert!(
            at(&m, brow)[2] > p[2] - 1.0,
            "brow ridge in front of the eye"
        );
        assert!(
            at(&m, "9.3")[2] - p[2] > 20.0,
            "nose tip well in front of the cornea"
        );
    }
}
