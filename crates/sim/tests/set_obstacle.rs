//! `Simulation::set_obstacle` between steps (issue 16, the stepping API of the Python
//! package): a disc obstacle moved into a vehicle's way, a few centimetres ahead of it, is
//! avoided from the next step on (the clearance to the obstacle where it is stays above −5 mm
//! after every step, the default skin keeping the obstacle lists otherwise unchanged for many
//! steps), and the summary's clearance is the one measured here against the moved disc; a
//! moving obstacle (at a velocity, or along a path, which is shifted) goes on from its new
//! centre; setting an obstacle where it is leaves the paper's Case 3 bit-identical to a run
//! without the set; bad indices, non-finite or negative values and a disc set over a vehicle
//! are refused with a typed error and change nothing.

use towfleet_dynamics::nalgebra::Vector2;
use towfleet_dynamics::{KinematicParams, VehicleModel, VehicleState};
use towfleet_sim::{
    Obstacle, ObstacleMotion, ObstaclePath, Role, Scenario, SimError, Simulation, VehicleSpec,
    config, scenarios,
};

/// How far a vehicle may come inside a safety distance (m): the tolerance of 5 mm.
const SAFETY_TOLERANCE_M: f64 = 5e-3;

/// A kinematic vehicle (1 m/s) from the origin to (20, 0); obstacle 0 far off its way at
/// (0, 50), radius 0.5 m, safety distance 0.6 m.
fn lone() -> Scenario {
    let model = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 });
    let mut a = VehicleSpec::new(
        "a",
        Role::Leader,
        model,
        VehicleState::at_rest(0.0, 0.0, 0.0),
    );
    a.target = Some(Vector2::new(20.0, 0.0));
    let mut sc = Scenario::new("set-obstacle", vec![a]);
    sc.obstacles = vec![Obstacle::fixed(Vector2::new(0.0, 50.0), 0.5, 0.6)];
    sc.numerics.duration = 40.0;
    sc
}

/// The clearance of vehicle 0 to obstacle 0 where it is now (m), as the metrics compute it.
fn clearance(sim: &Simulation) -> f64 {
    let o = &sim.scenario().obstacles[0];
    let p = sim.vehicles()[0].position();
    let c = sim.obstacle_centres()[0];
    (p - c).norm() - o.safety_distance - sim.scenario().vehicles[0].radius
}

#[test]
fn an_obstacle_set_in_the_way_is_avoided() -> Result<(), SimError> {
    let mut sim = Simulation::new(&lone())?;
    let mut measured = clearance(&sim);
    sim.step_n(200)?;
    measured = measured.min(clearance(&sim));
    let p = sim.vehicles()[0].position();
    // 5 cm ahead of the vehicle's body, slightly off its line so that it passes on one side.
    let centre = Vector2::new(p.x + 0.05 + 0.6, 0.02);
    sim.set_obstacle(0, centre, None)?;
    assert_eq!(sim.obstacle_centres()[0], centre);
    assert_eq!(sim.scenario().obstacles[0].centre, centre);
    let mut worst = f64::INFINITY;
    let mut lateral: f64 = 0.0;
    while !sim.finished() {
        sim.step()?;
        let c = clearance(&sim);
        worst = worst.min(c);
        lateral = lateral.max(sim.vehicles()[0].position().y.abs());
    }
    measured = measured.min(worst);
    assert!(
        worst >= -SAFETY_TOLERANCE_M,
        "the vehicle came {:.4} m inside the moved obstacle's safety distance",
        -worst
    );
    assert!(
        lateral > 0.5,
        "the vehicle did not go round (|y| ≤ {lateral})"
    );
    let out = sim.finish(0.0);
    assert!(out.summary.reached_target, "{:?}", out.summary.stalled);
    assert_eq!(out.summary.min_safety_margin_m, Some(measured));
    assert_eq!(out.scene.obstacles[0].centre, centre);
    Ok(())
}

#[test]
fn a_new_radius_keeps_the_margin_over_it() -> Result<(), SimError> {
    let mut sim = Simulation::new(&lone())?;
    sim.step_n(100)?;
    sim.set_obstacle(0, Vector2::new(10.0, 0.3), Some(1.5))?;
    let o = &sim.scenario().obstacles[0];
    assert_eq!((o.radius, o.safety_distance), (1.5, 1.5 + (0.6 - 0.5)));
    let mut worst = f64::INFINITY;
    while !sim.finished() {
        sim.step()?;
        worst = worst.min(clearance(&sim));
    }
    assert!(worst >= -SAFETY_TOLERANCE_M, "{worst}");
    assert!(
        worst < 0.5,
        "the vehicle never came near the disc ({worst})"
    );
    Ok(())
}

