//! The library's one threading mechanism: a small work queue over scoped threads
//! (`std::thread::scope`). The fit's blocks and row passes run on up to the threads a
//! [`FitConfig`](super::FitConfig) allows, with results returned in input order so nothing
//! depends on which thread ran what. Every thread is joined before the call returns: no
//! thread outlives a call and no pool stays behind in the process.

use std::num::NonZeroUsize;
use std::sync::Mutex;

/// The threads a pass may use under the cap `cap` (None: one per core the process may run
/// on).
pub(crate) fn thread_count(cap: Option<NonZeroUsize>) -> usize {
    match cap {
        Some(n) => n.get(),
        None => std::thread::available_parallelism().map_or(1, NonZeroUsize::get),
    }
}

/// Applies `f` to every item on up to `threads` threads and returns the results in the
/// items' order. Threads take the next item from a shared queue, so a core slowed by other
/// work takes fewer items. Each thread first makes its scratch state with `init` and reuses
/// it across its items.
pub(crate) fn map_parallel_with<T: Send, R: Send, S: Send>(
    threads: usize,
    items: Vec<T>,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, T) -> R + Sync,
) -> Vec<R> {
    map_parallel_pooled(threads, items, &mut Vec::new(), init, f)
}

/// [`map_parallel_with`] with scratch states kept from one call to the next: `pool` is
/// first topped up with `init` to one state per thread, each thread takes one and puts it
/// back when the queue is empty, so a caller that passes the same pool again reuses the
/// states' memory and makes none. A state's contents must not affect the results (they
/// come back in the pool in no particular order).
pub(crate) fn map_parallel_pooled<T: Send, R: Send, S: Send>(
    threads: usize,
    items: Vec<T>,
    pool: &mut Vec<S>,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, T) -> R + Sync,
) -> Vec<R> {
    let n = items.len();
    let threads = threads.min(n).max(1);
    while pool.len() < threads {
        pool.push(init());
    }
    if threads == 1 {
        let mut state = pool.pop().unwrap_or_else(&init);
        let out = items.into_iter().map(|item| f(&mut state, item)).collect();
        pool.push(state);
        return out;
    }
    let queue = Mutex::new(items.into_iter().enumerate());
    let pooled = Mutex::new(std::mem::take(pool));
    let (queue, states, init, f) = (&queue, &pooled, &init, &f);
    let mut done: Vec<(usize, R)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(move || {
                    let mut out = Vec::new();
                    // A poisoned lock means another worker panicked; its panic is
                    // re-raised by the scope, so a fresh state (or stopping) loses nothing.
                    let taken = states.lock().ok().and_then(|mut s| s.pop());
                    let mut state = taken.unwrap_or_else(init);
                    loop {
                        let next = match queue.lock() {
                            Ok(mut q) => q.next(),
                            Err(_) => None,
                        };
                        let Some((i, item)) = next else { break };
                        out.push((i, f(&mut state, item)));
                    }
                    if let Ok(mut s) = states.lock() {
                        s.push(state);
                    }
                    out
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| match w.join() {
                Ok(v) => v,
                Err(panic) => std::panic::resume_unwind(panic),
            })
            .collect()
    });
    // Every worker has been joined: the lock is free (and unpoisoned, or a panic was
    // re-raised above).
    *pool = pooled.into_inner().unwrap_or_default();
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_order() {
        for threads in [1, 2, 3] {
            let out = map_parallel_with(
                threads,
                (0..1000u64).collect(),
                || 0u64,
                |seen, x| {
                    *seen += 1;
                    (x * x, *seen)
                },
            );
            let squares: Vec<u64> = out.iter().map(|(s, _)| *s).collect();
            assert_eq!(squares, (0..1000u64).map(|x| x * x).collect::<Vec<_>>());
            // Scratch state persists within a thread: some thread saw more than one item.
            assert!(out.iter().any(|(_, seen)| *seen > 1));
        }
        assert!(map_parallel_with(2, Vec::<u8>::new(), || (), |_, x| x).is_empty());
        assert_eq!(thread_count(NonZeroUsize::new(3)), 3);
        assert!(thread_count(None) >= 1);
    }

    #[test]
    fn pooled_states_are_reused_across_calls() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        for threads in [1, 2, 3] {
            // Each state is a buffer tagged with a serial number; the pool starts empty.
            let made = AtomicUsize::new(0);
            let init = || (made.fetch_add(1, Ordering::Relaxed), vec![0u8; 1 << 16]);
            let double = |s: &mut (usize, Vec<u8>), x: u32| (x * 2, s.0);
            let mut pool = Vec::new();
            let first = map_parallel_pooled(threads, (0..64).collect(), &mut pool, init, double);
            // One state per thread, every one back in the pool.
            assert_eq!(made.load(Ordering::Relaxed), threads);
            assert_eq!(pool.len(), threads);
            let mut buffers: Vec<*const u8> = pool.iter().map(|s| s.1.as_ptr()).collect();
            for _ in 0..3 {
                let again =
                    map_parallel_pooled(threads, (0..64).collect(), &mut pool, init, double);
                let doubled: Vec<u32> = (0..64).map(|x| x * 2).collect();
                assert_eq!(first.iter().map(|r| r.0).collect::<Vec<_>>(), doubled);
                assert_eq!(again.iter().map(|r| r.0).collect::<Vec<_>>(), doubled);
            }
            // The later calls made no state: they ran on the pooled ones, buffers and all.
            assert_eq!(made.load(Ordering::Relaxed), threads);
            let mut now: Vec<*const u8> = pool.iter().map(|s| s.1.as_ptr()).collect();
            buffers.sort();
            now.sort();
            assert_eq!(buffers, now);
        }
    }
}
