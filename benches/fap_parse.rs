//! `.fap` parsing throughput (target: > 50 MB/s). Generates a large, realistic file in
//! memory (Xface-style masks of 48 FAPs, values of a few digits with signs, mask and value
//! line per frame) and measures the tolerant reader on it.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fapstream::fap::FAPS;
use fapstream::fap::FapValues;
use fapstream::fap::text::{FapFile, Profile, WriteOptions, read_fap, write_fap};

/// About `frames` x 330 bytes: 48 FAPs per frame, like the Xface sample files.
fn realistic_file(frames: usize) -> Vec<u8> {
    let faps: Vec<usize> = (3..=20)
        .chain(23..=26)
        .chain(31..=42)
        .chain(48..=60)
        .chain([63])
        .collect();
    let values = (0..frames).map(|k| {
        let mut v = FapValues::default();
        for &n in &faps {
            let amp = f64::from(FAPS[n - 1].i_range) * f64::from(FAPS[n - 1].quant_step) * 0.3;
            let x = ((k as f64) * 0.07 + n as f64 * 0.61).sin() * amp;
            v.set(n, x.round() as i32);
        }
        v
    });
    let file = FapFile::from_values("bench", 25.0, values);
    write_fap(
        &file,
        &WriteOptions {
            profile: Profile::Xface,
            ..Default::default()
        },
    )
    .0
}

fn bench(c: &mut Criterion) {
    let data = realistic_file(30_000);
    let mb = data.len() as f64 / 1e6;
    // A plain figure first (decimal MB/s), best of 5.
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let r = read_fap(black_box(&data)).expect("parses");
        assert_eq!(r.file.frames.len(), 30_000);
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!(
        "fap_parse: {mb:.1} MB file, best {:.1} ms -> {:.0} MB/s (target > 50 MB/s)",
        best * 1e3,
        mb / best
    );
    let mut g = c.benchmark_group("fap_parse");
    g.throughput(Throughput::BytesDecimal(data.len() as u64));
    g.sample_size(20);
    g.bench_function("read_fap_30000_frames", |b| {
        b.iter(|| read_fap(black_box(&data)).map(|r| r.file.frames.len()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
