//! The binary's heap policy (`fapstream::heap`): accepted by glibc, and memory freed after
//! it stays with the process. A test binary of its own, so no other test allocates or frees
//! large blocks while the resident size is read.

/// Resident bytes of this process.
fn resident() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").expect("statm");
    let pages: u64 = s
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .expect("resident pages");
    pages * 4096
}

/// A 16 MB block is mapped and unmapped on its own under glibc's defaults (its resident
/// size goes back when freed); under the policy it comes from the heap and stays.
#[test]
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn freed_memory_stays_with_the_process() {
    assert!(
        fapstream::heap::retain_freed_memory(),
        "glibc refused the policy"
    );
    let block = vec![1u8; 16 << 20];
    std::hint::black_box(&block);
    let with = resident();
    drop(block);
    let after = resident();
    assert!(
        after + (8 << 20) > with,
        "the freed 16 MB should stay resident: {with} -> {after} bytes"
    );
}

/// The tunables string names the same thresholds.
#[test]
fn tunables_match_the_thresholds() {
    let t = fapstream::heap::glibc_tunables();
    assert!(t.contains(&format!(
        "mmap_threshold={}",
        fapstream::heap::MMAP_THRESHOLD
    )));
    assert!(t.contains(&format!(
        "trim_threshold={}",
        fapstream::heap::TRIM_THRESHOLD
    )));
}
