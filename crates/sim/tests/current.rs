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
