//! A cell allocates when its plant, controller and judge are built, never per tick: a run of
//! 10 000 ticks makes exactly as many allocations as a run of 100, for every law.

// A counting wrapper around the system allocator, for this test only.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use scenario::{LawName, Scenario};
use sweep::cell::Judge;
use sweep::closed_loop;
use sweep::spec::{Converged, Diverged};

thread_local! {
    /// Allocations made by this thread (other test threads do not disturb the count).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

struct Counting;

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// const-initialised thread local without a destructor, so touching it never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        // SAFETY: the caller's contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// Allocations of one judged closed-loop run of `ticks` ticks of `law`, disturbed.
fn allocations(law: LawName, ticks: u64) -> usize {
    let mut s = Scenario::default();
    s.controller.law = law;
    s.duration = ticks as f64 * s.period;
    let converged = Converged {
        after: 0.0,
        rms_error: [1e-2, 1e-2],
    };
    let before = ALLOCATIONS.with(Cell::get);
    let mut judge = Judge::new(&s, &converged, &Diverged::default());
    let end = closed_loop::run(&s, &mut judge);
    let _ = judge.finish(end);
    assert_eq!(end.last_tick(), ticks, "{} ran to the end", law.as_str());
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn a_run_allocates_only_when_it_is_built() {
    for law in LawName::ALL {
        let short = allocations(law, 100);
        assert!(short > 0, "the count must see the set-up");
        assert_eq!(allocations(law, 10_000), short, "{}", law.as_str());
    }
}
