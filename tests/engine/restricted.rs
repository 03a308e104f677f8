//! The repertoire keeps only the model restricted to the vertices streaming reads: its
//! stages give exactly the FAPs the full model gives.

use fapstream::engine::Repertoire;
use fapstream::fap::{ExtractOptions, FapExtractor, FapValues, eyeball_centres};
use fapstream::model::{FaceModel, Style};

use crate::support::model;

/// The FAPs of `expression` at `theta` with the extractor built on `model`'s face of `style`
/// (eye centres measured on it) and the model's fast path at the extractor's vertices.
fn faps(
    model: &FaceModel,
    extractor: &FapExtractor,
    expression: usize,
    style: &Style,
    theta: f64,
) -> FapValues {
    let prepared = model.prepare(expression, style, Some(extractor.vertices()));
    let mut compact = vec![0.0f32; prepared.len()];
    prepared.frame(theta, &mut compact);
    let mut out = FapValues::default();
    extractor
        .extract_compact(&compact, &mut out)
        .expect("extract");
    out
}

#[test]
fn the_restricted_repertoire_gives_the_full_models_faps() {
    let full = model();
    let p = full.people().len();
    let mut styled = Style::person(p, 1);
    styled.alpha = (0..p).map(|i| if i < 2 { 0.5 } else { 0.0 }).collect();
    styled.gamma = 1.3;
    styled.tau = 1.4;
    for style in [Style::mean(p), styled] {
        let rep = Repertoire::new(full.clone(), style.clone(), ExtractOptions::default())
            .expect("repertoire");
        let restricted = rep.model();
        assert!(
            restricted.n_vertices() * 5 < full.n_vertices(),
            "{} of {} vertices kept",
            restricted.n_vertices(),
            full.n_vertices()
        );
        assert!(restricted.topology().is_empty());
        let stage = rep.stage().expect("stage");
        // The full model's extractor, built as before the restriction.
        let neutral = full.geometry(&style.alpha, style.gamma);
        let opts = ExtractOptions {
            eye_centres: eyeball_centres(&neutral, full.features(), full.topology()),
            ..ExtractOptions::default()
        };
        assert!(
            opts.eye_centres.iter().all(Option::is_some),
            "the eyes are measured"
        );
        let extractor = FapExtractor::new(&neutral, full.features(), opts).expect("extractor");
        assert_eq!(extractor.mask(), stage.extractor().mask());
        let full_neutral: Vec<f32> = extractor
            .vertices()
            .iter()
            .flat_map(|&v| &neutral[3 * v..3 * v + 3])
            .map(|&x| x as f32)
            .collect();
        assert_eq!(full_neutral, stage.neutral());
        for e in 0..full.expressions().len() {
            for theta in [0.3, 1.6, 3.1, 4.7] {
                let a = faps(&full, &extractor, e, &style, theta);
                let b = faps(restricted, stage.extractor(), e, &style, theta);
                assert_eq!(a, b, "expression {e}, theta {theta}");
                assert!((3..=68).any(|n| a.get(n).unwrap_or(0) != 0));
            }
        }
    }
}
