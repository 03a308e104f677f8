//! Fitting: reconstruction within the noise, soft vs exact side conditions, Gram vs thin SVD,
//! held-out frames, and a training person's refit to their own style.

use crate::model_support::{Synth, clean_frame, dataset, max_diff, vrmse};
use faer::Mat;
use fapstream::model::{
    FaceModel, FitConfig, Kernel, ModelError, NewPersonOptions, SideConditions, Style,
};
use fapstream::model::{SvdMethod, decompose};

#[test]
fn training_sequences_are_reconstructed_within_the_noise() {
    let s = Synth::default();
    let data = dataset(&s);
    let m = FaceModel::fit(&data, &FitConfig::default()).expect("fit");
    let noise_vrmse = s.noise * 3f64.sqrt();
    let (mut sum_data, mut sum_clean, mut count) = (0.0, 0.0, 0.0);
    for (p, person) in m.people().iter().enumerate() {
        for (e, expr) in m.expressions().iter().enumerate() {
            let seq = data.sequence(person, expr).expect("sequence");
            for (t, &theta) in m.thetas(p, e).iter().enumerate() {
                let v = m.synthesize(e, &Style::person(s.people, p), theta);
                sum_data += vrmse(&v, seq.frames.frame(t)).powi(2);
                // Against the clean frame: the geometry is the mean of the noisy neutrals.
                sum_clean += vrmse(&v, &clean_frame(&s, p, e, t)).powi(2);
                count += 1.0;
            }
        }
    }
    let (vd, vc) = ((sum_data / count).sqrt(), (sum_clean / count).sqrt());
    assert!(
        vd < 1.2 * noise_vrmse,
        "vs data {vd} mm, noise {noise_vrmse}"
    );
    assert!(vc < noise_vrmse, "vs clean {vc} mm, noise {noise_vrmse}");
}

#[test]
fn soft_and_exact_side_conditions_agree_on_predictions() {
    let s = Synth::default();
    let data = dataset(&s);
    let soft = FaceModel::fit(&data, &FitConfig::default()).expect("soft");
    let exact = FaceModel::fit(
        &data,
        &FitConfig {
            side: SideConditions::Exact,
            ..FitConfig::default()
        },
    )
    .expect("exact");
    let mut worst = 0.0f64;
    for p in 0..s.people {
        for theta in [0.1, 1.0, 2.2, 3.3, 4.9] {
            let a = soft.synthesize(1, &Style::person(s.people, p), theta);
            let b = exact.synthesize(1, &Style::person(s.people, p), theta);
            worst = worst.max(vrmse(&a, &b));
        }
    }
    assert!(worst < 1e-3, "soft vs exact differ by {worst} mm");
    // Gaussian kernel and lambda > 0 fit too and reconstruct closely.
    for cfg in [
        FitConfig {
            kernel: Kernel::Gaussian,
            ..FitConfig::default()
        },
        FitConfig {
            lambda: 1e-3,
            ..FitConfig::default()
        },
    ] {
        let g = FaceModel::fit(&data, &cfg).expect("variant fit");
        let a = soft.synthesize(0, &Style::person(s.people, 2), 2.0);
        let b = g.synthesize(0, &Style::person(s.people, 2), 2.0);
        assert!(vrmse(&a, &b) < 0.05, "{cfg:?}: {}", vrmse(&a, &b));
    }
}

#[test]
fn gram_and_thin_svd_give_the_same_reconstructions() {
    let f = Mat::from_fn(500, 5, |i, j| {
        ((i * 31 + j * 17) % 23) as f64 - 11.0 + (i as f64 * 0.01).sin() * j as f64
    });
    let a = decompose(f.as_ref(), None, SvdMethod::Gram).expect("gram");
    let b = decompose(f.as_ref(), None, SvdMethod::Thin).expect("thin");
    for p in 0..5 {
        let ra = fapstream::model::GeometryBasis {
            d: a.basis.clone(),
            styles: vec![],
            mean: vec![],
        }
        .face(&a.styles[p]);
        let rb = fapstream::model::GeometryBasis {
            d: b.basis.clone(),
            styles: vec![],
            mean: vec![],
        }
        .face(&b.styles[p]);
        let col: Vec<f64> = (0..500).map(|i| f[(i, p)]).collect();
        assert!(max_diff(&ra, &col) < 1e-9);
        assert!(max_diff(&rb, &col) < 1e-9);
    }
    for (x, y) in a.singular_values.iter().zip(&b.singular_values) {
        assert!((x - y).abs() < 1e-8 * y.max(1.0));
    }
    // Same sign convention: the bases agree column by column.
    assert!((a.basis.as_ref() - b.basis.as_ref()).norm_max() < 1e-6);
    let t = decompose(f.as_ref(), Some(2), SvdMethod::Gram).expect("truncated");
    assert_eq!(t.basis.ncols(), 2);
    assert!(decompose(f.as_ref(), Some(6), SvdMethod::Gram).is_err());
}

