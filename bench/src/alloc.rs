//! Counting heap allocations per thread: the allocator a bench build installs.
//!
//! [`Counting`] forwards every call to the system allocator and counts, per thread, the
//! allocations (and reallocations) and their bytes. A binary installs it with
//! `#[global_allocator] static A: bench::alloc::Counting = bench::alloc::Counting;` (`rig` does);
//! [`installed`] tells whether it was, so a report never shows 0 for "not counted".

// The one `unsafe` of the rig's own code besides the wire bytes: a GlobalAlloc impl.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

/// The counting allocator.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counting;

fn count(bytes: usize) {
    // `try_with`: a thread being torn down has no counters left; its allocations go uncounted.
    let _ = COUNT.try_with(|n| n.set(n.get() + 1));
    let _ = BYTES.try_with(|n| n.set(n.get() + bytes as u64));
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counters are
// const-initialised thread locals without destructors, so touching them never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations of this thread so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Allocs {
    pub count: u64,
    pub bytes: u64,
}

impl core::ops::Sub for Allocs {
    type Output = Allocs;
    fn sub(self, o: Allocs) -> Allocs {
        Allocs {
            count: self.count - o.count,
            bytes: self.bytes - o.bytes,
        }
    }
}

impl core::ops::AddAssign for Allocs {
    fn add_assign(&mut self, o: Allocs) {
        self.count += o.count;
        self.bytes += o.bytes;
    }
}

/// This thread's count.
pub fn now() -> Allocs {
    Allocs {
        count: COUNT.with(Cell::get),
        bytes: BYTES.with(Cell::get),
    }
}

/// Whether [`Counting`] is this binary's global allocator.
pub fn installed() -> bool {
    let before = now();
    let b = std::hint::black_box(Box::new(7u64));
    drop(b);
    now().count > before.count
}
