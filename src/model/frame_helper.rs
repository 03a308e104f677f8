//! A helper thread that synthesises the second half of a large frame while the caller does
//! the first.
//!
//! A full frame is bound by memory bandwidth: its f32 coefficients (1.25 MB for 8,000
//! vertices) do not fit one core's L2 cache, but each half fits the L2 of its own core. On a
//! 2-core Xeon VM one core made a full frame in 70-77 us from L3; two cores, each on its half,
//! in 23 us. Starting a thread per frame would cost more than that, so one helper is started
//! on first use and kept: after a job it spins briefly for the next (frames requested back to
//! back hand over in well under a microsecond), then parks until woken.
//!
//! Only frames of at least [`SPLIT_MIN`] values are split (feature-point frames never are),
//! one caller at a time (a second concurrent caller computes its frame alone), and not at
//! all with [`set_frame_helper`]`(false)` or on a single core.

use std::cell::UnsafeCell;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::thread::Thread;
use std::time::{Duration, Instant};

use super::kernels::synth_frame;

/// Frames with fewer values than this are computed by the caller alone: below it the
/// hand-over costs more than half a frame.
pub const SPLIT_MIN: usize = 16_384;

/// How long the helper spins for the next job before it parks.
const SPIN: Duration = Duration::from_micros(200);

/// Split offsets are multiples of this (the widest kernel tile).
const ALIGN: usize = 128;

/// Frames split so far (tests check the split path ran).
#[cfg(test)]
static SPLITS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Whether large frames may use the helper (see [`set_frame_helper`]).
static ENABLED: AtomicBool = AtomicBool::new(true);

/// Allows (the default) or stops the splitting of large frames over the helper thread,
/// process-wide: a real-time process that keeps a core free for other work can turn it off.
/// Frames are the same either way.
pub fn set_frame_helper(enabled: bool) {
    ENABLED.store(enabled, Ordering::Relaxed);
}

/// One half-frame job: the arguments of [`synth_frame`] as raw parts, valid until the
/// helper marks the job done (the caller waits for that before its borrows end).
#[derive(Clone, Copy)]
struct Job {
    out: (*mut f32, usize),
    base: (*const f32, usize),
    coef: (*const f32, usize),
    psi: (*const f32, usize),
    stride: usize,
}

const IDLE: u8 = 0;
const POSTED: u8 = 1;
const DONE: u8 = 2;

/// The shared state of the helper thread.
struct Helper {
    /// Held by the one caller using the helper.
    busy: AtomicBool,
    /// IDLE -> POSTED (caller, job written) -> DONE (helper, job finished) -> IDLE (caller).
    state: AtomicU8,
    job: UnsafeCell<Option<Job>>,
    thread: Thread,
}

// SAFETY: `job` is written only by the caller holding `busy` while `state` is IDLE, and
// read only by the helper after it sees POSTED (Acquire, pairing with the caller's Release);
// the pointers in it are used only until the helper publishes DONE.
unsafe impl Sync for Helper {}

/// The helper, started on first use; None if it could not be started or there is one core.
fn helper() -> Option<&'static Helper> {
    static HELPER: OnceLock<Option<&'static Helper>> = OnceLock::new();
    *HELPER.get_or_init(|| {
        if std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 {
            return None;
        }
        let (tx, rx) = std::sync::mpsc::channel::<&'static Helper>();
        let spawned = std::thread::Builder::new()
            .name("fapstream-frame".into())
            .spawn(move || {
                let Ok(h) = rx.recv() else { return };
                serve(h);
            });
        let handle = spawned.ok()?;
        let h: &'static Helper = Box::leak(Box::new(Helper {
            busy: AtomicBool::new(false),
            state: AtomicU8::new(IDLE),
            job: UnsafeCell::new(None),
            thread: handle.thread().clone(),
        }));
        tx.send(h).ok()?;
        Some(h)
    })
}

/// The helper's loop: run each posted job, spin a while for the next, then park.
fn serve(h: &'static Helper) {
    loop {
        let start = Instant::now();
        let mut spins = 0u32;
        while h.state.load(Ordering::Acquire) != POSTED {
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(64) && start.elapsed() > SPIN {
                // A token from an unpark issued after the check above makes this return
                // at once, so a job posted now is not missed.
                std::thread::park();
            } else {
                std::hint::spin_loop();
            }
        }
        // SAFETY: POSTED was seen with Acquire: the job is written and its borrows live
        // until DONE is published below.
        if let Some(job) = unsafe { *h.job.get() } {
            // The kernel does not panic on these checked parts; should it ever, the caller
            // must still see DONE rather than wait for ever.
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { run(job) }));
        }
        h.state.store(DONE, Ordering::Release);
    }
}

