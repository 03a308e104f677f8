//! FAP extraction of one frame (issue 5: under 1 µs). Uses the built-in face: the compact
//! feature-point buffer that `Prepared::frame` fills, and a full frame for comparison.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use fapstream::fap::FapValues;
use fapstream::fap::{ExtractOptions, FapExtractor, eyeball_centres};

fn setup() -> (FapExtractor, Vec<f64>, Vec<f32>) {
    let neutral = fapstream::face::builtin::neutral(0).to_flat();
    let features = fapstream::face::builtin::features();
    let topology = fapstream::face::builtin::topology();
    let opts = ExtractOptions {
        eye_centres: eyeball_centres(&neutral, &features, &topology),
        ..Default::default()
    };
    let ex = FapExtractor::new(&neutral, &features, opts).expect("extractor on the built-in face");
    let mut frame = neutral.clone();
    for (k, x) in frame.iter_mut().enumerate() {
        *x += ((k * 7919) % 13) as f64 * 0.11 - 0.6;
    }
    let compact: Vec<f32> = ex
        .vertices()
        .iter()
        .flat_map(|&v| (0..3).map(move |k| 3 * v + k))
        .map(|i| frame[i] as f32)
        .collect();
    (ex, frame, compact)
}

fn bench(c: &mut Criterion) {
    let (ex, frame, compact) = setup();
    let mut out = FapValues::default();
    println!(
        "built-in face: {} FAPs from {} vertices",
        ex.mask().count(),
        ex.vertices().len()
    );
    c.bench_function("fap_extract_compact_frame", |b| {
        b.iter(|| {
            ex.extract_compact(black_box(&compact), &mut out).unwrap();
            black_box(&out);
        })
    });
    c.bench_function("fap_extract_full_frame", |b| {
        b.iter(|| {
            ex.extract_into(black_box(&frame), &mut out).unwrap();
            black_box(&out);
        })
    });
    // A plain figure for the README: mean over many frames.
    let n = 200_000u32;
    let start = Instant::now();
    for _ in 0..n {
        ex.extract_compact(black_box(&compact), &mut out).unwrap();
        black_box(&out);
    }
    let ns = start.elapsed().as_nanos() as f64 / f64::from(n);
    println!(
        "fap extraction: {ns:.0} ns per frame ({} FAPs, compact buffer), target < 1000 ns",
        ex.mask().count()
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
