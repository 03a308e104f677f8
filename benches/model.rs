//! Model benchmarks on 8,000 vertices x 6 people x 2 expressions x 40 frames: fitting, one
//! full synthesised frame, one 70-vertex feature-point frame, peak fitting memory, and the
//! ratio against `benches/numpy_reference.py` (same method, same data) run as a subprocess.
//!
//! Run: `cargo bench --bench model` (set FAPSTREAM_BENCH_NO_NUMPY=1 to skip numpy).

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use fapstream::face::{Dataset, FeatureMap, MeshSequence, Sequence, Units};
use fapstream::model::bilinear::{SvdMethod, decompose};
use fapstream::model::{FaceModel, FitConfig, Style};

/// Counts live heap bytes and their peak.
struct Tracking;
static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        CURRENT.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            if new > l.size() {
                let now = CURRENT.fetch_add(new - l.size(), Ordering::Relaxed) + new - l.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                CURRENT.fetch_sub(l.size() - new, Ordering::Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOC: Tracking = Tracking;

const N: usize = 8000;
const P: usize = 6;
const E: usize = 2;
const T: usize = 40;

/// The benchmark data; `numpy_reference.py` computes the same formula.
fn frame(p: usize, e: usize, t: usize) -> Vec<f64> {
    let (pf, ef) = (p as f64, e as f64);
    let w = std::f64::consts::TAU * t as f64 / T as f64;
    let skew = 0.1 * (pf - 2.5) / 2.5;
    let a = (0.5 - 0.5 * (w + skew * w.sin()).cos()).powf(1.5);
    let amp = (0.8 + 0.1 * pf) * (1.0 + 0.5 * ef);
    let mut out = Vec::with_capacity(3 * N);
    for i in 0..N {
        let fi = i as f64;
        let x0 = 60.0 * ((fi * 0.618034).fract() - 0.5);
        let y0 = 80.0 * ((fi * 0.414214).fract() - 0.5);
        let x = x0 * (1.0 + 0.05 * pf);
        let y = y0 * (1.0 - 0.03 * pf);
        let z =
            30.0 - (x * x + y * y) / 150.0 + (1.0 + 0.3 * pf) * (-(x - 5.0).powi(2) / 200.0).exp();
        let noise = 0.02 * (12.9898 * fi + 78.233 * t as f64 + 37.719 * pf + 11.13 * ef).sin();
        let dz = amp * a * 2.0 * (x0 * (0.05 + 0.02 * ef)).sin();
        let dy = amp * a * a * (y0 * 0.04 + pf).cos();
        out.extend_from_slice(&[x + noise, y + dy - noise, z + dz + noise]);
    }
    out
}

fn data() -> Dataset {
    let mut sequences = Vec::new();
    for p in 0..P {
        for e in 0..E {
            let frames = (0..T).map(|t| frame(p, e, t)).collect();
            sequences.push(Sequence {
                person: format!("p{p}"),
                expression: format!("e{e}"),
                frames: MeshSequence::new(N, frames).expect("frames"),
            });
        }
    }
    Dataset {
        units: Units::Millimetres,
        fps: 25.0,
        topology: Vec::new(),
        features: FeatureMap::new(),
        sequences,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn vm_hwm_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Times `f` per call: median over batches of `per` calls.
fn per_call(per: usize, batches: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut v = Vec::with_capacity(batches);
    for b in 0..batches {
        let t = Instant::now();
        for i in 0..per {
            f(b * per + i);
        }
        v.push(t.elapsed().as_secs_f64() / per as f64);
    }
    median(v)
}

fn numpy() -> Option<(f64, f64, f64, f64)> {
    if std::env::var_os("FAPSTREAM_BENCH_NO_NUMPY").is_some() {
        return None;
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/numpy_reference.py");
    let out = std::process::Command::new("python3").arg(script).output();
    let out = match out {
        Ok(o) if o.status.success() => o,
        Ok(o) => {
            eprintln!(
                "numpy reference failed (is numpy installed? `pip install numpy`):\n{}",
                String::from_utf8_lossy(&o.stderr)
            );
            return None;
        }
        Err(e) => {
            eprintln!("could not run python3: {e}");
            return None;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let get = |key: &str| -> Option<f64> {
        text.lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.trim().parse().ok())
    };
    Some((
        get("checksum ")?,
        get("fit_s")?,
        get("frame_us")?,
        get("feature_us")?,
    ))
}

fn main() {
    // Cargo passes --bench; nothing else to parse.
    let data = data();
    let checksum: f64 = data
        .sequences
        .iter()
        .flat_map(|s| s.frames.frames().iter().flatten())
        .map(|v| v.abs())
        .sum();
    let cfg = FitConfig::default();
    let threads = std::thread::available_parallelism()
        .map(|t| t.get())
        .unwrap_or(1);
    println!(
        "model bench: {N} vertices x {P} people x {E} expressions x {T} frames, {threads} threads"
    );

    // Fitting, with heap tracking on the first run.
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let t = Instant::now();
    let model = FaceModel::fit(&data, &cfg).expect("fit");
    let first = t.elapsed().as_secs_f64();
    let peak = PEAK.load(Ordering::Relaxed);
    let mut fits = vec![first];
    for _ in 0..6 {
        let t = Instant::now();
        black_box(FaceModel::fit(&data, &cfg).expect("fit"));
        fits.push(t.elapsed().as_secs_f64());
    }
    let fit_s = median(fits);
    let data_mb = (P * E * T * 3 * N * 8) as f64 / 1e6;
    println!("fit: {:.1} ms (median of 7)", fit_s * 1e3);
    println!(
        "fit memory: peak heap during fit {:.1} MB above the {:.1} MB of data ({:.1} MB total heap); VmHWM {:.1} MB",
        (peak - base) as f64 / 1e6,
        data_mb,
        peak as f64 / 1e6,
        vm_hwm_kib().unwrap_or(0) as f64 / 1024.0
    );

    // SVD of a 312k x 6 matrix both ways (the decomposition step).
    let f = &model.motion_basis(0).e;
    let gram = per_call(1, 5, |_| {
        black_box(decompose(f.as_ref(), None, SvdMethod::Gram).expect("gram"));
    });
    let thin = per_call(1, 5, |_| {
        black_box(decompose(f.as_ref(), None, SvdMethod::Thin).expect("thin"));
    });
    println!(
        "decomposition of {} x {}: Gram eigen {:.2} ms, thin SVD {:.2} ms",
        f.nrows(),
        f.ncols(),
        gram * 1e3,
        thin * 1e3
    );

    // One full frame, coefficients precomputed (f32).
    let style = Style::mean(P);
    let full = model.prepare(0, &style, None);
    let mut out = vec![0.0f32; full.len()];
    let frame_s = per_call(200, 25, |i| {
        full.frame(i as f64 * 0.013, &mut out);
        black_box(&out);
    });
    let gbs = (full.bytes_per_frame() + 4 * full.len()) as f64 / frame_s / 1e9;
    println!(
        "full frame ({} values): {:.1} us, {:.1} GB/s effective ({} KB read + written per frame)",
        full.len(),
        frame_s * 1e6,
        gbs,
        (full.bytes_per_frame() + 4 * full.len()) / 1000
    );

    // One 70-vertex feature-point frame.
    let verts: Vec<usize> = (0..70).map(|k| k * (N / 70)).collect();
    let sub = model.prepare(0, &style, Some(&verts));
    let mut out = vec![0.0f32; sub.len()];
    let feat_s = per_call(20_000, 25, |i| {
        sub.frame(i as f64 * 0.013, &mut out);
        black_box(&out);
    });
    println!("feature-point frame (70 vertices): {:.3} us", feat_s * 1e6);

    // Slow path for reference.
    let slow = per_call(5, 5, |i| {
        black_box(model.synthesize(0, &style, i as f64 * 0.1));
    });
    println!(
        "synthesize (f64, coefficients from styles each call): {:.2} ms",
        slow * 1e3
    );

    match numpy() {
        Some((sum, nfit, nframe, nfeat)) => {
            let rel = (sum - checksum).abs() / checksum;
            println!(
                "numpy data checksum {sum:.3} vs {checksum:.3} (relative difference {rel:.1e})"
            );
            assert!(rel < 1e-9, "numpy_reference.py generates different data");
            println!(
                "numpy: fit {:.1} ms, full frame {:.1} us, feature frame {:.2} us",
                nfit * 1e3,
                nframe,
                nfeat
            );
            println!(
                "ratio numpy : fapstream  fit {:.1}x  full frame {:.1}x  feature frame {:.1}x",
                nfit / fit_s,
                nframe / (frame_s * 1e6),
                nfeat / (feat_s * 1e6)
            );
        }
        None => println!("numpy: not run"),
    }
    println!(
        "targets: fit >= 5x numpy, full frame >= 5x numpy, feature frame < 1 us ({}), fit memory < 1 GiB ({})",
        if feat_s < 1e-6 { "met" } else { "NOT met" },
        if peak < (1 << 30) { "met" } else { "NOT met" }
    );
}
