//! Model benchmarks on 8,000 vertices x 6 people x 2 expressions x 40 frames: fitting, one
//! full synthesised frame on one core, one 70-vertex feature-point frame, peak fitting
//! memory, and the ratio against `benches/numpy_reference.py` (same method, same data) run
//! as a subprocess whose timings interleave with ours, round by round.
//!
//! The fit is timed four ways: as a plain library call (`FaceModel::fit`, fresh memory each
//! time), as the `fapstream` binary fits repeatedly (`eval`: one `Fitter`, each model's
//! memory and the pass's scratch recycled into the next fit; the binary sets no allocator
//! policy), under the glibc heap policy the binary set until 2026-12-17 (a child process of
//! this bench that calls `mallopt` as `fapstream::heap` did, then fits with plain
//! `FaceModel::fit` as the binary then did; its fits interleave with ours and numpy's, as a
//! reference for "no slower than with the policy"), and once in a fresh process each (a
//! one-off `fapstream train`). Each way also reports its minor page faults and the heap
//! bytes it allocates per fit.
//!
//! Run: `cargo bench --bench model` (set FAPSTREAM_BENCH_NO_NUMPY=1 to skip numpy).

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use fapstream::face::Dataset;
use fapstream::model::{FaceModel, FitConfig, Fitter, Style};
use fapstream::model::{SvdMethod, decompose};

/// Counts live heap bytes and their peak, and every byte allocated (growth by realloc
/// included) and the allocations of at least [`BIG`] bytes.
struct Tracking;
static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static ALLOCATED: AtomicUsize = AtomicUsize::new(0);
static BIG_ALLOCS: AtomicUsize = AtomicUsize::new(0);
/// Allocations (and reallocations growing a block) to at least this size are counted as
/// big: glibc maps blocks from 128 KiB up afresh under its default threshold, and half of
/// that also catches buffers just under it. A block grown twice counts twice.
const BIG: usize = 64 << 10;

/// Notes `bytes` newly allocated.
fn note_alloc(bytes: usize) {
    let now = CURRENT.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(now, Ordering::Relaxed);
    ALLOCATED.fetch_add(bytes, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            note_alloc(l.size());
            if l.size() >= BIG {
                BIG_ALLOCS.fetch_add(1, Ordering::Relaxed);
            }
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
                note_alloc(new - l.size());
                if new >= BIG {
                    BIG_ALLOCS.fetch_add(1, Ordering::Relaxed);
                }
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
    Dataset::from_grid(P, E, N, |p, e| (0..T).map(|t| frame(p, e, t)).collect()).expect("frames")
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

/// Minor page faults of this process so far (0 where getrusage is not available).
fn minor_faults() -> u64 {
    #[cfg(target_os = "linux")]
    {
        let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
        // SAFETY: getrusage writes one rusage into the pointer it is given.
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) } == 0 {
            // SAFETY: initialised by the successful call (and zeroed before it).
            return unsafe { usage.assume_init() }.ru_minflt as u64;
        }
    }
    0
}

/// What one fit cost beside its time: minor page faults, heap bytes allocated and
/// allocations of at least [`BIG`] bytes.
#[derive(Clone, Copy, Default)]
struct Cost {
    faults: u64,
    allocated: usize,
    big: usize,
}

impl Cost {
    /// Runs `f` and returns its result, its wall time (ms) and its cost.
    fn of<R>(f: impl FnOnce() -> R) -> (R, f64, Cost) {
        let (f0, a0, b0) = (
            minor_faults(),
            ALLOCATED.load(Ordering::Relaxed),
            big_allocs(),
        );
        let t = Instant::now();
        let r = f();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let cost = Cost {
            faults: minor_faults() - f0,
            allocated: ALLOCATED.load(Ordering::Relaxed) - a0,
            big: big_allocs() - b0,
        };
        (r, ms, cost)
    }

    fn show(&self) -> String {
        format!(
            "{} page faults, {:.2} MB allocated in {} blocks >= 64 KiB",
            self.faults,
            self.allocated as f64 / 1e6,
            self.big
        )
    }
}

