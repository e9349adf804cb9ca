//! Allocations counted over a stage's steady loop, in test builds (cargo
//! feature `count-allocs`; the test build of `vservo` installs
//! [`Counting`] as its global allocator). A stage shell marks each step it
//! completes and the loop's end; the allocations between its
//! [`WARM`]-th step and the end are its hot path's. Without the feature the
//! marks compile to nothing.

/// The steps a loop runs before its window opens: the first samples
/// connect ports and fill caches once.
pub const WARM: u64 = 10;

/// A stage loop's steady window: the steps it ran past [`WARM`], the
/// allocations they made and the iceoryx2 loans among their causes (one
/// heap allocation each, inside iceoryx2 0.10: [`vservo_ipc::loans`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Window {
    /// Steps completed after the window opened.
    pub steps: u64,
    /// Allocations and reallocations in those steps.
    pub allocs: u64,
    /// Samples loaned from iceoryx2 in those steps.
    pub loans: u64,
}

#[cfg(feature = "count-allocs")]
mod counting {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

    use super::{WARM, Window};

    static ALLOCS: AtomicU64 = AtomicU64::new(0);
    static FROM: AtomicU64 = AtomicU64::new(u64::MAX);
    static TO: AtomicU64 = AtomicU64::new(u64::MAX);
    static LOANS_FROM: AtomicU64 = AtomicU64::new(0);
    static LOANS_TO: AtomicU64 = AtomicU64::new(0);
    static STEPS: AtomicU64 = AtomicU64::new(0);

    /// The system allocator, counting each allocation and reallocation.
    pub struct Counting;

    // SAFETY: forwards every call to the system allocator unchanged; the
    // counter is a relaxed atomic and allocates nothing.
    #[allow(unsafe_code)]
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, l: Layout) -> *mut u8 {
            ALLOCS.fetch_add(1, Relaxed);
            // SAFETY: the caller's contract, passed on.
            unsafe { System.alloc(l) }
        }
        unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
            ALLOCS.fetch_add(1, Relaxed);
            // SAFETY: the caller's contract, passed on.
            unsafe { System.alloc_zeroed(l) }
        }
        unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
            // SAFETY: the caller's contract, passed on.
            unsafe { System.dealloc(p, l) }
        }
        unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
            ALLOCS.fetch_add(1, Relaxed);
            // SAFETY: the caller's contract, passed on.
            unsafe { System.realloc(p, l, n) }
        }
    }

    /// Allocations so far in this process.
    pub fn count() -> u64 {
        ALLOCS.load(Relaxed)
    }

    /// Step `n` (from 1) of the loop is done.
    pub fn stepped(n: u64) {
        if n == WARM {
            FROM.store(count(), Relaxed);
            LOANS_FROM.store(vservo_ipc::loans::count(), Relaxed);
        }
        STEPS.store(n, Relaxed);
    }

    /// The loop has ended.
    pub fn ended() {
        TO.store(count(), Relaxed);
        LOANS_TO.store(vservo_ipc::loans::count(), Relaxed);
    }

    /// The steady window, once the loop ran past [`WARM`] and ended.
    pub fn window() -> Option<Window> {
        let (from, to) = (FROM.load(Relaxed), TO.load(Relaxed));
        (from != u64::MAX && to != u64::MAX).then(|| Window {
            steps: STEPS.load(Relaxed) - WARM,
            allocs: to - from,
            loans: LOANS_TO.load(Relaxed) - LOANS_FROM.load(Relaxed),
        })
    }
}

#[cfg(feature = "count-allocs")]
pub use counting::{Counting, count, ended, stepped, window};

/// Step `n` (from 1) of the loop is done.
#[cfg(not(feature = "count-allocs"))]
#[inline(always)]
pub fn stepped(_n: u64) {}

/// The loop has ended.
#[cfg(not(feature = "count-allocs"))]
#[inline(always)]
pub fn ended() {}

/// The steady window: never, in a build that does not count.
#[cfg(not(feature = "count-allocs"))]
pub fn window() -> Option<Window> {
    None
}
