//! Vehicles in an ocean current. Kinematic agents: the simulation commands v_d − V_c through
//! the water, so the formation still forms, passes the obstacles and reaches the target
//! (regression: with the command taken as a water velocity, a 0.11 m/s current held every slot
//! error above the 0.05 m formed threshold and the mission never started). Marine vehicles:
//! their guidance estimates the current (its observer) and steers through the water.

use towfleet_sim::{config, run};

#[test]
fn kinematic_case3_in_a_constant_current() {
    let base = std::fs::read_to_string(format!(
        "{}/../../configs/paper/case3.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("case3 config");
    let text = format!("{base}\n[current]\nkind = \"constant\"\nvelocity = [0.1, 0.05]\n");
    let sc = config::load_str(&text, "case3 + current").expect("valid");
    let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
    assert!(s.formation_time_s.is_some(), "never formed");
    assert!(s.reached_target, "target not reached");
    assert!(s.min_safety_margin_m.expect("obstacles") >= 0.0);
    assert!(s.stalled.is_empty(), "stalled: {:?}", s.stalled);
}

/// The paper's Case 3 with dynamics (`paper_default` vehicles, u_max = 1 m/s) in a constant
/// current of 0.1, 0.2 and 0.3 m/s from 8 directions: the guidance's current observer lets the
/// triangle form at the default 0.05 m threshold, keep every safety distance and reach the
/// target (issue 12; docs/config.md states the largest current handled, 0.5·u_max).
#[test]
fn marine_case3_in_constant_currents_from_eight_directions() {
    let base = std::fs::read_to_string(format!(
        "{}/../../configs/paper/case3-dynamics.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("case3-dynamics config");
    for speed in [0.1, 0.2, 0.3] {
        for k in 0..8 {
            let a = std::f64::consts::FRAC_PI_4 * k as f64;
            let (x, y) = (speed * a.cos(), speed * a.sin());
            let text = format!("{base}\n[current]\nkind = \"constant\"\nvelocity = [{x}, {y}]\n");
            let sc = config::load_str(&text, "case3-dynamics + current").expect("valid");
            let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
            let at = format!("{speed} m/s towards {}°", 45 * k);
            assert!(s.formation_time_s.is_some(), "{at}: never formed");
            assert!(s.reached_target, "{at}: target not reached");
            let margin = s.min_safety_margin_m.expect("obstacles");
            assert!(
                margin >= 0.0,
                "{at}: safety distance violated by {}",
                -margin
            );
        }
    }
}

/// The same in a Gauss–Markov current about 0.2 m/s (σ = 0.1 m/s, T = 30 s, |V_c| ≤ 0.4 m/s).
#[test]
fn marine_case3_in_a_gauss_markov_current() {
    let base = std::fs::read_to_string(format!(
        "{}/../../configs/paper/case3-dynamics.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("case3-dynamics config");
    for seed in 1..=4 {
        let text = format!(
            "{base}\n[current]\nkind = \"gauss-markov\"\nvelocity = [0.2, 0.0]\nsigma = 0.1\n\
             time_constant = 30.0\nspeed_max = 0.4\nseed = {seed}\n"
        );
        let sc = config::load_str(&text, "case3-dynamics + gauss-markov").expect("valid");
        let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
        assert!(s.formation_time_s.is_some(), "seed {seed}: never formed");
        assert!(s.reached_target, "seed {seed}: target not reached");
        assert!(
            s.min_safety_margin_m.expect("obstacles") >= 0.0,
            "seed {seed}"
        );
    }
}

/// A current carries a marine vehicle while it brakes or turns away: the reaction margins
/// allow for the drift towards what the vehicle avoids (`WorldView::current_drift`). Case 3
/// with dynamics, both obstacles jittered (uniform ±0.25 m, seeded), in currents of 0.2 to
/// 0.5 m/s (0.5·u_max) within 45° of the course: every run keeps every safety distance (5 mm
/// tolerance) and reaches the target. Regression: run 240 of docs/sweeps.md's showcase (0.3 m/s
/// along the course, the gap between the obstacles narrowed) came 0.117 m inside a safety
/// distance with still-water margins; it is the first case here.
#[test]
fn marine_case3_in_currents_along_the_course_past_jittered_obstacles() {
    let base = std::fs::read_to_string(format!(
        "{}/../../configs/paper/case3-dynamics.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("case3-dynamics config");
    let mut rng = towfleet_testkit::Rng(0x2400_f00d);
    let mut cases = vec![(0.3, 0.0, [[0.0104, 0.2526], [-0.0058, -0.1391]])];
    for _ in 0..11 {
        let speed = rng.uniform(0.2, 0.5);
        let angle = rng.uniform(-45.0, 45.0);
        let mut jitter = [[0.0; 2]; 2];
        for j in jitter.iter_mut().flatten() {
            *j = rng.uniform(-0.25, 0.25);
        }
        cases.push((speed, angle, jitter));
    }
    for (speed, angle, jitter) in cases {
        let a = f64::to_radians(angle);
        let (x, y) = (speed * a.cos(), speed * a.sin());
        let text = format!("{base}\n[current]\nkind = \"constant\"\nvelocity = [{x}, {y}]\n");
        let mut sc = config::load_str(&text, "case3-dynamics + current").expect("valid");
        for (o, j) in sc.obstacles.iter_mut().zip(jitter) {
            o.centre.x += j[0];
            o.centre.y += j[1];
        }
        let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
        let at = format!("{speed:.2} m/s at {angle:.0}°, jitter {jitter:?}");
        let margin = s.min_safety_margin_m.expect("obstacles");
        assert!(
            margin >= -5e-3,
            "{at}: safety distance violated by {}",
            -margin
        );
        assert!(s.reached_target, "{at}: target not reached");
    }
}

/// A kinematic vehicle (1 m/s through the water) past two obstacles on its diagonal, in a
/// constant current of 0.5, 0.8 and 0.95 m/s from 8 directions: its composition keeps within
/// the ground velocities it can fly, |v − V_c| ≤ speed_max, so every safety distance holds.
/// (Regression: the speed bound about 0, or none for a vehicle alone, let the planner pick
/// ground velocities that needed more than 1 m/s through the water, which the vehicle's speed
/// cap then bent towards the obstacle: a 0.95 m/s current took 0.259 m of the safety
/// distance, with no step reported infeasible.)
#[test]
fn kinematic_vehicle_keeps_its_safety_distances_in_currents_up_to_its_speed() {
    for speed in [0.5, 0.8, 0.95] {
        for k in 0..8 {
            let a = std::f64::consts::FRAC_PI_4 * k as f64;
            let (x, y) = (speed * a.cos(), speed * a.sin());
            let text = format!(
                "name = \"diagonal\"\n[simulation]\ndt = 0.01\nduration = 80.0\n\
                 [current]\nkind = \"constant\"\nvelocity = [{x}, {y}]\n\
                 [[vehicles]]\nname = \"v\"\nmodel = \"kinematic\"\ninitial = [0.0, 5.0, 0.0]\n\
                 target = [20.0, -5.0]\n\
                 [[obstacles]]\ncentre = [8.0, 0.0]\nradius = 1.0\nsafety_distance = 1.5\n\
                 [[obstacles]]\ncentre = [12.0, -2.0]\nradius = 1.0\nsafety_distance = 1.5\n"
            );
            let sc = config::load_str(&text, "diagonal + current").expect("valid");
            let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
            let margin = s.min_safety_margin_m.expect("obstacles");
            assert!(
                margin >= 0.0,
                "{speed} m/s towards {}°: safety distance violated by {}",
                45 * k,
                -margin
            );
        }
    }
}

/// Twelve kinematic vehicles (radius 0.4 m, 0.1 m separation) crossing an antipodal ring of
/// 8 m radius in a constant current of 0.4 to 0.85 m/s: standing still needs less than their
/// 1 m/s through the water, so the separation barriers stay feasible inside each vehicle's
/// speed disc about the current, and every pair keeps its 0.9 m (regression: 0.795 m and
/// overlapping bodies at 0.7 m/s).
#[test]
fn kinematic_ring_keeps_its_separation_in_a_current() {
    let mut vehicles = String::new();
    for i in 0..12 {
        let a = std::f64::consts::TAU * i as f64 / 12.0;
        let (x, y) = (8.0 * a.cos(), 8.0 * a.sin());
        vehicles.push_str(&format!(
            "[[vehicles]]\nname = \"c{i:02}\"\nmodel = \"kinematic\"\nradius = 0.4\n\
             initial = [{x}, {y}, 0.0]\ntarget = [{}, {}]\n",
            -x, -y
        ));
    }
    for speed in [0.4, 0.6, 0.7, 0.85] {
        let text = format!(
            "name = \"ring\"\n[simulation]\ndt = 0.05\nduration = 200.0\n\
             [avoidance]\nseparation = 0.1\n\
             [current]\nkind = \"constant\"\nvelocity = [{speed}, 0.0]\n{vehicles}"
        );
        let sc = config::load_str(&text, "ring + current").expect("valid");
        let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
        let closest = s.min_vehicle_separation_m.expect("vehicles");
        assert!(
            closest >= 0.9 - 1e-6,
            "{speed} m/s: closest centres {closest} m, below 0.9 m"
        );
        assert_eq!(s.arrived, 12, "{speed} m/s: {} of 12 arrived", s.arrived);
    }
}

/// One marine vehicle of each preset past an obstacle on its course or 0.3–0.6 m beside it, in
/// a current of 0.3–0.5·u_max along the course: to hold its ground before the obstacle it has
/// to turn about into the current, and the reaction margin allows for the drift meanwhile
/// (`ReactionEnvelope::hold_time`). Regression: `towfish` came 0.51 m inside the safety
/// distance (within the obstacle's radius) in 0.5 m/s with the obstacle 0.3 m off its course,
/// its margin counting only the still-water reaction time (0.9 s, against a 3.9 s turn).
#[test]
fn marine_vehicles_keep_their_safety_distances_in_a_following_current() {
    use towfleet_dynamics::{MarineParams, Preset};
    for preset in Preset::ALL {
        let u = MarineParams::preset(preset).limits.u_max;
        let name = preset.name();
        for fraction in [0.3, 0.5] {
            for offset in [0.0, 0.3, 0.6] {
                let c = fraction * u;
                let text = format!(
                    "name = \"following\"\n[simulation]\ndt = 0.01\nduration = 150.0\n\
                     [current]\nkind = \"constant\"\nvelocity = [{c}, 0.0]\n\
                     [[vehicles]]\nname = \"v\"\nmodel = \"marine\"\npreset = \"{name}\"\n\
                     initial = [0.0, 0.0, 0.0]\ntarget = [30.0, 0.0]\n\
                     [[obstacles]]\ncentre = [15.0, {offset}]\nradius = 1.0\nsafety_distance = 1.5\n"
                );
                let sc = config::load_str(&text, "following current").expect("valid");
                let s = run(&sc, &mut |_, _, _| {}).expect("runs").summary;
                let margin = s.min_safety_margin_m.expect("obstacles");
                assert!(
                    margin >= 0.0,
                    "{name} in {c} m/s, obstacle {offset} m off: safety distance violated by {}",
                    -margin
                );
            }
        }
    }
}

/// In still water the current observer's estimate V̂_c stays near zero, for every preset sent
/// 10 m to a target from headings facing it, across and away from it (`stop_at_target = false`,
/// 200 s, so that the vehicle keeps station there). Regression: CyberShip II's estimate, with
/// the standard gains Γ = ω²·m/d ≈ 9 (its d/m ≈ 0.03 1/s), grew without bound on its straight
/// run at u_max (doubling in about 1.5 s from t ≈ 10 s) and sat at its cap u_max from
/// t ≈ 25 s on: a phantom current of 0.3 m/s that its guidance steered against. It now takes
/// the observer's weak-damping form (`towfleet_dynamics::OBSERVER_WEAK_DAMPING`).
#[test]
fn the_current_estimate_stays_near_zero_in_still_water() {
    /// The largest |V̂_c| allowed in still water (m/s).
    const PHANTOM_M_S: f64 = 0.01;
    let mut phantom = Vec::new();
    for preset in ["cybership2", "small_auv", "towfish", "paper_default"] {
        for heading in [0.0, 1.5, 3.0, -1.5] {
            let text = format!(
                "name = \"still\"\n[simulation]\ndt = 0.01\nduration = 200.0\nrecord_every = 1000000\n\
                 [mission]\ntarget = [10.0, 0.0]\nstop_at_target = false\n\
                 [[vehicles]]\nname = \"v\"\nrole = \"leader\"\nmodel = \"marine\"\n\
                 preset = \"{preset}\"\ninitial = [0.0, 0.0, {heading}]\n"
            );
            let sc = config::load_str(&text, "still.toml").expect("valid");
            let mut sim = towfleet_sim::Simulation::new(&sc).expect("builds");
            let mut worst: f64 = 0.0;
            while !sim.finished() {
                sim.step().expect("steps");
                // A NaN estimate is kept (`f64::max` would drop it).
                let n = sim.vehicles()[0].controller().current_estimate().norm();
                if n.is_nan() || n > worst {
                    worst = n;
                }
            }
            if worst.is_nan() || worst >= PHANTOM_M_S {
                phantom.push(format!("{preset} from heading {heading}: {worst:.4} m/s"));
            }
        }
    }
    assert!(phantom.is_empty(), "|V̂_c| in still water: {phantom:?}");
}