fn big_allocs() -> usize {
    BIG_ALLOCS.load(Ordering::Relaxed)
}

/// The numpy reference script.
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/numpy_reference.py");

/// A reference process answering one timing per request line (numpy's `--serve`, or this
/// bench's own old-policy child), so its runs interleave with ours and both see the same
/// machine load (this is a shared 2-core machine; timings of one side taken a minute apart
/// from the other's are not comparable). A reply is a number, optionally followed by the
/// run's page faults.
struct Server {
    child: Child,
    stdin: ChildStdin,
    out: BufReader<ChildStdout>,
    /// The page faults of the last reply, if it gave them.
    faults: Vec<f64>,
}

impl Server {
    /// Starts `cmd`, reads its `checksum` line (compared with ours) and waits for `ready`;
    /// None (with the reason printed) when it cannot run.
    fn start(mut cmd: Command, name: &str, checksum: f64) -> Option<Server> {
        let mut child = match cmd.stdin(Stdio::piped()).stdout(Stdio::piped()).spawn() {
            Ok(c) => c,
            Err(e) => {
                eprintln!("could not start {name}: {e}");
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
            eprintln!("{name} failed to start");
            let _ = child.kill();
            return None;
        };
        let rel = (sum - checksum).abs() / checksum;
        println!("{name} data checksum {sum:.3} vs {checksum:.3} (relative difference {rel:.1e})");
        assert!(rel < 1e-9, "{name} generates different data");
        line.clear();
        if out.read_line(&mut line).ok()? == 0 || line.trim() != "ready" {
            eprintln!("{name} did not start");
            return None;
        }
        let faults = Vec::new();
        Some(Server {
            child,
            stdin,
            out,
            faults,
        })
    }

    /// `numpy_reference.py --serve`, unless skipped or python3 or numpy is missing.
    fn numpy(checksum: f64) -> Option<Server> {
        if std::env::var_os("FAPSTREAM_BENCH_NO_NUMPY").is_some() {
            return None;
        }
        let mut cmd = Command::new("python3");
        cmd.arg(SCRIPT).arg("--serve");
        let s = Server::start(cmd, "numpy", checksum);
        if s.is_none() {
            eprintln!("numpy reference not run (is numpy installed? `pip install numpy`)");
        }
        s
    }

    /// This bench in a child process under the old heap policy ([`POLICY_SERVE`]).
    fn old_policy(checksum: f64) -> Option<Server> {
        let mut cmd = Command::new(std::env::current_exe().ok()?);
        cmd.env(POLICY_SERVE, "1");
        Server::start(cmd, "old-policy child", checksum)
    }

    /// One timing: `fit` (s), `frame` or `feature` (us).
    fn time(&mut self, what: &str) -> f64 {
        writeln!(self.stdin, "{what}").expect("write to a reference");
        self.stdin.flush().expect("flush to a reference");
        let mut line = String::new();
        self.out
            .read_line(&mut line)
            .expect("read from a reference");
        let mut words = line.split_whitespace();
        let value = words.next().and_then(|v| v.parse().ok());
        if let Some(f) = words.next().and_then(|v| v.parse().ok()) {
            self.faults.push(f);
        }
        value.expect("a number from a reference")
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin, "quit");
        let _ = self.stdin.flush();
        let _ = self.child.wait();
    }
}

/// Set in a child run of this bench: serve fits under the old heap policy.
const POLICY_SERVE: &str = "FAPSTREAM_BENCH_OLD_POLICY";

/// The child run: the policy `fapstream::heap::retain_freed_memory` set until 2026-12-17
/// (glibc `mallopt`: blocks up to 32 MiB from the heap, up to 256 MiB of freed memory kept),
/// then one plain `FaceModel::fit` per `fit` line read, answered with its seconds and page
/// faults. Only this reference process is changed, never the bench's own.
fn serve_old_policy() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; it is thread-safe in glibc.
    let applied = unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20) == 1
    };
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    let applied = false;
    let data = data();
    println!("checksum {}", checksum(&data));
    if !applied {
        // No glibc: no policy to compare with.
        return;
    }
    let cfg = FitConfig::default();
    black_box(FaceModel::fit(&data, &cfg).expect("fit"));
    println!("ready");
    for line in std::io::stdin().lines() {
        if line.ok().as_deref() != Some("fit") {
            break;
        }
        // The model is dropped inside the timing, as a repeated fit pays for it.
        let ((), ms, cost) =
            Cost::of(|| drop(black_box(FaceModel::fit(&data, &cfg).expect("fit"))));
        println!("{} {}", ms / 1e3, cost.faults);
    }
}

