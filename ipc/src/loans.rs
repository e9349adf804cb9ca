//! Shared-memory loans, counted in test builds (cargo feature
//! `count-loans`). iceoryx2 0.10 allocates one reference-counted state on
//! the heap for each sample it loans (`SampleMutUninit::new`, freed when
//! the sample is sent), so a stage's allocations are read against its
//! loans. Without the feature [`loaned`] compiles to nothing.

#[cfg(feature = "count-loans")]
static LOANS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// One sample was loaned from iceoryx2.
#[inline(always)]
pub(crate) fn loaned() {
    #[cfg(feature = "count-loans")]
    LOANS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
}

/// Samples loaned from iceoryx2 so far in this process (0 in a build that
/// does not count).
pub fn count() -> u64 {
    #[cfg(feature = "count-loans")]
    return LOANS.load(std::sync::atomic::Ordering::Relaxed);
    #[cfg(not(feature = "count-loans"))]
    0
}
