//! Multi-core stepping is deterministic: the thread count changes no bit of the result.

use towfleet_sim::{Simulation, ThreadCap, ThreadPlan, bench};

/// Runs `workload` with `vehicles` for `steps` steps on exactly 1, 2 and 3 threads and asserts
/// that the final states and summaries (but for the wall time) are the same bits.
fn assert_same_bits_on_1_2_3_threads(workload: &str, vehicles: usize, steps: f64) {
    let run = |threads: usize| {
        let mut sc = bench::workload(workload, Some(vehicles)).expect("workload builds");
        sc.numerics.duration = steps * sc.numerics.dt;
        let mut sim = Simulation::with_exact_threads(&sc, threads).expect("valid");
        sim.step_n(u64::MAX).expect("steps");
        assert_eq!(sim.threads(), threads);
        let states = state_bits(&sim);
        let mut summary = sim.finish(0.0).summary;
        summary.wall_time_s = 0.0;
        (states, summary)
    };
    let one = run(1);
    for threads in [2, 3] {
        assert!(
            run(threads) == one,
            "{workload}: {threads} threads differ from one"
        );
    }
}

/// The thread count does not change a single bit of the result: each vehicle's plan reads only
/// the state at the start of the step. 1,000 vehicles run on at most 2 threads under the cap
/// of one thread per 512 vehicles (`ThreadPlan`), and on 1 on a one-core machine; the thread
/// count is forced so that the test compares 1, 2 and 3 real threads on any machine.
#[test]
fn results_are_bit_identical_whatever_the_thread_count() {
    assert_same_bits_on_1_2_3_threads("large", 1_000, 40.0);
}

/// The same for marine vehicles, which the integrate stage steps in groups of four (one per
/// SIMD lane): 522 vehicles (at least `PARALLEL_MIN_VEHICLES`) make chunks of 522, 261 and 174
/// on 1, 2 and 3 threads, so the groups of four (and the part-filled last group of a chunk)
/// differ with the thread count, and the result must not.
#[test]
fn marine_results_are_bit_identical_whatever_the_thread_count() {
    assert_same_bits_on_1_2_3_threads("medium", 522, 60.0);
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

/// The bits of every vehicle's state.
fn state_bits(sim: &Simulation) -> Vec<u64> {
    bench::state_bits(sim.vehicles()).collect()
}

/// Steps switch between the pool and the calling thread by their estimated work, and the
/// switching changes no bit: with the threshold at the median of a run's estimates, some steps
/// run on two threads and some on one, and every step's state equals a one-thread run's.
#[test]
fn switching_between_the_pool_and_one_thread_changes_no_bit() {
    let mut sc = bench::workload("large", Some(1_000)).expect("workload builds");
    sc.numerics.duration = 60.0 * sc.numerics.dt;
    let mut probe = Simulation::with_exact_threads(&sc, 2).expect("valid");
    let mut work = Vec::new();
    while !probe.finished() {
        probe.step().expect("steps");
        work.push(probe.estimated_step_work());
    }
    // Kinematic vehicles: KINEMATIC_STEP_WORK each plus TASK_WORK per task, at least one task
    // each.
    let floor = 1_000.0 * (towfleet_sim::KINEMATIC_STEP_WORK + towfleet_sim::TASK_WORK);
    assert!(work.iter().all(|&w| w >= floor), "{work:?}");
    let mut sorted = work.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!(
        sorted[0] < median,
        "the work must vary for the test to switch"
    );
    let mut one = Simulation::with_exact_threads(&sc, 1).expect("valid");
    let mut two = Simulation::with_exact_threads(&sc, 2).expect("valid");
    two.set_parallel_min_work(median);
    while !one.finished() {
        one.step().expect("steps");
        two.step().expect("steps");
        assert!(state_bits(&one) == state_bits(&two), "step {}", one.steps());
    }
    let parallel = two.parallel_steps();
    assert!(
        parallel > 0 && parallel < two.steps(),
        "{parallel} of {}",
        two.steps()
    );
    assert_eq!(one.parallel_steps(), 0);
    let (mut a, mut b) = (one.finish(0.0).summary, two.finish(0.0).summary);
    (a.wall_time_s, b.wall_time_s) = (0.0, 0.0);
    assert!(a == b);
}

/// `Simulation::new` runs a light scene's steps on the calling thread even with a pool: 1,000
/// kinematic vehicles estimate about 1.5·10⁶ instructions a step, below `PARALLEL_MIN_WORK`;
/// forced threads run every step on the pool, and an infinite threshold none.
#[test]
fn light_steps_stay_on_the_calling_thread() {
    let mut sc = bench::workload("large", Some(1_000)).expect("workload builds");
    sc.numerics.duration = 10.0 * sc.numerics.dt;
    sc.numerics.threads = 2;
    let mut sim = Simulation::new(&sc).expect("valid");
    sim.step_n(u64::MAX).expect("steps");
    if sim.threads() > 1 {
        assert_eq!(sim.parallel_steps(), 0);
        let w = sim.estimated_step_work();
        assert!(w > 0.0 && w < towfleet_sim::PARALLEL_MIN_WORK, "{w}");
    }
    let mut forced = Simulation::with_exact_threads(&sc, 2).expect("valid");
    forced.step_n(u64::MAX).expect("steps");
    assert_eq!(forced.parallel_steps(), forced.steps());
    assert!(state_bits(&forced) == state_bits(&sim));
    let mut none = Simulation::with_exact_threads(&sc, 2).expect("valid");
    none.set_parallel_min_work(f64::INFINITY);
    none.step_n(u64::MAX).expect("steps");
    assert_eq!(none.parallel_steps(), 0);
    assert!(state_bits(&none) == state_bits(&sim));
}
