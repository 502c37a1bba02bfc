//! The Verlet candidate lists change no bit of the result: whatever the skin (0, which
//! rebuilds at every step; a skin so thin that the displacement trigger fires at every step;
//! the default; a wide one), every workload gives the same trajectory and summary. And the
//! default skin does save rebuilds.

use towfleet_sim::{Scenario, Simulation, bench};

/// Every state component's bits and the summary (wall time zeroed), after `steps` steps of
/// `sc` with skin `skin` (`None`: the default), and the list builds.
fn run(sc: &Scenario, skin: Option<f64>) -> (Vec<u64>, String, u64, u64) {
    let mut sim = Simulation::new(sc).expect("valid workload");
    if let Some(s) = skin {
        sim.set_skin(s);
    }
    sim.step_n(u64::MAX).expect("steps");
    let bits = towfleet_sim::bench::state_bits(sim.vehicles()).collect();
    let (builds, steps) = (sim.list_builds(), sim.steps());
    let mut summary = sim.finish(0.0).summary;
    summary.wall_time_s = 0.0;
    (bits, format!("{summary:?}"), builds, steps)
}

fn check(name: &str, vehicles: Option<usize>, steps: f64, separation: Option<f64>) {
    let mut sc = bench::workload(name, vehicles).expect("workload builds");
    sc.numerics.duration = steps * sc.numerics.dt;
    if let Some(s) = separation {
        sc.avoidance.separation = s;
        // Start off the formation shape (a fixed ±0.4 m pattern), so that pairs close in and
        // separate, crossing the barriers' reach between list builds.
        for (i, v) in sc.vehicles.iter_mut().enumerate() {
            let k = i as f64;
            v.initial.eta.x += 0.4 * (1.7 * k).sin();
            v.initial.eta.y += 0.4 * (2.3 * k).cos();
        }
    }
    check_scenario(name, &sc);
}

/// How many of the scenario's sources keep candidate lists: the obstacle barriers (if there
/// are obstacles) and the separation barriers (if they are on). `list_builds` sums their
/// rebuilds.
fn list_sources(sc: &Scenario) -> u64 {
    let obstacles = u64::from(!sc.obstacles.is_empty());
    let separation =
        u64::from(sc.avoidance.separation > 0.0 || sc.vehicles.iter().any(|v| v.radius > 0.0));
    obstacles + separation
}

/// Every skin gives the default skin's result, bit for bit.
fn check_scenario(name: &str, sc: &Scenario) {
    let sc = sc.clone();
    let k = list_sources(&sc);
    let default = run(&sc, None);
    let skin = Simulation::new(&sc).expect("valid").skin();
    assert!(skin > 0.0);
    for s in [0.0, 1e-4, 5.0 * skin] {
        let other = run(&sc, Some(s));
        assert!(
            other.0 == default.0 && other.1 == default.1,
            "{name}: skin {s} m changes the result (default {skin} m)"
        );
        if s == 0.0 {
            assert_eq!(
                other.2,
                k * other.3,
                "{name}: skin 0 rebuilds at every step"
            );
        } else if s < skin {
            // A thin skin rebuilds far more often than the default one (not at every step:
            // a vehicle keeping station at its target moves less than 0.1 mm per step).
            assert!(
                other.2 >= 3 * default.2,
                "{name}: a thin skin rebuilds {} times in {} steps, the default {}",
                other.2,
                other.3,
                default.2
            );
        }
    }
    // The default skin rebuilds at most every second step (measured: about every 5th).
    assert!(
        2 * default.2 <= k * default.3,
        "{name}: {} builds in {} steps",
        default.2,
        default.3
    );
}

/// Head-on approaches: the paper's Case 2 (one vehicle straight at an obstacle, every
/// composition method) and Case 3 (kinematic, the leader straight at obstacle 1), from their
/// configs. A vehicle closing in on an obstacle is where an obstacle list that is too short
/// would first show.
#[test]
fn paper_runs_are_independent_of_the_skin() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper/");
    for c in [
        "case2-nsb",
        "case2-weighted-sum",
        "case2-layered",
        "case3",
        "case3-dynamics",
    ] {
        let sc = towfleet_sim::config::load_file(std::path::Path::new(&format!("{dir}{c}.toml")))
            .expect("paper config loads");
        check_scenario(c, &sc);
    }
}

