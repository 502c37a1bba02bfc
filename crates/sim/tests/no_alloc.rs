//! A simulation step allocates nothing after warm-up, on the bench workloads (`case3`,
//! `medium`, `large`, `crowd`, and `coast` with its polygons and 10,000-edge polyline), a scene
//! of moving obstacles, a tow, bodies touching a disc (the summary's contacts recorded), and
//! steps switching between the worker pool and the calling thread, proven with a counting
//! global allocator. Warm-up lets the reusable
//! buffers (task stacks, grid cells, candidate lists, rayon's queues) reach their working
//! size; the counted window then covers nearly all of each run (a short window once hid a
//! candidate list outgrowing its headroom in a later, denser part of `large`).
//!
//! The count is global (every thread), so the binary runs without libtest (`harness = false`
//! in Cargo.toml): libtest's main thread records, prints and waits for the test *after*
//! spawning it, and when it is descheduled under load those 4 allocations used to land in the
//! first window (`case3, left: 4`). Every simulation is also kept alive until the last window,
//! so no pool's worker threads exit (and free or hand back their thread-local state) while
//! another workload is counted. The process then runs only this file's code and the
//! simulations' own worker threads.

use nalgebra::Vector2;
use towfleet_sim::{Obstacle, ObstacleMotion, ObstaclePath, Scenario, Simulation, bench, config};
use towfleet_testkit::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Allocations during `steps` steps of workload `name` after `warm_up` steps, with the
/// simulation (returned so that its pool outlives the later windows).
fn allocations(
    name: &str,
    vehicles: Option<usize>,
    threads: Option<usize>,
    warm_up: u64,
    steps: u64,
) -> (usize, Simulation) {
    let sc = bench::workload(name, vehicles).expect("workload builds");
    allocations_of(name, &sc, threads, warm_up, steps)
}

