//! Multi-core stepping is deterministic: the thread count changes no bit of the result.

use towfleet_sim::{Simulation, bench};

/// The thread count does not change a single bit of the result: each vehicle's plan reads only
/// the state at the start of the step.
#[test]
fn results_are_bit_identical_whatever_the_thread_count() {
    let run = |threads: usize| {
        let mut sc = bench::workload("large", Some(1_000)).expect("workload builds");
        sc.numerics.threads = threads;
        sc.numerics.duration = 40.0 * sc.numerics.dt;
        let mut sim = Simulation::new(&sc).expect("valid");
        sim.step_n(u64::MAX).expect("steps");
        assert_eq!(sim.threads(), threads);
        let states: Vec<u64> = sim
            .vehicles()
            .iter()
            .flat_map(|v| {
                v.state
                    .eta
                    .iter()
                    .chain(v.state.nu.iter())
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect();
        let mut summary = sim.finish(0.0).summary;
        summary.wall_time_s = 0.0;
        (states, summary)
    };
    let one = run(1);
    for threads in [2, 3] {
        assert!(run(threads) == one, "{threads} threads differ from one");
    }
}
