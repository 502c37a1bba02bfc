//! Test support shared by the towfleet crates' test suites (a dev-dependency only, never
//! published): a counting global allocator, so that a test can prove that a hot path
//! allocates nothing, [`Scratch`], a per-test temporary directory, and [`Rng`], a seeded
//! generator for random test geometries.
//!
//! ```no_run
//! use towfleet_testkit::{CountingAllocator, count_allocations};
//!
//! #[global_allocator]
//! static GLOBAL: CountingAllocator = CountingAllocator;
//!
//! let mut v = Vec::with_capacity(16);
//! let ((), allocations) = count_allocations(|| v.extend_from_slice(&[1, 2, 3]));
//! assert_eq!(allocations, 0);
//! ```
//!
//! The count is global: it includes allocations by every thread while the closure runs, so a
//! test binary should hold one counting test (or run its counting tests one at a time), and
//! run without libtest (`harness = false`, a `fn main`): libtest's main thread records, prints
//! and waits for a test after spawning it, and when it is descheduled under load those
//! allocations (4 of them) land in the counted window. Threads that exit during a window
//! (a dropped rayon pool's workers) can allocate too: keep their owner alive until the end.

#![allow(
    unsafe_code,
    reason = "a GlobalAlloc implementation is unsafe by definition; it only forwards to System"
)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The system allocator, counting allocations and reallocations while
/// [`count_allocations`] runs. Install it with `#[global_allocator]` in the test binary.
pub struct CountingAllocator;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static COUNTING: AtomicBool = AtomicBool::new(false);

// SAFETY: every call is forwarded unchanged to `System`; the only addition is a relaxed
// atomic increment, which neither allocates nor touches the memory handed out.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns its result with the number of allocations and reallocations made
/// (by any thread) while it ran.
///
/// # Panics
/// If [`CountingAllocator`] is not the global allocator (a forgotten `#[global_allocator]`
/// would otherwise make every count 0 and every no-allocation test pass).
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, usize) {
    /// Turns counting off however the closure ends (a panicking `f` must not leave it on).
    struct Off;
    impl Drop for Off {
        fn drop(&mut self) {
            COUNTING.store(false, Ordering::SeqCst);
        }
    }
    ALLOCATIONS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let off = Off;
    drop(std::hint::black_box(Box::new(0u64)));
    let probe = ALLOCATIONS.swap(0, Ordering::SeqCst);
    let result = f();
    drop(off);
    assert!(
        probe >= 1,
        "CountingAllocator is not the global allocator of this test binary"
    );
    (result, ALLOCATIONS.load(Ordering::SeqCst))
}

/// A fresh, empty directory for one test, removed when dropped:
/// `<temp>/towfleet-<suite>-<pid>-<name>` (the pid keeps concurrent test binaries apart).
///
/// # Panics
/// If the directory cannot be created (a test panics on failure by design).
pub struct Scratch(std::path::PathBuf);

impl Scratch {
    /// Creates (emptying it first) the scratch directory of test `name` in `suite`.
    #[allow(
        clippy::expect_used,
        reason = "a test helper panics on failure by design"
    )]
    pub fn new(suite: &str, name: &str) -> Scratch {
        let dir =
            std::env::temp_dir().join(format!("towfleet-{suite}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        Scratch(dir)
    }
}

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A small seeded generator (xorshift64* of Vigna 2016), so that a test's random geometries
/// are the same on every run and every machine, without an RNG crate.
#[derive(Clone, Debug)]
pub struct Rng(pub u64);

impl Rng {
    /// The next number, uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}