/// Runs one job.
///
/// # Safety
/// The parts must describe live slices, `out` not aliasing the others.
unsafe fn run(job: Job) {
    let out = unsafe { std::slice::from_raw_parts_mut(job.out.0, job.out.1) };
    let base = unsafe { std::slice::from_raw_parts(job.base.0, job.base.1) };
    let coef = unsafe { std::slice::from_raw_parts(job.coef.0, job.coef.1) };
    let psi = unsafe { std::slice::from_raw_parts(job.psi.0, job.psi.1) };
    synth_frame(out, base, coef, psi, job.stride);
}

/// [`synth_frame`] over `n` = min(out, base, stride) values, the second half on the
/// helper thread when the frame is large enough and the helper is free.
pub(crate) fn synth_frame_split(
    out: &mut [f32],
    base: &[f32],
    coef: &[f32],
    psi: &[f32],
    stride: usize,
) {
    let n = out.len().min(base.len()).min(stride);
    let rows_ok = coef.len() >= psi.len().saturating_sub(1) * stride + n;
    if n < SPLIT_MIN || !rows_ok || !ENABLED.load(Ordering::Relaxed) {
        return synth_frame(out, base, coef, psi, stride);
    }
    let Some(h) = helper() else {
        return synth_frame(out, base, coef, psi, stride);
    };
    if h.busy.swap(true, Ordering::Acquire) {
        return synth_frame(out, base, coef, psi, stride);
    }
    #[cfg(test)]
    SPLITS.fetch_add(1, Ordering::Relaxed);
    let mid = (n / 2).div_ceil(ALIGN) * ALIGN;
    let (first, second) = out[..n].split_at_mut(mid);
    let job = Job {
        out: (second.as_mut_ptr(), second.len()),
        base: (base[mid..n].as_ptr(), n - mid),
        coef: (coef[mid..].as_ptr(), coef.len() - mid),
        psi: (psi.as_ptr(), psi.len()),
        stride,
    };
    // SAFETY: `busy` is ours and the state is IDLE, so the helper does not read `job`.
    unsafe { *h.job.get() = Some(job) };
    h.state.store(POSTED, Ordering::Release);
    h.thread.unpark();
    synth_frame(first, &base[..mid], coef, psi, stride);
    // The helper borrows `second`, `base`, `coef` and `psi` until DONE: wait for it here,
    // before any of them can go out of scope.
    let mut spins = 0u32;
    while h.state.load(Ordering::Acquire) != DONE {
        spins = spins.wrapping_add(1);
        if spins.is_multiple_of(1024) {
            std::thread::yield_now();
        } else {
            std::hint::spin_loop();
        }
    }
    // SAFETY: DONE seen: the helper is finished with the job.
    unsafe { *h.job.get() = None };
    h.state.store(IDLE, Ordering::Relaxed);
    h.busy.store(false, Ordering::Release);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Split frames equal the caller-only kernel bit for bit, for sizes around the split
    /// threshold and the tile alignment, from several threads at once (one of them uses the
    /// helper at a time, the others compute alone).
    #[test]
    fn split_frames_equal_unsplit_ones() {
        let k = 13;
        let sizes = [SPLIT_MIN - 1, SPLIT_MIN, SPLIT_MIN + 37, 24_000, 3 * 8_191];
        std::thread::scope(|s| {
            for t in 0..3 {
                s.spawn(move || {
                    for (r, &n) in sizes.iter().enumerate() {
                        let base: Vec<f32> = (0..n).map(|i| (i % 97) as f32 * 0.5).collect();
                        let coef: Vec<f32> = (0..k * n)
                            .map(|i| ((i * 7 + t) % 113) as f32 * 0.01)
                            .collect();
                        let psi: Vec<f32> = (0..k).map(|j| (j + r) as f32 * 0.1 - 0.4).collect();
                        let mut want = vec![0.0f32; n];
                        synth_frame(&mut want, &base, &coef, &psi, n);
                        for _ in 0..20 {
                            let mut got = vec![f32::NAN; n];
                            synth_frame_split(&mut got, &base, &coef, &psi, n);
                            assert_eq!(got, want, "n {n} thread {t}");
                        }
                    }
                });
            }
        });
        if std::thread::available_parallelism().map_or(1, |n| n.get()) >= 2 {
            assert!(SPLITS.load(Ordering::Relaxed) > 0, "no frame was split");
        }
    }

    /// With the helper turned off, frames are still computed (by the caller alone).
    #[test]
    fn disabled_helper_still_computes() {
        let n = SPLIT_MIN * 2;
        let base = vec![1.0f32; n];
        let coef = vec![2.0f32; 3 * n];
        let psi = [1.0f32, 0.5, 0.25];
        let mut out = vec![0.0f32; n];
        set_frame_helper(false);
        synth_frame_split(&mut out, &base, &coef, &psi, n);
        set_frame_helper(true);
        assert!(out.iter().all(|&x| x == 4.5));
    }
}
