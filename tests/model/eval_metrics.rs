//! The eval metrics on hand-made cases: vRMSE, the error summary, and the PCA baseline
//! (exact when K equals the rank of the centred frames).

use fapstream::model::eval::RegionMap;
use fapstream::model::eval::{ErrorAccumulator, vrmse};
use fapstream::model::eval::{matched_components, reconstruct_training};

#[test]
fn vrmse_hand_made() {
    // Frame 1: vertex errors 5 (offset (3, 4, 0)) and 0. Frame 2: errors 1 and 1.
    let t1 = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
    let p1 = [3.0, 4.0, 0.0, 1.0, 1.0, 1.0];
    let t2 = [0.0; 6];
    let p2 = [1.0, 0.0, 0.0, 0.0, 0.0, -1.0];
    // sqrt((25 + 0 + 1 + 1) / 4)
    let want = (27.0f64 / 4.0).sqrt();
    let got = vrmse(&[&p1, &p2], &[&t1, &t2]);
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");

    let regions = RegionMap::uniform(2);
    let mut acc = ErrorAccumulator::new();
    acc.add_frame(&p1, &t1, &regions);
    acc.end_group();
    acc.add_frame(&p2, &t2, &regions);
    acc.end_group();
    let s = acc.summary();
    assert!((s.vrmse - want).abs() < 1e-6);
    assert!((s.mean - 7.0 / 4.0).abs() < 1e-6);
    assert!((s.max - 5.0).abs() < 1e-6);
    assert_eq!(s.count, 4);
    // Per-group vRMSE: sqrt(25/2) and 1; their mean.
    let g = acc.group_vrmse();
    assert!((g[0] - 12.5f64.sqrt()).abs() < 1e-12 && (g[1] - 1.0).abs() < 1e-12);
    let m = acc.mean_group_vrmse().unwrap();
    assert!((m - (12.5f64.sqrt() + 1.0) / 2.0).abs() < 1e-12);
}

/// n frames of dimension d whose centred matrix has rank exactly r.
fn rank_r_frames(n: usize, d: usize, r: usize) -> Vec<Vec<f64>> {
    let base: Vec<f64> = (0..d).map(|j| (j as f64 * 0.37).sin() * 10.0).collect();
    let dirs: Vec<Vec<f64>> = (0..r)
        .map(|k| {
            (0..d)
                .map(|j| ((k + 1) as f64 * j as f64 * 0.91).cos())
                .collect()
        })
        .collect();
    (0..n)
        .map(|i| {
            let mut f = base.clone();
            for (k, dir) in dirs.iter().enumerate() {
                let c = ((i * (k + 2)) as f64 * 1.3).sin() * (k + 1) as f64;
                for (x, v) in f.iter_mut().zip(dir) {
                    *x += c * v;
                }
            }
            f
        })
        .collect()
}

#[test]
fn pca_exact_at_full_rank() {
    let frames = rank_r_frames(20, 30, 4);
    let refs: Vec<&[f64]> = frames.iter().map(|f| f.as_slice()).collect();
    let exact = reconstruct_training(&refs, 4).unwrap();
    let r: Vec<&[f64]> = exact.iter().map(|f| f.as_slice()).collect();
    let e4 = vrmse(&r, &refs);
    assert!(e4 < 1e-9, "K = rank must be exact, got {e4}");
    let short = reconstruct_training(&refs, 3).unwrap();
    let r: Vec<&[f64]> = short.iter().map(|f| f.as_slice()).collect();
    let e3 = vrmse(&r, &refs);
    assert!(e3 > 1e-3, "K < rank must lose something, got {e3}");
    // K = 0 is the mean.
    let mean = reconstruct_training(&refs, 0).unwrap();
    assert!(mean.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn matched_k_formula() {
    // The method note's case: 6 people, 2 expressions, 10 centres, 480 frames -> 161.
    assert_eq!(matched_components(6, 2, 6, 10, 480), 161);
    assert_eq!(matched_components(6, 2, 6, 10, 64), 63);
}
