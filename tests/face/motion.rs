//! The built-in face's expressions: structure of the dataset, return to neutral, noise,
//! determinism and the nonlinearity of the motion.

use std::time::Instant;

use fapstream::face::builtin::{self, BuiltinError, BuiltinOptions};
use fapstream::face::{Dataset, FeaturePoint, MeshSequence};

fn quiet(people: usize) -> Dataset {
    builtin::dataset(&BuiltinOptions {
        people,
        noise_mm: 0.0,
        ..Default::default()
    })
}

fn fvert(s: &str) -> usize {
    builtin::features()
        .vertex(s.parse::<FeaturePoint>().unwrap())
        .unwrap()
}

fn max_disp(seq: &MeshSequence, t: usize) -> f64 {
    seq.frame(t)
        .iter()
        .zip(seq.neutral())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

fn peak(seq: &MeshSequence) -> usize {
    (0..seq.n_frames())
        .max_by(|&a, &b| max_disp(seq, a).total_cmp(&max_disp(seq, b)))
        .unwrap()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[test]
fn default_dataset_shape_and_speed() {
    let t0 = Instant::now();
    let d = builtin::dataset(&BuiltinOptions::default());
    let secs = t0.elapsed().as_secs_f64();
    eprintln!("built-in default dataset (8 x 4 x 40) built in {secs:.3} s");
    assert!(secs < 10.0, "took {secs} s");
    assert_eq!(
        d.people(),
        (0..8).map(|p| format!("p{p}")).collect::<Vec<_>>()
    );
    assert_eq!(d.expressions(), ["smile", "surprise", "anger", "sadness"]);
    assert_eq!(d.sequences.len(), 32);
    assert_eq!(d.fps, 25.0);
    assert_eq!(d.n_vertices(), builtin::neutral(0).len());
    assert_eq!(d.topology, builtin::topology());
    assert_eq!(d.features, builtin::features());
    for s in &d.sequences {
        assert_eq!(s.frames.n_frames(), 40);
        assert!(s.frames.head_pose.is_none());
        let p: usize = s.person[1..].parse().unwrap();
        // Frame 0 is exactly the person's neutral face.
        assert_eq!(s.frames.neutral(), builtin::neutral(p).to_flat().as_slice());
    }
}

#[test]
fn expressions_peak_and_return_to_neutral() {
    let opts = BuiltinOptions {
        people: 3,
        noise_mm: 0.0,
        expressions: builtin::expression_names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        ..Default::default()
    };
    let d = builtin::dataset(&opts);
    for s in &d.sequences {
        let f = &s.frames;
        let last = f.n_frames() - 1;
        assert!(
            max_disp(f, last) < 1e-9,
            "{}/{} ends {} mm from neutral",
            s.person,
            s.expression,
            max_disp(f, last)
        );
        assert!(
            max_disp(f, 1) < 0.5,
            "{}/{} jumps at frame 1",
            s.person,
            s.expression
        );
        let pk = peak(f);
        assert!(
            max_disp(f, pk) > 3.0,
            "{}/{} peaks at only {} mm",
            s.person,
            s.expression,
            max_disp(f, pk)
        );
        assert!(
            (8..32).contains(&pk),
            "{}/{} peak at frame {pk}",
            s.person,
            s.expression
        );
        assert!(f.frames().iter().flatten().all(|c| c.is_finite()));
    }
}

#[test]
fn expressions_move_the_right_way() {
    let d = quiet(4);
    let y = |seq: &MeshSequence, t: usize, p: &str| seq.vertex(t, fvert(p))[1];
    let x = |seq: &MeshSequence, t: usize, p: &str| seq.vertex(t, fvert(p))[0];
    for p in d.people() {
        let s = &d.sequence(&p, "smile").unwrap().frames;
        let t = peak(s);
        for (c, side) in [("8.3", 1.0), ("8.4", -1.0)] {
            assert!(y(s, t, c) - y(s, 0, c) > 3.0, "{p} smile: {c} rises");
            assert!(
                (x(s, t, c) - x(s, 0, c)) * side > 1.5,
                "{p} smile: {c} widens"
            );
        }
        let s = &d.sequence(&p, "surprise").unwrap().frames;
        let t = peak(s);
        let open = y(s, t, "2.2") - y(s, t, "2.3");
        assert!(open > 8.0, "{p} surprise: mouth opens {open} mm");
        assert!(
            y(s, t, "4.3") - y(s, 0, "4.3") > 4.0,
            "{p} surprise: brow raised"
        );
        assert!(
            y(s, t, "3.1") - y(s, 0, "3.1") > 1.0,
            "{p} surprise: upper lid raised"
        );
        let s = &d.sequence(&p, "anger").unwrap().frames;
        let t = peak(s);
        assert!(
            y(s, t, "4.1") - y(s, 0, "4.1") < -2.0,
            "{p} anger: inner brow lowered"
        );
        assert!(
            x(s, t, "4.1") - x(s, 0, "4.1") < -1.0,
            "{p} anger: brows squeezed"
        );
        let s = &d.sequence(&p, "sadness").unwrap().frames;
        let t = peak(s);
        assert!(
            y(s, t, "8.3") - y(s, 0, "8.3") < -2.0,
            "{p} sadness: corner down"
        );
        assert!(
            y(s, t, "4.1") - y(s, 0, "4.1") > 2.0,
            "{p} sadness: inner brow raised"
        );
    }
}

#[test]
fn jaw_and_lip_corner_move_on_arcs() {
    let d = quiet(2);
    for (expr, point) in [("surprise", "2.1"), ("surprise", "2.3"), ("smile", "8.3")] {
        let s = &d.sequence("p0", expr).unwrap().frames;
        let v = fvert(point);
        let t_pk = peak(s);
        let (a, b) = (s.vertex(0, v), s.vertex(t_pk, v));
        let chord = sub(b, a);
        let len = chord.iter().map(|c| c * c).sum::<f64>().sqrt();
        let dev = (0..=t_pk)
            .map(|t| {
                let q = sub(s.vertex(t, v), a);
                let along = (0..3).map(|k| q[k] * chord[k]).sum::<f64>() / len;
                ((q.iter().map(|c| c * c).sum::<f64>() - along * along).max(0.0)).sqrt()
            })
            .fold(0.0, f64::max);
        eprintln!("{expr} {point}: travel {len:.2} mm, max deviation from the chord {dev:.3} mm");
        assert!(len > 3.0);
        assert!(
            dev > 0.02 * len,
            "{expr} {point} moves on a straight line (deviation {dev})"
        );
    }
}

#[test]
fn frames_are_not_a_blend_of_one_shape() {
    let d = quiet(2);
    for s in &d.sequences {
        let f = &s.frames;
        let pk = peak(f);
        let m_pk: Vec<f64> = f
            .frame(pk)
            .iter()
            .zip(f.neutral())
            .map(|(a, b)| a - b)
            .collect();
        let nn = m_pk.iter().map(|x| x * x).sum::<f64>();
        let mut worst: f64 = 0.0;
        for t in 1..f.n_frames() {
            let m: Vec<f64> = f
                .frame(t)
                .iter()
                .zip(f.neutral())
                .map(|(a, b)| a - b)
                .collect();
            let mm = m.iter().map(|x| x * x).sum::<f64>();
            if mm < 1e-6 {
                continue;
            }
            let c = m.iter().zip(&m_pk).map(|(a, b)| a * b).sum::<f64>() / nn;
            let res = m
                .iter()
                .zip(&m_pk)
                .map(|(a, b)| (a - c * b).powi(2))
                .sum::<f64>();
            worst = worst.max((res / mm).sqrt());
        }
        assert!(
            worst > 0.1,
            "{}/{}: frames lie in span(neutral, peak) (residual {worst})",
            s.person,
            s.expression
        );
    }
}

#[test]
fn people_move_differently() {
    let d = quiet(5);
    let v = fvert("8.3");
    let curve = |p: &str| -> Vec<f64> {
        let s = &d.sequence(p, "smile").unwrap().frames;
        (0..s.n_frames())
            .map(|t| s.vertex(t, v)[1] - s.vertex(0, v)[1])
            .collect()
    };
    let c0 = curve("p0");
    let differ = (1..5).filter(|p| {
        let c = curve(&format!("p{p}"));
        c.iter().zip(&c0).any(|(a, b)| (a - b).abs() > 0.5)
    });
    assert_eq!(
        differ.count(),
        4,
        "every person's smile timing/intensity differs from p0's"
    );
    // Left-right asymmetry.
    let s = &d.sequence("p1", "smile").unwrap().frames;
    let t = peak(s);
    let l = sub(s.vertex(t, fvert("8.3")), s.vertex(0, fvert("8.3")));
    let r = sub(s.vertex(t, fvert("8.4")), s.vertex(0, fvert("8.4")));
    assert!((l[1] - r[1]).abs() > 0.1, "smile is perfectly symmetric");
}

#[test]
fn seeded_noise_and_determinism() {
    let a = builtin::dataset(&BuiltinOptions {
        people: 2,
        seed: 7,
        ..Default::default()
    });
    let b = builtin::dataset(&BuiltinOptions {
        people: 2,
        seed: 7,
        ..Default::default()
    });
    let c = builtin::dataset(&BuiltinOptions {
        people: 2,
        seed: 8,
        ..Default::default()
    });
    assert_eq!(a, b);
    assert_ne!(a, c);
    // Noise: frame 0 clean; later frames within the noise level of the noise-free motion.
    let clean = builtin::dataset(&BuiltinOptions {
        people: 2,
        seed: 7,
        noise_mm: 0.0,
        ..Default::default()
    });
    for (s, q) in a.sequences.iter().zip(&clean.sequences) {
        assert_eq!(s.frames.frame(0), q.frames.frame(0));
        let last = s.frames.n_frames() - 1;
        let diff: Vec<f64> = s
            .frames
            .frame(last)
            .iter()
            .zip(q.frames.frame(last))
            .map(|(x, y)| x - y)
            .collect();
        let rms = (diff.iter().map(|d| d * d).sum::<f64>() / diff.len() as f64).sqrt();
        assert!((0.015..0.025).contains(&rms), "noise RMS {rms}");
    }
}

#[test]
fn head_motion_is_rigid_and_starts_at_identity() {
    let d = builtin::dataset(&BuiltinOptions {
        people: 1,
        head_motion: true,
        ..Default::default()
    });
    for s in &d.sequences {
        let poses = s.frames.head_pose.as_ref().expect("poses");
        assert_eq!(poses.len(), s.frames.n_frames());
        assert!((poses[0] - nalgebra::Matrix4::identity()).abs().max() < 1e-12);
        let mut moved = 0.0f64;
        for p in poses {
            let r = p.fixed_view::<3, 3>(0, 0);
            assert!(
                (r.transpose() * r - nalgebra::Matrix3::identity())
                    .abs()
                    .max()
                    < 1e-9
            );
            assert!((r.determinant() - 1.0).abs() < 1e-9);
            moved = moved.max((p - nalgebra::Matrix4::identity()).abs().max());
        }
        assert!(moved > 0.01, "the head never moves");
    }
}

#[test]
fn bad_options_are_errors() {
    let e = builtin::try_dataset(&BuiltinOptions {
        expressions: vec!["yawn".into()],
        ..Default::default()
    });
    assert!(matches!(e, Err(BuiltinError::UnknownExpression(ref n)) if n == "yawn"));
    assert!(e.unwrap_err().to_string().contains("smile"));
    assert!(matches!(
        builtin::try_dataset(&BuiltinOptions {
            frames: 7,
            ..Default::default()
        }),
        Err(BuiltinError::TooFewFrames(7))
    ));
    assert!(
        builtin::try_dataset(&BuiltinOptions {
            people: 0,
            ..Default::default()
        })
        .is_err()
    );
    assert!(
        builtin::try_dataset(&BuiltinOptions {
            noise_mm: f64::NAN,
            ..Default::default()
        })
        .is_err()
    );
}

#[test]
fn saves_and_loads_as_a_dataset() {
    let d = builtin::dataset(&BuiltinOptions {
        people: 2,
        frames: 10,
        expressions: vec!["smile".into()],
        head_motion: true,
        ..Default::default()
    });
    let dir = tempfile::tempdir().unwrap();
    d.save(dir.path()).unwrap();
    let back = Dataset::load(dir.path()).unwrap();
    assert_eq!(back.people(), d.people());
    assert_eq!(back.expressions(), d.expressions());
    assert_eq!(back.n_vertices(), d.n_vertices());
    assert_eq!(back.features.len(), d.features.len());
    assert_eq!(back.topology.len(), d.topology.len());
    for (a, b) in d.sequences.iter().zip(&back.sequences) {
        let err = a
            .frames
            .frames()
            .iter()
            .flatten()
            .zip(b.frames.frames().iter().flatten())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-3, "round trip error {err} mm");
        assert!(b.frames.head_pose.is_some());
    }
}