/// Two vehicles told to swap sides close in head-on at both their speed caps: each moves up to
/// the trigger distance before the neighbour lists are rebuilt, so the pair closes twice that,
/// the case the s/2 trigger exists for. Start gaps 8.00–8.45 m put the list builds at every
/// phase of the approach. The separation barrier binds (the run differs without it).
#[test]
fn head_on_pairs_are_independent_of_the_skin() {
    for k in 0..10 {
        let gap = 8.0 + 0.05 * f64::from(k);
        let mut sc = bench::workload("large", Some(2)).expect("workload builds");
        sc.obstacles.clear();
        sc.mission.target = None;
        sc.avoidance.separation = 1.0;
        sc.numerics.duration = 120.0 * sc.numerics.dt;
        sc.vehicles[0].initial.eta = nalgebra::Vector3::new(0.0, 0.0, 0.0);
        sc.vehicles[1].initial.eta = nalgebra::Vector3::new(gap, 0.05, 0.0);
        let f = sc.formation.as_mut().expect("the workload has a formation");
        f.graph = towfleet_graph::Graph::from_links(2, &[(0, 1)]).expect("one link");
        // Shape only: x₀ − x₁ = (8, 0) wanted, (−gap, −0.05) now: they must pass each other.
        f.positions = vec![
            nalgebra::Vector2::new(8.0, 0.0),
            nalgebra::Vector2::new(0.0, 0.0),
        ];
        f.gain = 1.0;
        check_scenario(&format!("head-on pair, gap {gap} m"), &sc);
        let mut free = sc.clone();
        free.avoidance.separation = 0.0;
        assert!(
            run(&free, None).0 != run(&sc, None).0,
            "separation never bound"
        );
    }
}

#[test]
fn large_result_is_independent_of_the_skin() {
    check("large", Some(1_000), 60.0, None);
}

/// A separation of 1.8 m puts every vehicle's lattice neighbours (2 m away in `cruise`, the
/// former `large`) within reach, so every stack carries separation barriers, some of them
/// binding. (`large` itself has its separations active: the test above.)
#[test]
fn dense_cruise_result_is_independent_of_the_skin() {
    check("cruise", Some(400), 200.0, Some(1.8));
}

/// A speed cap near f64::MAX makes the barriers' band and the default skin unbounded (+∞):
/// every obstacle and every vehicle is then a candidate of every vehicle, and the run still
/// equals the one that rebuilds exact lists at every step (an unbounded grid cell once meant an
/// empty grid, which silently dropped every separation barrier).
#[test]
fn an_unbounded_skin_keeps_every_pair() {
    let mut sc = bench::workload("cruise", Some(64)).expect("workload builds");
    sc.numerics.duration = 60.0 * sc.numerics.dt;
    sc.avoidance.separation = 1.8;
    for (i, v) in sc.vehicles.iter_mut().enumerate() {
        let k = i as f64;
        v.initial.eta.x += 0.4 * (1.7 * k).sin();
        v.initial.eta.y += 0.4 * (2.3 * k).cos();
        v.model = towfleet_dynamics::VehicleModel::Kinematic(towfleet_dynamics::KinematicParams {
            speed_max: 1e308,
        });
    }
    let sim = Simulation::new(&sc).expect("valid");
    assert!(sim.skin().is_infinite(), "skin {}", sim.skin());
    let default = run(&sc, None);
    let exact = run(&sc, Some(0.0));
    assert!(default.0 == exact.0 && default.1 == exact.1);
    assert_eq!(exact.2, list_sources(&sc) * exact.3);
    // And separation did bind: without it the run differs.
    let mut free = sc.clone();
    free.avoidance.separation = 0.0;
    assert!(run(&free, None).0 != exact.0, "separation never bound");
}

#[test]
fn medium_result_is_independent_of_the_skin() {
    check("medium", Some(36), 300.0, None);
}

#[test]
fn case3_result_is_independent_of_the_skin() {
    check("case3", None, 1500.0, None);
}
