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
pub(crate) fn map_parallel_with<T: Send, R: Send, S>(
    threads: usize,
    items: Vec<T>,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, T) -> R + Sync,
) -> Vec<R> {
    let n = items.len();
    let threads = threads.min(n);
    if threads <= 1 {
        let mut state = init();
        return items.into_iter().map(|item| f(&mut state, item)).collect();
    }
    let queue = Mutex::new(items.into_iter().enumerate());
    let (queue, init, f) = (&queue, &init, &f);
    let mut done: Vec<(usize, R)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(move || {
                    let mut out = Vec::new();
                    let mut state = init();
                    loop {
                        // A poisoned lock means another worker panicked; its panic is
                        // re-raised by the scope, so stopping here loses nothing.
                        let next = match queue.lock() {
                            Ok(mut q) => q.next(),
                            Err(_) => None,
                        };
                        let Some((i, item)) = next else { break };
                        out.push((i, f(&mut state, item)));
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
}
