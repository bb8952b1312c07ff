//! Allocation counting for tests and benchmarks (feature `test-support`, never in a production
//! build): the system allocator, counting the allocations and reallocations of each thread, so
//! that a hot path which must not allocate can be called between two readings of
//! [`allocations`] (tests running in parallel threads do not disturb each other).
//!
//! The binary that counts declares it as its global allocator:
//!
//! ```ignore
//! #[global_allocator]
//! static A: mems_core::alloc_count::Counting = mems_core::alloc_count::Counting;
//! ```
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local!(static COUNT: Cell<u64> = const { Cell::new(0) });

/// The system allocator, counting allocations and reallocations of the calling thread.
#[derive(Debug)]
pub struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}

/// Allocations (and reallocations) of this thread so far (0 unless [`Counting`] is the global
/// allocator).
pub fn allocations() -> u64 {
    COUNT.with(|c| c.get())
}
