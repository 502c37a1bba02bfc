//! Proves that the per-evaluation functions (`relative`, `feedback`, `formation_feedback`,
//! `potential_energy`) allocate nothing, with a counting global allocator.
//!
//! The count is global, so this binary runs without libtest (`harness = false`): libtest's
//! main thread allocates after spawning a test, and under load those allocations landed in
//! the counted window.

use nalgebra::Vector2;
use towfleet_graph::{BoundedPotential, DistancePotential, Formation, Graph};
use towfleet_testkit::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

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

    let ((), allocations) = count_allocations(|| {
        for _ in 0..10 {
            g.relative(&x, &mut z).expect("sizes");
            g.feedback(&z, &mut u).expect("sizes");
            g.formation_feedback(&pot, &x, &mut u).expect("sizes");
            let e = g.potential_energy(&pot, &x).expect("sizes");
            assert!(e > 0.0);
            // Errors are allocation-free too (no String in GraphError's size variants).
            assert!(g.relative(&x[1..], &mut z).is_err());
        }
    });
    assert_eq!(allocations, 0, "evaluation allocated");
}

fn main() {
    evaluation_does_not_allocate();
    println!("no_alloc: evaluation_does_not_allocate: ok");
}