#[test]
fn a_training_person_refits_to_their_own_style() {
    let s = Synth::default();
    let data = dataset(&s);
    let m = FaceModel::fit(&data, &FitConfig::default()).expect("fit");
    for p in [0, 3] {
        let person = &m.people()[p];
        for e in 0..2 {
            let seq = data.sequence(person, &m.expressions()[e]).expect("seq");
            let observed: Vec<(f64, &[f64])> = m
                .thetas(p, e)
                .iter()
                .zip(seq.frames.frames())
                .map(|(&t, f)| (t, f.as_slice()))
                .collect();
            let neutral = m.geometry(&Style::person(s.people, p).alpha, 1.0);
            for opts in [
                NewPersonOptions::default(),
                NewPersonOptions {
                    affine: true,
                    ridge: 0.0,
                },
            ] {
                let fitted = m
                    .fit_new_person(e, &observed, &neutral, &opts)
                    .expect("refit");
                let own = &m.motion_basis(e).styles[p];
                assert!(
                    max_diff(&fitted.motion, own) < 1e-6,
                    "{opts:?}: {:?} vs {own:?}",
                    fitted.motion
                );
                for theta in [0.5, 2.0, 4.0] {
                    let a = m.synthesize_person(e, &fitted, theta, 1.0);
                    let b = m.synthesize(e, &Style::person(s.people, p), theta);
                    assert!(max_diff(&a, &b) < 1e-6);
                }
            }
            // A huge ridge pulls the style to the mean.
            let r = m
                .fit_new_person(
                    e,
                    &observed,
                    &neutral,
                    &NewPersonOptions {
                        affine: false,
                        ridge: 1e12,
                    },
                )
                .expect("ridge");
            assert!(max_diff(&r.motion, &m.motion_basis(e).mean) < 1e-3);
        }
        // Projection of the person's own geometry returns their geometry style.
        let g = m.geometry(&Style::person(s.people, p).alpha, 1.0);
        let sg = m.project_geometry(&g).expect("projection");
        assert!(max_diff(&sg, &m.geometry_basis().styles[p]) < 1e-8);
    }
    let bad = m.fit_new_person(
        0,
        &[(0.0, &[1.0][..])],
        &vec![0.0; 3 * s.vertices],
        &NewPersonOptions::default(),
    );
    assert!(matches!(bad, Err(ModelError::Input(_))));
}

#[test]
fn held_out_frames_are_predicted_and_bad_data_is_rejected() {
    let s = Synth::default();
    let data = dataset(&s);
    let m =
        FaceModel::fit_with_frames(&data, &FitConfig::default(), &|t, _| t % 4 != 2).expect("fit");
    let mut worst = 0.0f64;
    for p in 0..s.people {
        let th = m.thetas(p, 0);
        assert_eq!(th.len(), s.frames);
        for t in (0..s.frames).filter(|t| t % 4 == 2) {
            let v = m.synthesize(0, &Style::person(s.people, p), th[t]);
            worst = worst.max(vrmse(&v, &clean_frame(&s, p, 0, t)));
        }
    }
    assert!(worst < 0.1, "held-out frame off by {worst} mm");
    // Missing sequence, no frames kept, bad config.
    let mut missing = data.clone();
    missing.sequences.pop();
    assert!(
        FaceModel::fit(&missing, &FitConfig::default())
            .unwrap_err()
            .to_string()
            .contains("no sequence")
    );
    assert!(FaceModel::fit_with_frames(&data, &FitConfig::default(), &|_, _| false).is_err());
    let bad = FitConfig {
        centres: 1,
        ..FitConfig::default()
    };
    assert!(matches!(
        FaceModel::fit(&data, &bad),
        Err(ModelError::Config(_))
    ));
    let mut nan = data.clone();
    let mut frames = nan.sequences[0].frames.frames().to_vec();
    frames[3][7] = f64::NAN;
    nan.sequences[0].frames = fapstream::face::MeshSequence::new(s.vertices, frames).unwrap();
    assert!(
        FaceModel::fit(&nan, &FitConfig::default())
            .unwrap_err()
            .to_string()
            .contains("frame 3")
    );
    // A bad frame is found whether the fit uses it (checked through the Gram matrix),
    // leaves it out (scanned) or takes the neutral geometry from it.
    let held_out = FaceModel::fit_with_frames(&nan, &FitConfig::default(), &|t, _| t != 3);
    let msg = held_out.unwrap_err().to_string();
    assert!(msg.contains("frame 3, vertex 2"), "{msg}");
    let mut inf = data.clone();
    let last = inf.sequences.len() - 1;
    let mut frames = inf.sequences[last].frames.frames().to_vec();
    frames[0][0] = f64::INFINITY;
    inf.sequences[last].frames = fapstream::face::MeshSequence::new(s.vertices, frames).unwrap();
    let msg = FaceModel::fit(&inf, &FitConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains(&format!("sequence {last} ")) && msg.contains("frame 0, vertex 0"),
        "{msg}"
    );
}
