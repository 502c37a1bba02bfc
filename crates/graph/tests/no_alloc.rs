//! Proves that the per-evaluation functions (`relative`, `feedback`, `formation_feedback`,
//! `potential_energy`) allocate nothing, with a counting global allocator.

#![allow(
    unsafe_code,
    reason = "a counting GlobalAlloc wrapper around System needs unsafe impl"
)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector2;
use towfleet_graph::{BoundedPotential, DistancePotential, Formation, Graph};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call unchanged to `System`, only counting allocations.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn evaluation_does_not_allocate() {
    let xf = Formation::grid(10, 10, 2.0);
    let g = Graph::nearest_k(&xf.positions, 4);
    let pot = BoundedPotential::new(
        DistancePotential::from_formation(&xf, &g, 1.0).expect("ok"),
        1.0,
    )
    .expect("ok");
    let x: Vec<Vector2<f64>> = xf.positions.iter().map(|p| p * 1.1).collect();
    let mut z = vec![Vector2::zeros(); g.link_count()];
    let mut u = vec![Vector2::zeros(); g.node_count()];

    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for _ in 0..10 {
        g.relative(&x, &mut z).expect("sizes");
        g.feedback(&z, &mut u).expect("sizes");
        g.formation_feedback(&pot, &x, &mut u).expect("sizes");
        let e = g.potential_energy(&pot, &x).expect("sizes");
        assert!(e > 0.0);
        // Errors are allocation-free too (no String in GraphError's size variants).
        assert!(g.relative(&x[1..], &mut z).is_err());
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "evaluation allocated");
}
