//! Model benchmarks on 8,000 vertices x 6 people x 2 expressions x 40 frames: fitting, one
//! full synthesised frame on one core, one 70-vertex feature-point frame, peak fitting
//! memory, and the ratio against `benches/numpy_reference.py` (same method, same data) run
//! as a subprocess whose timings interleave with ours, round by round.
//!
//! The fit is timed three ways: as a plain library call (`FaceModel::fit`, fresh memory each
//! time), as the `fapstream` binary fits repeatedly (`eval`: one `Fitter`, each model's
//! memory recycled into the next fit; the binary sets no allocator policy), and once in a
//! fresh process each (a one-off `fapstream train`).
//!
//! Run: `cargo bench --bench model` (set FAPSTREAM_BENCH_NO_NUMPY=1 to skip numpy).

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use fapstream::face::{Dataset, FeatureMap, MeshSequence, Sequence, Units};
use fapstream::model::{FaceModel, FitConfig, Fitter, Style};
use fapstream::model::{SvdMethod, decompose};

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

/// The numpy reference script.
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/numpy_reference.py");

/// `numpy_reference.py --serve`: one timing per request, so numpy's runs interleave with
/// ours and both see the same machine load (this is a shared 2-core machine; timings of one
/// side taken a minute apart from the other's are not comparable).
struct Numpy {
    child: Child,
    stdin: ChildStdin,
    out: BufReader<ChildStdout>,
}

impl Numpy {
    /// Starts the reference and checks it generated the same data; None (with the reason
    /// printed) when skipped or when python3 or numpy is missing.
    fn start(checksum: f64) -> Option<Numpy> {
        if std::env::var_os("FAPSTREAM_BENCH_NO_NUMPY").is_some() {
            return None;
        }
        let mut child = match Command::new("python3")
            .arg(SCRIPT)
            .arg("--serve")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
        {
            Ok(c) => c,
            Err(e) => {
                eprintln!("could not run python3: {e}");
                return None;
            }
        };
        let stdin = child.stdin.take()?;
        let mut out = BufReader::new(child.stdout.take()?);
        let mut line = String::new();
        let sum: Option<f64> = out
            .read_line(&mut line)
            .ok()
            .and_then(|_| line.strip_prefix("checksum "))
            .and_then(|v| v.trim().parse().ok());
        let Some(sum) = sum else {
            eprintln!("numpy reference failed (is numpy installed? `pip install numpy`)");
            let _ = child.kill();
            return None;
        };
        let rel = (sum - checksum).abs() / checksum;
        println!("numpy data checksum {sum:.3} vs {checksum:.3} (relative difference {rel:.1e})");
        assert!(rel < 1e-9, "numpy_reference.py generates different data");
        line.clear();
        if out.read_line(&mut line).ok()? == 0 || line.trim() != "ready" {
            eprintln!("numpy reference did not start");
            return None;
        }
        Some(Numpy { child, stdin, out })
    }

    /// One timing: `fit` (s), `frame` or `feature` (us).
    fn time(&mut self, what: &str) -> f64 {
        writeln!(self.stdin, "{what}").expect("write to numpy");
        self.stdin.flush().expect("flush to numpy");
        let mut line = String::new();
        self.out.read_line(&mut line).expect("read from numpy");
        line.trim().parse().expect("a number from numpy")
    }
}

impl Drop for Numpy {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin, "quit");
        let _ = self.stdin.flush();
        let _ = self.child.wait();
    }
}

