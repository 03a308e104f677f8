//! The process's heap policy: keep freed memory for reuse rather than hand it back to the
//! kernel after every large free.
//!
//! Fitting writes its stacked coefficient matrices (30 MB on the benchmark case) into fresh
//! memory. Under glibc's defaults a process that fits more than once (`fapstream eval` fits
//! 2 + 2P models) returns those pages to the kernel after each fit and faults them in again
//! for the next: about 8,000 page faults a fit, which took 60 ms fits to 40 ms when removed
//! on a 2-core VM where a fault costs 3-5 us. The `fapstream` binary applies
//! [`retain_freed_memory`] at start-up; library users choose for their own process.

/// Largest allocation served from the heap rather than a fresh mapping: glibc's upper limit
/// on 64-bit targets (a block above it is mapped and unmapped on its own, as by default).
pub const MMAP_THRESHOLD: usize = 32 << 20;

/// Free memory the heap may keep at its top before it gives any back to the kernel.
pub const TRIM_THRESHOLD: usize = 256 << 20;

/// Sets the policy on this process's C allocator: blocks up to [`MMAP_THRESHOLD`] come
/// from the heap and up to [`TRIM_THRESHOLD`] of freed memory stays with the process.
/// Returns whether it was applied (glibc on Linux); elsewhere it does nothing and returns
/// false. The cost is resident memory: a process keeps up to the threshold after its peak.
pub fn retain_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes allocator parameters; it is thread-safe in glibc.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD as libc::c_int) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD as libc::c_int) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    false
}

/// The same policy as a `GLIBC_TUNABLES` value, for starting another glibc program (the
/// model benchmark's numpy reference) under it.
pub fn glibc_tunables() -> String {
    format!(
        "glibc.malloc.mmap_threshold={MMAP_THRESHOLD}:glibc.malloc.trim_threshold={TRIM_THRESHOLD}"
    )
}
