//! Engine tests: the clock, the performer, the pipeline with a stalled sink, the control
//! protocol over a real TCP socket, and `stream` / `play` / `demo` runs of the real binary.
//!
//! This test binary (only it) installs a counting global allocator: allocations are counted
//! for threads that switched counting on ([`count_allocations_here`]), which is how the clock
//! thread is shown not to allocate per tick.

mod alloc_free;
mod cli;
#[path = "../cli_support/mod.rs"]
mod cli_support;
mod clock;
mod control;
mod operator;
mod performer;
mod pipeline;
mod restricted;
mod support;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static COUNTED: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

/// Starts counting the calling thread's allocations into [`allocations`].
pub fn count_allocations_here(on: bool) {
    COUNT_HERE.with(|c| c.set(on));
}

/// Allocations made by counting threads so far.
pub fn allocations() -> u64 {
    COUNTED.load(Ordering::SeqCst)
}

fn note() {
    // try_with: the thread-local may be gone while a thread shuts down.
    if COUNT_HERE.try_with(|c| c.get()).unwrap_or(false) {
        COUNTED.fetch_add(1, Ordering::SeqCst);
    }
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;