/// Alternates `ours` and numpy's `what` for `rounds` rounds; returns (our median, numpy's
/// median, median of the per-round ratios numpy / ours), in the units of `ours`.
fn paired(
    numpy: &mut Option<Numpy>,
    what: &str,
    scale: f64,
    rounds: usize,
    mut ours: impl FnMut() -> f64,
) -> (f64, Option<(f64, f64)>) {
    let (mut mine, mut theirs, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    // Both sides start each run after the same pause: OpenBLAS's worker threads spin for a
    // while after a call (they must not take our cores), and a run straight after another
    // is slower on this machine than one after a rest.
    let pause = || std::thread::sleep(std::time::Duration::from_millis(200));
    for _ in 0..rounds {
        pause();
        let m = ours();
        mine.push(m);
        if let Some(np) = numpy.as_mut() {
            pause();
            let t = np.time(what) * scale;
            theirs.push(t);
            ratios.push(t / m);
        }
    }
    let theirs = (!theirs.is_empty()).then(|| (median(theirs), median(ratios)));
    (median(mine), theirs)
}

/// Set in a child run of this bench: one fit in a fresh process, printed as `fit_ms X`.
const COLD_FIT: &str = "FAPSTREAM_BENCH_COLD_FIT";

/// The child run: the data, a pause, one timed fit (the case of a one-off `fapstream train`).
fn cold_fit() {
    let data = data();
    std::thread::sleep(std::time::Duration::from_millis(200));
    let t = Instant::now();
    black_box(FaceModel::fit(&data, &FitConfig::default()).expect("fit"));
    println!("fit_ms {}", t.elapsed().as_secs_f64() * 1e3);
}

/// Alternates `rounds` fresh processes of this bench and of numpy's reference, one fit
/// each; returns (our median ms, numpy's median ms, median of per-round ratios).
fn cold_rounds(rounds: usize) -> Option<(f64, f64, f64)> {
    let run = |cmd: &mut Command, key: &str, scale: f64| -> Option<f64> {
        let out = cmd.stderr(Stdio::null()).output().ok()?;
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let line = text.lines().find_map(|l| l.strip_prefix(key))?;
        line.trim().parse::<f64>().ok().map(|v| v * scale)
    };
    let me = std::env::current_exe().ok()?;
    let (mut ours, mut theirs, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..rounds {
        let a = run(Command::new(&me).env(COLD_FIT, "1"), "fit_ms ", 1.0)?;
        let b = run(
            Command::new("python3").arg(SCRIPT).arg("--cold-fit"),
            "fit_s ",
            1e3,
        )?;
        ours.push(a);
        theirs.push(b);
        ratios.push(b / a);
    }
    Some((median(ours), median(theirs), median(ratios)))
}

fn main() {
    // Cargo passes --bench; nothing else to parse.
    if std::env::var_os(COLD_FIT).is_some() {
        return cold_fit();
    }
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
    let mut numpy = Numpy::start(checksum);

    // Fitting, with heap tracking on the first run.
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let model = FaceModel::fit(&data, &cfg).expect("fit");
    let peak = PEAK.load(Ordering::Relaxed);
    // A plain library call: every fit writes its 30 MB of output into fresh memory (under
    // glibc's defaults a process hands freed pages back, so each fit faults them in).
    let (plain_ms, np_plain) = paired(&mut numpy, "fit", 1e3, 9, || {
        let t = Instant::now();
        black_box(FaceModel::fit(&data, &cfg).expect("fit"));
        t.elapsed().as_secs_f64() * 1e3
    });
    // As the binary fits repeatedly (eval): one Fitter, each model recycled into the next.
    let mut fitter = Fitter::new();
    let warm = fitter.fit(&data, &cfg).expect("fit");
    fitter.recycle(warm);
    let (fit_ms, np_fit) = paired(&mut numpy, "fit", 1e3, 9, || {
        let t = Instant::now();
        let m = fitter.fit(&data, &cfg).expect("fit");
        let ms = t.elapsed().as_secs_f64() * 1e3;
        fitter.recycle(black_box(m));
        ms
    });
    let data_mb = (P * E * T * 3 * N * 8) as f64 / 1e6;
    println!(
        "fit: {fit_ms:.1} ms reusing a Fitter's memory (as the binary's eval), {plain_ms:.1} ms as a plain FaceModel::fit (fresh memory; medians of 9)"
    );
    println!(
        "fit memory: peak heap during fit {:.1} MB above the {:.1} MB of data ({:.1} MB total heap); VmHWM {:.1} MB",
        (peak - base) as f64 / 1e6,
        data_mb,
        peak as f64 / 1e6,
        vm_hwm_kib().unwrap_or(0) as f64 / 1024.0
    );

    // One fit in a fresh process each, as a one-off `fapstream train` or training script.
    let cold = numpy.is_some().then(|| cold_rounds(5)).flatten();
    if let Some((ours, theirs, ratio)) = cold {
        println!(
            "fit in a fresh process (one each, 5 rounds): {ours:.1} ms, numpy {theirs:.1} ms, ratio {ratio:.1}x"
        );
    }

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

    // One full frame, coefficients precomputed (f32), on the calling thread alone.
    let style = Style::mean(P);
    let full = model.prepare(0, &style, None);
    let mut out = vec![0.0f32; full.len()];
    let mut i = 0usize;
    let (frame_us, np_frame) = paired(&mut numpy, "frame", 1.0, 9, || {
        per_call(200, 5, |_| {
            i += 1;
            full.frame(i as f64 * 0.013, &mut out);
            black_box(&out);
        }) * 1e6
    });
    let bytes = full.bytes_per_frame() + 4 * full.len();
    println!(
        "full frame ({} values, one core): {frame_us:.1} us, {:.1} GB/s effective ({} KB read + written per frame)",
        full.len(),
        bytes as f64 / frame_us / 1e3,
        bytes / 1000
    );

    // One 70-vertex feature-point frame.
    let verts: Vec<usize> = (0..70).map(|k| k * (N / 70)).collect();
    let sub = model.prepare(0, &style, Some(&verts));
    let mut out = vec![0.0f32; sub.len()];
    let (feat_us, np_feat) = paired(&mut numpy, "feature", 1.0, 9, || {
        per_call(20_000, 3, |_| {
            i += 1;
            sub.frame(i as f64 * 0.013, &mut out);
            black_box(&out);
        }) * 1e6
    });
    println!("feature-point frame (70 vertices): {feat_us:.3} us");

    // Slow path for reference.
    let slow = per_call(5, 5, |i| {
        black_box(model.synthesize(0, &style, i as f64 * 0.1));
    });
    println!(
        "synthesize (f64, coefficients from styles each call): {:.2} ms",
        slow * 1e3
    );

    let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
    match (np_fit, np_plain, np_frame, np_feat) {
        (
            Some((nfit, rfit)),
            Some((nplain, rplain)),
            Some((nframe, rframe)),
            Some((nfeat, rfeat)),
        ) => {
            println!(
                "numpy (interleaved with the runs above): fit {nfit:.1} ms beside the Fitter runs, {nplain:.1} ms beside the plain calls, full frame {nframe:.1} us, feature frame {nfeat:.2} us"
            );
            println!(
                "ratio numpy : fapstream (median of per-round ratios)  fit {rfit:.1}x (Fitter reusing memory, as the binary), {rplain:.1}x (plain FaceModel::fit)  full frame {rframe:.1}x (one core)  feature frame {rfeat:.1}x"
            );
            println!(
                "targets: fit >= 5x numpy ({} as the binary fits, {} as a plain library call, {} in fresh processes), full frame on one core >= 4x numpy ({}), feature frame < 1 us ({}), fit memory < 1 GiB ({})",
                verdict(rfit >= 5.0),
                verdict(rplain >= 5.0),
                cold.map_or("not run", |c| verdict(c.2 >= 5.0)),
                verdict(rframe >= 4.0),
                verdict(feat_us < 1.0),
                verdict(peak < (1 << 30))
            );
        }
        _ => println!(
            "numpy: not run; targets: feature frame < 1 us ({}), fit memory < 1 GiB ({})",
            verdict(feat_us < 1.0),
            verdict(peak < (1 << 30))
        ),
    }
}
