//! The threads a Zenoh session leaves behind, counted in `/proc/self/task` of a process of
//! their own (this test binary run again on one test; the other tests share Zenoh's pools).
//!
//! fapstream's own threads (the bus thread, a queryable's) end with the last user of a
//! session. Zenoh 1.10's runtime pools do not: they are process statics (`ZRUNTIME_POOL` in
//! `zenoh-runtime`), started at the first session and never shut down while the process
//! lives (the crate's one way out, `ZRuntimePoolGuard`, frees the statics in place and leaves
//! any later session using freed memory, so only a process's last act may use it). What is
//! checked: they are only Zenoh's runtime workers, and opening and closing sessions again
//! adds none.

use std::collections::BTreeMap;
use std::process::Command;
use std::time::{Duration, Instant};

use fapstream::zenoh::{Bus, BusConfig};

use crate::common::endpoint;

const INNER: &str = "FAPSTREAM_ZENOH_THREADS_INNER";

/// The process's threads by name (`/proc/self/task/*/comm`), counted.
fn threads() -> BTreeMap<String, usize> {
    let mut names = BTreeMap::new();
    for task in std::fs::read_dir("/proc/self/task").expect("/proc/self/task") {
        let comm = task.unwrap().path().join("comm");
        if let Ok(name) = std::fs::read_to_string(comm) {
            *names.entry(name.trim().to_string()).or_insert(0) += 1;
        }
    }
    names
}

fn total(t: &BTreeMap<String, usize>) -> usize {
    t.values().sum()
}

/// Two sessions that meet and carry a query (a queryable's thread too), then close.
fn one_round() -> BTreeMap<String, usize> {
    let e = endpoint();
    let a = Bus::open(&BusConfig::listening(&e)).unwrap();
    let b = Bus::open(&BusConfig::connecting(&e)).unwrap();
    let _q = a
        .queryable("fapstream/threads/control", Box::new(|_| b"{}".to_vec()))
        .unwrap();
    let until = Instant::now() + Duration::from_secs(10);
    let mut answered = false;
    while !answered && Instant::now() < until {
        let replies = b
            .query(
                "fapstream/threads/control",
                Vec::new(),
                Duration::from_millis(500),
            )
            .unwrap();
        answered = replies.next_reply().is_some_and(|r| r.is_ok());
    }
    assert!(answered, "the two sessions did not meet in 10 s");
    threads()
}

/// What is left once the sessions have closed: the named threads after their shutdown
/// (Zenoh's blocking pools' idle threads end on their own later; they are not counted).
fn after_close() -> BTreeMap<String, usize> {
    std::thread::sleep(Duration::from_millis(300));
    threads()
}

#[test]
#[ignore = "run in a process of its own by sessions_leave_only_zenohs_runtime_workers"]
fn inner_thread_count() {
    if std::env::var_os(INNER).is_none() {
        return;
    }
    let before = threads();
    let open = one_round();
    let first = after_close();
    let again = (0..2).map(|_| {
        one_round();
        after_close()
    });
    let rounds: Vec<_> = again.collect();
    println!(
        "threads: before {} {before:?}; with two sessions {} {open:?}; after closing {} {first:?}; after two more rounds {:?}",
        total(&before),
        total(&open),
        total(&first),
        rounds.iter().map(total).collect::<Vec<_>>()
    );
    let ours = |t: &BTreeMap<String, usize>| {
        t.keys()
            .filter(|n| n.starts_with("fapstream-zenoh"))
            .count()
    };
    assert!(ours(&open) > 0, "no bus thread while open: {open:?}");
    assert_eq!(
        ours(&first),
        0,
        "a fapstream thread outlived its session: {first:?}"
    );
    // What outlives the sessions: Zenoh's runtime workers (`app-0`, `rx-1`, `net-0`, ...).
    let zenoh_worker = |n: &str| {
        n.split_once('-').is_some_and(|(pool, id)| {
            ["app", "acc", "tx", "rx", "net"].contains(&pool) && id.parse::<u32>().is_ok()
        })
    };
    for (name, count) in &first {
        let was = before.get(name).copied().unwrap_or(0);
        assert!(
            *count <= was || zenoh_worker(name),
            "{name} ({count}) outlived the sessions: before {before:?}, after {first:?}"
        );
    }
    // Opening and closing again adds no worker: at most a thread or two of the runtimes'
    // blocking pools (named as their workers are), which end after 10 s idle.
    for r in &rounds {
        assert!(
            total(r) <= total(&first) + 2,
            "threads grew: {first:?} -> {r:?}"
        );
    }
}

#[test]
fn sessions_leave_only_zenohs_runtime_workers() {
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "threads::inner_thread_count",
            "--exact",
            "--include-ignored",
            "--nocapture",
        ])
        .env(INNER, "1")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("threads: before"),
        "the inner test did not run: {text}"
    );
    for line in text.lines().filter(|l| l.starts_with("threads:")) {
        println!("{line}");
    }
}
