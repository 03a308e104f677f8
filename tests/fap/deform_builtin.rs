//! Extraction -> deformation on the built-in face (every built-in expression), and every
//! sample `.fap` file in ../shared/data/fap-samples driving it.

use std::path::Path;

use fapstream::face::builtin::{BuiltinOptions, features, topology, try_dataset};
use fapstream::fap::text::read_fap_file;
use fapstream::fap::{DeformOptions, FapDeformer};
use fapstream::fap::{ExtractOptions, FapExtractor, eyeball_centres};
use fapstream::fap::{FAPS, MotionKind};

fn rms(a: &[f64], b: &[f64]) -> f64 {
    let n = (a.len() / 3).max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / n).sqrt()
}

#[test]
fn builtin_round_trip() {
    let data = try_dataset(&BuiltinOptions {
        people: 1,
        frames: 12,
        noise_mm: 0.0,
        ..Default::default()
    })
    .unwrap();
    let features = &data.features;
    let topo = &data.topology;
    let mut report = Vec::new();
    for seq in &data.sequences {
        let neutral = seq.frames.neutral();
        let ex = FapExtractor::new(
            neutral,
            features,
            ExtractOptions {
                eye_centres: eyeball_centres(neutral, features, topo),
                ..Default::default()
            },
        )
        .unwrap();
        let de = FapDeformer::new(neutral, features, Some(topo), DeformOptions::default()).unwrap();
        let (mut err2, mut motion2, mut n, mut worst_fp) = (0.0, 0.0, 0usize, 0.0f64);
        for frame in seq.frames.frames() {
            let v = ex.extract(frame).unwrap();
            let got = de.deform(&v);
            // At the feature points: within half a FAPU step along every driven axis, unless a
            // unidirectional FAP was clamped at 0.
            for info in FAPS.iter() {
                let num = usize::from(info.number);
                if info.motion != MotionKind::Translation || !(3..=68).contains(&num) {
                    continue;
                }
                if (27..=30).contains(&num) || v.get(num).is_none() {
                    continue;
                }
                let Some(vx) = info.feature_point.and_then(|p| features.vertex(p)) else {
                    continue;
                };
                let i = 3 * vx + info.axis.index();
                let unit = ex.fapu().unit(info.unit);
                let moved = (frame[i] - neutral[i]) * info.sign;
                if !info.bidirectional && moved < 0.0 {
                    continue;
                }
                let e = (got[i] - frame[i]).abs();
                worst_fp = worst_fp.max(e / unit);
                assert!(
                    e <= 0.5 * unit + 1e-9,
                    "{}: FAP {num} ({}) off by {e} mm (> {} mm)",
                    seq.expression,
                    info.name,
                    0.5 * unit
                );
            }
            let r = rms(&got, frame);
            let m = rms(frame, neutral);
            err2 += r * r;
            motion2 += m * m;
            n += 1;
        }
        let vrmse = (err2 / n as f64).sqrt();
        let motion = (motion2 / n as f64).sqrt();
        eprintln!(
            "round trip {:<9} vRMSE {vrmse:.3} mm over the whole mesh (motion RMS {motion:.3} mm); \
             worst feature-point error {worst_fp:.3} FAPU",
            seq.expression
        );
        report.push((seq.expression.clone(), vrmse, motion));
    }
    for (e, vrmse, motion) in report {
        assert!(motion > 0.1, "{e}: the expression should move the face");
        // Loose: the re-synthesis explains most of the motion.
        assert!(
            vrmse < 0.75 * motion,
            "{e}: vRMSE {vrmse} mm vs motion {motion} mm"
        );
    }
}

#[test]
fn every_sample_file_animates_the_builtin_face() {
    let dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/fap-samples"
    ));
    if !dir.is_dir() {
        eprintln!("SKIPPED: ../shared/data/fap-samples not found");
        return;
    }
    let mesh = fapstream::face::builtin::neutral(0);
    let neutral = mesh.to_flat();
    let de = FapDeformer::new(
        &neutral,
        &features(),
        Some(&topology()),
        DeformOptions::default(),
    )
    .unwrap();
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "fap"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    for path in files {
        let file = read_fap_file(&path).unwrap().file;
        assert!(!file.frames.is_empty(), "{}", path.display());
        let mut max_move = 0.0f64;
        for v in file.held().iter().step_by(5) {
            let out = de.deform(v);
            assert!(out.iter().all(|x| x.is_finite()), "{}", path.display());
            let m = out
                .chunks_exact(3)
                .zip(neutral.chunks_exact(3))
                .map(|(a, b)| {
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                })
                .fold(0.0, f64::max);
            max_move = max_move.max(m);
        }
        eprintln!(
            "{}: {} frames, largest vertex motion {max_move:.1} mm",
            path.display(),
            file.frames.len()
        );
        assert!(max_move > 0.1, "{} moved nothing", path.display());
        assert!(
            max_move < 150.0,
            "{}: implausible motion {max_move} mm",
            path.display()
        );
    }
}