/// One figure's interleaved runs: our median and, per reference, its median and the median
/// of the per-round ratios reference / ours (in the units of `ours`).
struct Rounds {
    ours: f64,
    refs: Vec<Option<(f64, f64)>>,
}

/// Alternates `ours` and each reference's `what` for `rounds` rounds.
fn paired(
    refs: &mut [&mut Option<Server>],
    what: &str,
    scale: f64,
    rounds: usize,
    mut ours: impl FnMut() -> f64,
) -> Rounds {
    let mut mine = Vec::new();
    let mut theirs: Vec<(Vec<f64>, Vec<f64>)> = refs.iter().map(|_| Default::default()).collect();
    // Every run starts after the same pause: OpenBLAS's worker threads spin for a while
    // after a call (they must not take our cores), and a run straight after another is
    // slower on this machine than one after a rest.
    let pause = || std::thread::sleep(std::time::Duration::from_millis(200));
    for _ in 0..rounds {
        pause();
        let m = ours();
        mine.push(m);
        for (server, (times, ratios)) in refs.iter_mut().zip(theirs.iter_mut()) {
            if let Some(server) = server.as_mut() {
                pause();
                let t = server.time(what) * scale;
                times.push(t);
                ratios.push(t / m);
            }
        }
    }
    let refs = theirs
        .into_iter()
        .map(|(t, r)| (!t.is_empty()).then(|| (median(t), median(r))))
        .collect();
    Rounds {
        ours: median(mine),
        refs,
    }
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

/// Sum of |coordinates|, which numpy's reference compares with its own data's.
fn checksum(data: &Dataset) -> f64 {
    data.sequences
        .iter()
        .flat_map(|s| s.frames.frames().iter().flatten())
        .map(|v| v.abs())
        .sum()
}

/// "X ms, numpy Y ms: Zx" for one reference's figure.
fn against(r: Option<(f64, f64)>, unit: &str) -> String {
    r.map_or(String::new(), |(t, ratio)| {
        format!(" (numpy {t:.1} {unit} beside it: {ratio:.1}x)")
    })
}

fn main() {
    // Cargo passes --bench; nothing else to parse.
    if std::env::var_os(COLD_FIT).is_some() {
        return cold_fit();
    }
    if std::env::var_os(POLICY_SERVE).is_some() {
        return serve_old_policy();
    }
    let data = data();
    let checksum = checksum(&data);
    let cfg = FitConfig::default();
    let threads = std::thread::available_parallelism()
        .map(|t| t.get())
        .unwrap_or(1);
    println!(
        "model bench: {N} vertices x {P} people x {E} expressions x {T} frames, {threads} threads"
    );
    let mut numpy = Server::numpy(checksum);
    let mut policy = Server::old_policy(checksum);

    // Fitting, with heap tracking on the first run.
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let model = FaceModel::fit(&data, &cfg).expect("fit");
    let peak = PEAK.load(Ordering::Relaxed);
    // A plain library call: every fit writes its 30 MB of output into fresh memory (under
    // glibc's defaults a process hands freed pages back, so each fit faults them in).
    let mut plain_cost = Vec::new();
    let plain = paired(&mut [&mut numpy, &mut policy], "fit", 1e3, 9, || {
        // The model is dropped inside the timing, as a repeated fit pays for it.
        let ((), ms, cost) =
            Cost::of(|| drop(black_box(FaceModel::fit(&data, &cfg).expect("fit"))));
        plain_cost.push(cost);
        ms
    });
    // As the binary fits repeatedly (eval): one Fitter, each model recycled into the next.
    let mut fitter = Fitter::new();
    let warm = fitter.fit(&data, &cfg).expect("fit");
    fitter.recycle(warm);
    let mut fitter_cost = Vec::new();
    let binary = paired(&mut [&mut numpy, &mut policy], "fit", 1e3, 9, || {
        let ((), ms, cost) = Cost::of(|| {
            let m = fitter.fit(&data, &cfg).expect("fit");
            fitter.recycle(black_box(m));
        });
        fitter_cost.push(cost);
        ms
    });
    let policy_faults = policy.as_ref().map(|p| median(p.faults.clone()));
    drop(policy);
    let mid = |c: &[Cost]| c[c.len() / 2];
    let data_mb = (P * E * T * 3 * N * 8) as f64 / 1e6;
    println!(
        "fit, one Fitter recycling (as the binary's eval): {:.1} ms{}; per fit {}",
        binary.ours,
        against(binary.refs[0], "ms"),
        mid(&fitter_cost).show()
    );
    println!(
        "fit, plain FaceModel::fit (fresh memory): {:.1} ms{}; per fit {}",
        plain.ours,
        against(plain.refs[0], "ms"),
        mid(&plain_cost).show()
    );
    if let (Some((pb, rb)), Some((pp, rp))) = (binary.refs[1], plain.refs[1]) {
        println!(
            "fit under the old heap policy (child process, plain FaceModel::fit): {pb:.1} ms beside the Fitter runs, {pp:.1} ms beside the plain ones; {:.0} page faults a fit",
            policy_faults.unwrap_or(f64::NAN)
        );
        println!(
            "ratio old policy : fapstream (median of per-round ratios)  {rb:.2}x the Fitter (binary), {rp:.2}x the plain call (above 1: faster than with the policy)"
        );
    }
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
    let frame = paired(&mut [&mut numpy], "frame", 1.0, 9, || {
        per_call(200, 5, |_| {
            i += 1;
            full.frame(i as f64 * 0.013, &mut out);
            black_box(&out);
        }) * 1e6
    });
    let bytes = full.bytes_per_frame() + 4 * full.len();
    println!(
        "full frame ({} values, one core): {:.1} us, {:.1} GB/s effective ({} KB read + written per frame){}",
        full.len(),
        frame.ours,
        bytes as f64 / frame.ours / 1e3,
        bytes / 1000,
        against(frame.refs[0], "us")
    );

    // One 70-vertex feature-point frame.
    let verts: Vec<usize> = (0..70).map(|k| k * (N / 70)).collect();
    let sub = model.prepare(0, &style, Some(&verts));
    let mut out = vec![0.0f32; sub.len()];
    let feature = paired(&mut [&mut numpy], "feature", 1.0, 9, || {
        per_call(20_000, 3, |_| {
            i += 1;
            sub.frame(i as f64 * 0.013, &mut out);
            black_box(&out);
        }) * 1e6
    });
    println!(
        "feature-point frame (70 vertices): {:.3} us{}",
        feature.ours,
        against(feature.refs[0], "us")
    );

    // Slow path for reference.
    let slow = per_call(5, 5, |i| {
        black_box(model.synthesize(0, &style, i as f64 * 0.1));
    });
    println!(
        "synthesize (f64, coefficients from styles each call): {:.2} ms",
        slow * 1e3
    );

    let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
    let ratio =
        |r: Option<(f64, f64)>, target: f64| r.map_or("not run", |r| verdict(r.1 >= target));
    println!(
        "targets: fit >= 5x numpy ({} as the binary fits, {} as a plain library call, {} in fresh processes), binary's fit no slower than the old heap policy ({}), full frame on one core >= 4x numpy ({}), feature frame < 1 us ({}), fit memory < 1 GiB ({})",
        ratio(binary.refs[0], 5.0),
        ratio(plain.refs[0], 5.0),
        cold.map_or("not run", |c| verdict(c.2 >= 5.0)),
        // Within 3% counts as no slower: the per-round spread here is larger than that.
        ratio(binary.refs[1], 0.97),
        ratio(frame.refs[0], 4.0),
        verdict(feature.ours < 1.0),
        verdict(peak < (1 << 30))
    );
}
