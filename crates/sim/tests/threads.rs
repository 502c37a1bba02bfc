//! Multi-core stepping is deterministic: the thread count changes no bit of the result.

use towfleet_sim::{Simulation, ThreadCap, ThreadPlan, bench};

/// The thread count does not change a single bit of the result: each vehicle's plan reads only
/// the state at the start of the step.
#[test]
fn results_are_bit_identical_whatever_the_thread_count() {
    let run = |threads: usize| {
        let mut sc = bench::workload("large", Some(1_000)).expect("workload builds");
        sc.numerics.duration = 40.0 * sc.numerics.dt;
        // 1,000 vehicles run on at most 2 threads under the cap of one thread per 512
        // vehicles (`ThreadPlan`), and on 1 on a one-core machine; the thread count is forced
        // so that the test compares 1, 2 and 3 real threads on any machine.
        let mut sim = Simulation::with_exact_threads(&sc, threads).expect("valid");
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

/// The capped plan runs the same bits as any forced count, and `Simulation::new` follows it.
#[test]
fn the_thread_cap_follows_the_plan_and_changes_no_bit() {
    // One thread per 512 vehicles, rounded up; then the machine's parallelism.
    for (vehicles, used) in [(0, 1), (1, 1), (512, 1), (513, 2), (1024, 2), (1025, 3)] {
        let plan = ThreadPlan::for_counts(600, vehicles, 64);
        assert_eq!(plan.used, used, "{vehicles} vehicles");
        assert_eq!(plan.cap, Some(ThreadCap::Vehicles));
    }
    let plan = ThreadPlan::for_counts(600, 10_000, 2);
    assert_eq!((plan.used, plan.cap), (2, Some(ThreadCap::Parallelism)));
    assert_eq!(ThreadPlan::for_counts(2, 10_000, 2).cap, None);
    assert_eq!(ThreadPlan::for_counts(0, 10_000, 2).used, 2);
    let mut sc = bench::workload("large", Some(1_000)).expect("workload builds");
    sc.numerics.duration = 10.0 * sc.numerics.dt;
    sc.numerics.threads = 600;
    let plan = ThreadPlan::new(&sc);
    let parallelism = std::thread::available_parallelism().map_or(1, |p| p.get());
    assert_eq!(plan.requested, 600);
    assert_eq!(
        plan.used,
        parallelism.min(2),
        "1,000 vehicles: at most 2 threads"
    );
    assert!(plan.cap.is_some());
    let bits = |mut sim: Simulation| {
        sim.step_n(u64::MAX).expect("steps");
        let threads = sim.threads();
        let states: Vec<u64> = sim
            .vehicles()
            .iter()
            .flat_map(|v| v.state.eta.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            .collect();
        (threads, states)
    };
    let (threads, capped) = bits(Simulation::new(&sc).expect("valid"));
    assert_eq!(threads, plan.used);
    let (forced_threads, forced) = bits(Simulation::with_exact_threads(&sc, 3).expect("valid"));
    assert_eq!(forced_threads, 3);
    assert!(capped == forced);
    assert!(Simulation::with_exact_threads(&sc, 0).is_err());
    assert!(Simulation::with_exact_threads(&sc, towfleet_sim::MAX_EXACT_THREADS + 1).is_err());
}