#[test]
fn a_moving_obstacle_goes_on_from_its_new_centre() -> Result<(), SimError> {
    let mut sc = lone();
    let v = Vector2::new(0.0, -0.2);
    sc.obstacles[0].motion = ObstacleMotion::Velocity(v);
    let mut sim = Simulation::new(&sc)?;
    sim.step_n(50)?;
    let centre = Vector2::new(30.0, 40.0);
    sim.set_obstacle(0, centre, None)?;
    assert!((sim.obstacle_centres()[0] - centre).norm() < 1e-12);
    sim.step_n(100)?;
    let expect = centre + 100.0 * sc.numerics.dt * v;
    assert!((sim.obstacle_centres()[0] - expect).norm() < 1e-9);
    Ok(())
}

#[test]
fn a_path_obstacle_is_shifted_with_its_path() -> Result<(), SimError> {
    let mut sc = lone();
    let points = vec![Vector2::new(0.0, 50.0), Vector2::new(10.0, 50.0)];
    let path = ObstaclePath::new(points, 0.5, false).map_err(|e| SimError::InvalidField {
        field: format!("{e:?}"),
        reason: "a valid path",
    })?;
    sc.obstacles[0].motion = ObstacleMotion::Path(path);
    let mut sim = Simulation::new(&sc)?;
    sim.step_n(100)?; // 1 s: the centre at (0.5, 50)
    let centre = Vector2::new(-5.0, 30.0);
    sim.set_obstacle(0, centre, None)?;
    assert!((sim.obstacle_centres()[0] - centre).norm() < 1e-12);
    sim.step_n(200)?; // 2 s more along +x at 0.5 m/s
    let expect = centre + Vector2::new(1.0, 0.0);
    assert!(
        (sim.obstacle_centres()[0] - expect).norm() < 1e-9,
        "{}",
        sim.obstacle_centres()[0]
    );
    let ObstacleMotion::Path(p) = &sim.scenario().obstacles[0].motion else {
        panic!("still a path");
    };
    assert_eq!(p.points()[1], Vector2::new(10.0 - 5.5, 30.0));
    Ok(())
}

#[test]
fn setting_an_obstacle_where_it_is_changes_nothing() -> Result<(), SimError> {
    let sc =
        config::load_str(scenarios::PAPER_CASE3, scenarios::PAPER_CASE3_ORIGIN).map_err(|e| {
            SimError::InvalidField {
                field: format!("{e}"),
                reason: "Case 3 does not load",
            }
        })?;
    let whole = towfleet_sim::run(&sc, &mut |_, _, _| {})?;
    let mut plain = Simulation::new(&sc)?;
    let mut set = Simulation::new(&sc)?;
    plain.step_n(300)?;
    set.step_n(300)?;
    for k in 0..sc.obstacles.len() {
        let (c, r) = (set.obstacle_centres()[k], sc.obstacles[k].radius);
        set.set_obstacle(k, c, if k == 0 { Some(r) } else { None })?;
    }
    while !plain.finished() {
        plain.step()?;
        set.step()?;
        assert_eq!(plain.vehicles()[0].state, set.vehicles()[0].state);
    }
    assert!(set.finished());
    let (a, b) = (plain.finish(0.0), set.finish(0.0));
    assert_eq!(a.recording.samples, b.recording.samples);
    assert_eq!(a.recording.samples, whole.recording.samples);
    assert_eq!(a.summary.min_safety_margin_m, b.summary.min_safety_margin_m);
    assert_eq!(a.summary.time_to_target_s, b.summary.time_to_target_s);
    assert_eq!(a.summary.time_to_target_s, whole.summary.time_to_target_s);
    Ok(())
}

#[test]
fn bad_values_are_refused_and_change_nothing() -> Result<(), SimError> {
    let mut sim = Simulation::new(&lone())?;
    sim.step_n(10)?;
    let before = sim.scenario().obstacles[0].clone();
    let here = Vector2::new(5.0, 5.0);
    let cases: [(usize, Vector2<f64>, Option<f64>); 7] = [
        (1, here, None),
        (0, Vector2::new(f64::NAN, 0.0), None),
        (0, Vector2::new(0.0, f64::INFINITY), None),
        (0, here, Some(-0.1)),
        (0, here, Some(f64::NAN)),
        (0, here, Some(f64::INFINITY)),
        (0, Vector2::new(2e6, 0.0), None),
    ];
    for (k, c, r) in cases {
        let e = sim.set_obstacle(k, c, r);
        assert!(
            matches!(
                e,
                Err(SimError::InvalidValue { .. } | SimError::OutOfRange { .. })
            ),
            "{k} {c:?} {r:?}: {e:?}"
        );
        assert!(e.is_err_and(|e| e.field().is_some_and(|f| f.starts_with("obstacles"))));
    }
    // Over the vehicle.
    let p = sim.vehicles()[0].position();
    let e = sim.set_obstacle(0, p + Vector2::new(0.3, 0.0), None);
    match e {
        Err(SimError::SetInsideObstacle {
            obstacle,
            ref vehicle,
            ..
        }) => assert_eq!((obstacle, vehicle.as_str()), (0, "a")),
        other => panic!("expected SetInsideObstacle, got {other:?}"),
    }
    assert_eq!(sim.scenario().obstacles[0], before);
    assert_eq!(sim.obstacle_centres()[0], before.centre);
    sim.step()?;
    Ok(())
}
