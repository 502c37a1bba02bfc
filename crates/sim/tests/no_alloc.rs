//! A simulation step allocates nothing after warm-up, on the bench workloads (`case3`,
//! `medium`, `large`, `crowd`), proven with a counting global allocator. Warm-up lets the reusable
//! buffers (task stacks, grid cells, candidate lists, rayon's queues) reach their working
//! size; the counted window then covers nearly all of each run (a short window once hid a
//! candidate list outgrowing its headroom in a later, denser part of `large`).

use towfleet_sim::{Simulation, bench};
use towfleet_testkit::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Allocations during `steps` steps of workload `name` after `warm_up` steps.
fn allocations(
    name: &str,
    vehicles: Option<usize>,
    threads: Option<usize>,
    warm_up: u64,
    steps: u64,
) -> usize {
    let sc = bench::workload(name, vehicles).expect("workload builds");
    // Forced, not capped (`ThreadPlan`): the counts asked for hold on a one-core machine too.
    let mut sim = match threads {
        Some(t) => Simulation::with_exact_threads(&sc, t),
        None => Simulation::new(&sc),
    }
    .expect("workload is valid");
    sim.step_n(warm_up).expect("steps");
    let builds = sim.list_builds();
    let (stepped, allocations) = count_allocations(|| sim.step_n(steps));
    stepped.expect("steps");
    // The window covers rebuilds of the obstacle and neighbour candidate lists too.
    assert!(
        sim.list_builds() >= builds + 2,
        "{name}: only {} list builds in the window",
        sim.list_builds() - builds
    );
    allocations
}

// One test function: the counter is global, so the workloads must not run concurrently.
#[test]
fn steps_allocate_nothing_after_warm_up() {
    assert_eq!(allocations("case3", None, None, 20, 2900), 0, "case3");
    assert_eq!(allocations("medium", None, None, 20, 1500), 0, "medium");
    assert_eq!(
        allocations("large", None, Some(1), 10, 280),
        0,
        "large, one thread"
    );
    assert_eq!(
        allocations("large", None, Some(2), 10, 280),
        0,
        "large, two threads"
    );
    // Crowds: separation levels of many constraints solved together, blocked turns.
    assert_eq!(
        allocations("crowd", None, Some(2), 20, 560),
        0,
        "crowd, two threads"
    );
}
