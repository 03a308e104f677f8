//! Per-call CPU time for the protocol's benches, so their figures do not depend on how busy
//! the machine is. Included with `#[path = "common/cpu.rs"] mod cpu;`.

/// CPU time of this thread in ns (Linux `/proc/thread-self/schedstat`, first field); `None`
/// elsewhere.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Runs `f` a tenth of `iters` times to warm up, then `iters` times, and returns ns per call
/// and what they are: "CPU" time, or "wall" time where schedstat is missing.
pub fn per_call(iters: u32, mut f: impl FnMut()) -> (f64, &'static str) {
    for _ in 0..iters / 10 {
        f();
    }
    let wall = std::time::Instant::now();
    let cpu0 = thread_cpu_ns();
    for _ in 0..iters {
        f();
    }
    match (cpu0, thread_cpu_ns()) {
        (Some(a), Some(b)) => ((b - a) as f64 / f64::from(iters), "CPU"),
        _ => (wall.elapsed().as_nanos() as f64 / f64::from(iters), "wall"),
    }
}