/// The crossing-vessel scenario (a moving obstacle) with twelve more vessels patrolling
/// looping paths across the way and a fixed buoy on each side of it.
fn moving_scene() -> Scenario {
    let path = format!(
        "{}/../../configs/world/crossing-vessel.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut sc = config::load_file(std::path::Path::new(&path)).expect("the config loads");
    for k in 0..12 {
        let x = 6.0 + 2.0 * k as f64;
        let y = if k % 2 == 0 { -12.0 } else { 12.0 };
        let points = vec![
            Vector2::new(x, y),
            Vector2::new(x + 1.0, -y),
            Vector2::new(x + 2.0, y),
        ];
        let path = ObstaclePath::new(points, 0.3 + 0.02 * k as f64, true).expect("a path");
        sc.obstacles.push(Obstacle {
            motion: ObstacleMotion::Path(path),
            ..Obstacle::fixed(Vector2::new(x, y), 0.3, 0.6)
        });
    }
    for y in [-8.0, 8.0] {
        sc.obstacles
            .push(Obstacle::fixed(Vector2::new(20.0, y), 0.5, 1.0));
    }
    sc
}

/// Three kinematic vehicles abreast, slow (0.5 m/s), run down from behind by a disc at 3 m/s:
/// their bodies touch it (the summary's `obstacle_contacts`, recorded during the window).
fn run_down_scene() -> Scenario {
    let text = r#"
name = "run-down"
[simulation]
dt = 0.02
duration = 12.0
[mission]
target = [10.0, 0.0]
speed = 0.3
[[vehicles]]
name = "a"
role = "leader"
model = "kinematic"
radius = 0.2
speed_max = 0.5
initial = [0.0, 0.0, 0.0]
[[vehicles]]
name = "b"
model = "kinematic"
radius = 0.2
speed_max = 0.5
initial = [0.0, 1.5, 0.0]
target = [10.0, 1.5]
[[vehicles]]
name = "c"
model = "kinematic"
radius = 0.2
speed_max = 0.5
initial = [0.0, -1.5, 0.0]
target = [10.0, -1.5]
[[obstacles]]
centre = [-6.0, 0.3]
radius = 1.0
safety_distance = 1.2
velocity = [3.0, 0.0]
"#;
    config::load_str(text, "run-down").expect("the scene loads")
}

/// `configs/tow/ship-turn.toml`, recording every step.
fn tow_scene() -> Scenario {
    let path = format!(
        "{}/../../configs/tow/ship-turn.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut sc = config::load_file(std::path::Path::new(&path)).expect("the config loads");
    sc.numerics.record_every = 1;
    sc
}

fn allocations_of(
    name: &str,
    sc: &Scenario,
    threads: Option<usize>,
    warm_up: u64,
    steps: u64,
) -> (usize, Simulation) {
    // Forced, not capped (`ThreadPlan`): the counts asked for hold on a one-core machine too.
    let mut sim = match threads {
        Some(t) => Simulation::with_exact_threads(sc, t),
        None => Simulation::new(sc),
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
    (allocations, sim)
}

/// The windows one after the other (the counter is global: they must not overlap), every
/// simulation alive until the end.
fn main() {
    let mut alive = Vec::new();
    let mut check = |label: &str, (count, sim): (usize, Simulation)| {
        alive.push(sim);
        assert_eq!(count, 0, "{label}");
    };
    check("case3", allocations("case3", None, None, 20, 2900));
    check("medium", allocations("medium", None, None, 20, 1500));
    check(
        "large, one thread",
        allocations("large", None, Some(1), 10, 280),
    );
    check(
        "large, two threads",
        allocations("large", None, Some(2), 10, 280),
    );
    // Steps switching between the pool and the calling thread: in four stretches of 70, the
    // threshold at the work of the warm-up's last step (the pool once the work reaches it,
    // and then to the stretch's end, by the hysteresis), never the pool, every step on it,
    // never, so that the window switches both ways.
    let mut sc = bench::workload("large", Some(1_000)).expect("workload builds");
    sc.numerics.duration = 300.0 * sc.numerics.dt;
    let mut sim = Simulation::with_exact_threads(&sc, 2).expect("valid");
    sim.step_n(10).expect("steps");
    let work = sim.estimated_step_work();
    let before = sim.parallel_steps();
    let (stepped, count) = count_allocations(|| {
        for threshold in [work, f64::INFINITY, 0.0, f64::INFINITY] {
            sim.set_parallel_min_work(threshold);
            sim.step_n(70)?;
        }
        Ok::<(), towfleet_sim::SimError>(())
    });
    stepped.expect("steps");
    let parallel = sim.parallel_steps() - before;
    assert!(
        parallel > 0 && parallel < 280,
        "switching: {parallel} of 280 on the pool"
    );
    check("large, switching threads", (count, sim));
    // Crowds: separation levels of many constraints solved together, blocked turns.
    check(
        "crowd, two threads",
        allocations("crowd", None, Some(2), 20, 560),
    );
    // Polygons and a 10,000-edge polyline: shape barriers, their grid and lists.
    check("coast", allocations("coast", None, None, 20, 1900));
    // Moving obstacles: a grid of their centres rebuilt every step.
    check(
        "moving obstacles",
        allocations_of("moving obstacles", &moving_scene(), None, 20, 3000),
    );
    // The two-part tow: two lumped-mass cables stepped and recorded every step.
    check("tow", allocations_of("tow", &tow_scene(), None, 20, 3000));
    // Bodies touching a disc: the contacts recorded in the window (last: this simulation is
    // consumed for its summary).
    let (count, sim) = allocations_of("run down", &run_down_scene(), None, 20, 500);
    assert_eq!(count, 0, "run down");
    let contacts = sim.finish(0.0).summary.obstacle_contacts;
    assert!(
        contacts.iter().any(|c| c.time_s > 20.0 * 0.02),
        "contacts after the warm-up: {contacts:?}"
    );
    drop(alive);
    println!(
        "no_alloc: 6 workloads, one switching threads, a scene of moving obstacles, a tow and bodies touching a disc, 0 allocations after warm-up"
    );
}
