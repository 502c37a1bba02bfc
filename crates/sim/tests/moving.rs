//! Moving obstacles (issue 14): discs crossing, meeting head-on and patrolling a waypoint path
//! across a vehicle's way to its target, of random (seeded) geometry. The distance of the
//! vehicle to every obstacle's centre *where the obstacle is at that time*, measured here after
//! every step, stays at or above the safety distance (tolerance 5 mm) whenever the obstacle is
//! slower than the vehicle; the vehicle reaches its target or is reported stalled; the
//! summary's clearance is the one measured here. A stack whose barrier ignores the obstacle's
//! velocity (the fixed-obstacle task at the moving centre) is shown to cut in on the same
//! geometry, so the velocity term of the barrier's reference is what keeps the distance.

use nalgebra::{Vector2, Vector3};
use towfleet_dynamics::{
    GuidanceParams, KinematicParams, MarineParams, Preset, VehicleModel, VehicleState,
};
use towfleet_sim::config;
use towfleet_sim::sources::MissionSource;
use towfleet_sim::{
    Obstacle, ObstacleMotion, ObstaclePath, Role, Scenario, Simulation, SourceBox, StackSpec,
    TaskOut, TaskSource, VehicleSpec, WorldView,
};
use towfleet_task::{BarrierParams, ObstacleTask, Task, TaskContext};
use towfleet_testkit::Rng;

/// How far a vehicle may come inside a safety distance (m): the issue's tolerance of 5 mm.
const SAFETY_TOLERANCE_M: f64 = 5e-3;

struct Outcome {
    /// Smallest distance to any obstacle's centre now minus its safety distance and the
    /// vehicle's radius, over every step (m).
    margin: f64,
    reached: bool,
    stalled: bool,
    summary_margin: Option<f64>,
}

fn run(sc: &Scenario) -> Outcome {
    let mut sim = Simulation::new(sc).expect("valid scenario");
    let r = sc.vehicles[0].radius;
    let mut margin = f64::INFINITY;
    while !sim.finished() {
        sim.step().expect("step");
        let p = sim.vehicles()[0].position();
        for o in &sc.obstacles {
            let (c, _) = o.state_at(sim.time());
            margin = margin.min((p - c).norm() - o.safety_distance - r);
        }
    }
    let out = sim.finish(0.0);
    Outcome {
        margin,
        reached: out.summary.reached_target,
        stalled: !out.summary.stalled.is_empty(),
        summary_margin: out.summary.min_safety_margin_m,
    }
}

/// One vehicle from the origin to (L, 0) at `speed` (m/s), with `obstacles`.
fn scene(model: VehicleModel, length: f64, speed: f64, obstacles: Vec<Obstacle>) -> Scenario {
    let mut sc = Scenario::new(
        "moving",
        vec![VehicleSpec::new(
            "v",
            Role::Leader,
            model,
            VehicleState {
                eta: Vector3::zeros(),
                nu: Vector3::zeros(),
            },
        )],
    );
    sc.obstacles = obstacles;
    sc.mission.target = Some(Vector2::new(length, 0.0));
    sc.mission.speed = speed;
    sc.numerics.dt = 0.02;
    sc.numerics.duration = 3.0 * length / speed + 60.0;
    sc.numerics.record_every = usize::MAX;
    sc
}

/// A marine vehicle of `preset` with the default guidance, and its u_max (m/s).
fn marine(preset: Preset) -> (VehicleModel, f64) {
    let params = MarineParams::preset(preset);
    let u = params.limits.u_max;
    let model = VehicleModel::Marine {
        params,
        guidance: GuidanceParams::default(),
    };
    (model, u)
}

fn kinematic() -> VehicleModel {
    VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 })
}

/// An obstacle of radius ρ (m) that reaches the point (x, y) of the path at time `t` (s),
/// moving at `speed` (m/s) on a heading `angle` (rad) to the path's direction.
fn crossing(rho: f64, x: f64, y: f64, t: f64, speed: f64, angle: f64) -> Obstacle {
    let v = speed * Vector2::new(angle.cos(), angle.sin());
    Obstacle {
        motion: ObstacleMotion::Velocity(v),
        ..Obstacle::fixed(Vector2::new(x, y) - t * v, rho, rho + 0.5)
    }
}

/// A random crossing that meets the vehicle where it would be, from any side and direction
/// but straight behind, at up to `fraction` of the vehicle's speed `u` (m/s), and does not
/// start on the vehicle.
fn random_crossing(rng: &mut Rng, length: f64, u: f64, fraction: f64) -> Obstacle {
    loop {
        let o = try_crossing(rng, length, u, fraction);
        if o.centre.norm() > o.safety_distance + 2.0 {
            return o;
        }
    }
}

fn try_crossing(rng: &mut Rng, length: f64, u: f64, fraction: f64) -> Obstacle {
    let rho = rng.uniform(0.2, 3.0);
    let x = rng.uniform(0.35, 0.65) * length;
    let y = rng.uniform(-0.5, 0.5) * (rho + 0.5);
    let speed = rng.uniform(0.25, 1.0) * fraction * u;
    let side = if rng.uniform(0.0, 1.0) < 0.5 {
        1.0
    } else {
        -1.0
    };
    let angle = side * rng.uniform(30f64.to_radians(), 180f64.to_radians());
    crossing(rho, x, y, x / u + rng.uniform(-1.0, 1.0), speed, angle)
}

fn check(what: &str, o: &Outcome) {
    assert!(
        o.margin >= -SAFETY_TOLERANCE_M,
        "{what}: came {:.4} m inside the safety distance",
        -o.margin
    );
    assert!(
        o.reached || o.stalled,
        "{what}: neither reached the target nor reported a stall"
    );
    let s = o.summary_margin.expect("a margin with obstacles");
    assert!(
        s <= o.margin + 1e-12,
        "{what}: the summary's margin {s} is above the one measured after every step {}",
        o.margin
    );
}

#[test]
fn kinematic_vehicles_keep_the_safety_distance_from_crossing_and_oncoming_obstacles() {
    let mut rng = Rng(0x000c_0551_4e57);
    let mut reached = 0;
    for case in 0..24 {
        let length = rng.uniform(20.0, 40.0);
        let obstacles = vec![random_crossing(&mut rng, length, 1.0, 0.8)];
        let o = run(&scene(kinematic(), length, 1.0, obstacles.clone()));
        check(&format!("case {case} {obstacles:?}"), &o);
        reached += usize::from(o.reached);
    }
    // Slower obstacles than the vehicle leave the way free once they have passed.
    assert_eq!(reached, 24, "every vehicle arrives");
}

#[test]
fn two_obstacles_converging_on_a_vehicle_are_both_kept_off() {
    // One from each side, meeting the vehicle at the same point and time at 0.6 m/s.
    let obstacles = vec![
        crossing(1.0, 12.0, 0.0, 12.0, 0.6, 100f64.to_radians()),
        crossing(1.0, 12.0, 0.0, 12.0, 0.6, -100f64.to_radians()),
    ];
    let o = run(&scene(kinematic(), 25.0, 1.0, obstacles));
    check("converging pair", &o);
    assert!(o.reached);
}

#[test]
fn a_patrol_along_a_looping_path_is_avoided() {
    // A square patrol of side 6 m across the path, at 0.5 m/s, looping.
    let points = vec![
        Vector2::new(8.0, -3.0),
        Vector2::new(14.0, -3.0),
        Vector2::new(14.0, 3.0),
        Vector2::new(8.0, 3.0),
    ];
    let path = ObstaclePath::new(points, 0.5, true).expect("a valid path");
    let patrol = Obstacle {
        motion: ObstacleMotion::Path(path),
        ..Obstacle::fixed(Vector2::new(8.0, -3.0), 0.8, 1.3)
    };
    let o = run(&scene(kinematic(), 25.0, 1.0, vec![patrol]));
    check("patrol", &o);
    assert!(o.reached);
}

/// The obstacle barrier as if the obstacle stood still where it is now: no velocity term.
#[derive(Clone, Debug, Default)]
struct Frozen;

impl TaskSource for Frozen {
    fn name(&self) -> &str {
        "frozen obstacles"
    }

    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        let p = ctx.position;
        for (k, o) in world.obstacles().iter().enumerate() {
            let c = world.obstacle_centres[k];
            let d = o.safety_distance + world.radii[i];
            out.report_obstacle_margin((p - c).norm() - d);
            out.push(
                ObstacleTask {
                    centre: c,
                    params: BarrierParams {
                        safety_distance: d,
                        activation_band: 3.0,
                        gain: world.scenario.avoidance.barrier.gain,
                    },
                }
                .evaluate(ctx),
            );
        }
    }
}

#[test]
fn without_the_velocity_term_an_oncoming_obstacle_cuts_in() {
    // Head-on at 0.8 m/s against a vehicle at 1 m/s.
    let obstacles = vec![crossing(1.0, 12.0, 0.3, 12.0, 0.8, std::f64::consts::PI)];
    let mut sc = scene(kinematic(), 25.0, 1.0, obstacles);
    let with = run(&sc);
    check("head-on with the velocity term", &with);
    sc.stack = StackSpec::new()
        .level("safety", vec![SourceBox::new(Frozen)])
        .level("mission", vec![SourceBox::new(MissionSource::default())]);
    let without = run(&sc);
    assert!(
        without.margin < -0.05,
        "the frozen barrier should cut in by more than 5 cm, came within {:.4} m",
        without.margin
    );
}

#[test]
fn marine_vehicles_keep_the_safety_distance_from_slower_crossing_obstacles() {
    for preset in Preset::ALL {
        let (model, u) = marine(preset);
        let mut rng = Rng(0x0005_ea00 ^ preset as u64);
        for case in 0..6 {
            let length = rng.uniform(20.0, 40.0);
            // At most half the vehicle's speed: an underactuated vehicle turns away slowly.
            let o = random_crossing(&mut rng, length, u, 0.5);
            let out = run(&scene(model, length, u, vec![o.clone()]));
            check(&format!("{preset:?} case {case} {o:?}"), &out);
        }
    }
}

#[test]
fn the_crossing_vessel_scenario_keeps_every_vehicle_clear_and_reforms() {
    let path = format!(
        "{}/../../configs/world/crossing-vessel.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let sc = config::load_file(std::path::Path::new(&path)).expect("the config loads");
    assert!(sc.obstacles[0].is_moving());
    let mut sim = Simulation::new(&sc).expect("valid scenario");
    let mut margin = f64::INFINITY;
    while !sim.finished() {
        sim.step().expect("step");
        for (v, spec) in sim.vehicles().iter().zip(&sc.vehicles) {
            for o in &sc.obstacles {
                let (c, _) = o.state_at(sim.time());
                margin = margin.min((v.position() - c).norm() - o.safety_distance - spec.radius);
            }
        }
    }
    let out = sim.finish(0.0);
    let s = &out.summary;
    assert!(margin >= -SAFETY_TOLERANCE_M, "margin {margin}");
    // The barrier binds: the vessel passes within a band of the formation.
    assert!(
        margin < 0.5,
        "the vessel should come close, margin {margin}"
    );
    assert!(s.reached_target, "the leader arrives");
    assert!(
        !s.reformed_times_s.is_empty(),
        "the formation breaks for the vessel and forms again"
    );
    assert!(s.min_safety_margin_m.expect("obstacles") <= margin + 1e-12);
}

/// Every marine preset meeting an obstacle exactly head-on, on its path, at 0.3 and 0.5 of its
/// speed (the degenerate case of a tie-break): the vehicle stops before it, and to keep the
/// distance as the obstacle comes on it must turn about and make way; the reaction margin
/// allows for the obstacle closing in meanwhile (in the obstacle's frame, a flow of −v_o until
/// the vehicle holds its ground, `ReactionEnvelope::hold_time`). Regression: `paper_default`
/// came 0.43 m inside at 0.5, turning in place while the obstacle closed in.
#[test]
fn marine_vehicles_keep_the_safety_distance_from_an_obstacle_meeting_them_head_on() {
    for preset in Preset::ALL {
        let (model, u) = marine(preset);
        for fraction in [0.3, 0.5] {
            let length = 30.0;
            // Met at two thirds of the way, straight on the path.
            let o = crossing(1.0, 20.0, 0.0, 20.0 / u, fraction * u, std::f64::consts::PI);
            let out = run(&scene(model, length, u, vec![o]));
            check(&format!("{preset:?} at {fraction} of its speed"), &out);
        }
    }
}

/// The comm-range barrier follows a moving leader (its reference gains −r̂·v_leader, as a
/// moving obstacle's does): a diamond of four whose last follower is held back by an obstacle
/// keeps within its 6.5 m of the leader (regression: the barrier took the leader as standing
/// still, and the follower fell 7.25 m behind with no step reported infeasible).
#[test]
fn the_comm_range_holds_behind_a_leader_drawing_away() {
    let text = r#"name = "comm"
[simulation]
duration = 80.0
[mission]
target = [30.0, 0.0]
[formation]
positions = [[0.0, 0.0], [-3.0, 3.0], [-3.0, -3.0], [-6.0, 0.0]]
links = [["v0", "v1"], ["v0", "v2"], ["v1", "v2"], ["v1", "v3"], ["v2", "v3"]]
[avoidance]
separation = 0.3
[[stack]]
tasks = ["obstacles", "separation", { type = "comm-range", range = 6.5 }]
[[stack]]
tasks = ["mission"]
[[vehicles]]
name = "v0"
role = "leader"
model = "kinematic"
initial = [0.0, 0.0, 0.0]
[[vehicles]]
name = "v1"
model = "kinematic"
initial = [-3.0, 3.0, 0.0]
[[vehicles]]
name = "v2"
model = "kinematic"
initial = [-3.0, -3.0, 0.0]
[[vehicles]]
name = "v3"
model = "kinematic"
initial = [-6.0, 0.0, 0.0]
[[obstacles]]
centre = [12.0, 3.0]
radius = 0.8
safety_distance = 1.2
[[obstacles]]
centre = [16.0, -3.0]
radius = 0.8
safety_distance = 1.2
[[obstacles]]
centre = [9.0, 0.5]
radius = 0.8
safety_distance = 1.2
"#;
    let sc = config::load_str(text, "comm.toml").expect("valid");
    let s = towfleet_sim::run(&sc, &mut |_, _, _| {})
        .expect("runs")
        .summary;
    let range = s.max_comm_range_m.expect("followers");
    // One step of the leader's motion is the discretisation's part (the barrier sees its
    // velocity of the last step).
    assert!(range <= 6.5 + 1e-3, "a follower fell {range} m behind");
    assert_eq!(s.composition.infeasible_steps, 0);
    assert!(s.reached_target);
    assert!(s.min_safety_margin_m.expect("obstacles") >= 0.0);
}

/// An obstacle on a path that turns its corner within a step keeps its distance from a
/// vehicle standing in its way, at steps long enough for the corner to fall anywhere in them
/// (regression: the barrier took the velocity at the step's start, the corner turned the
/// obstacle 0.07 m into the vehicle's safety distance at dt = 0.5 s with no infeasible step;
/// the barrier now takes the mean velocity over a step with a corner).
#[test]
fn a_path_turning_its_corner_within_a_step_keeps_the_distance() {
    for dt in ["0.5", "0.25", "0.4", "0.3"] {
        let text = format!(
            r#"
name = "corner"
[simulation]
dt = {dt}
duration = 20
[[vehicles]]
name = "v"
model = "kinematic"
speed_max = 1.0
initial = [0.0, 0.0, 0.0]
[[obstacles]]
centre = [-6.0, 1.5]
radius = 1.0
safety_distance = 1.4
path = [[0.2, 1.5], [0.2, -10.0]]
speed = 0.8
"#
        );
        let sc = config::load_str(&text, "corner.toml").expect("the corner scene loads");
        // The corner, 6.2 m along the path at 0.8 m/s: 7.75 s, inside a step for every dt here
        // but 0.25.
        let o = run(&sc);
        assert!(
            o.margin >= -SAFETY_TOLERANCE_M,
            "dt {dt}: {} m inside",
            -o.margin
        );
    }
}

/// A disc six times faster than the vehicle runs it down from behind: no barrier can hold it
/// out, and the summary's body gap (`min_obstacle_gap_m`: centre distance − the disc's radius
/// − the vehicle's) is the one measured here after every step, negative; its safety margin is
/// below the gap by the disc's safety distance beyond its radius. The same from the barrier
/// sources in a scene too large for the exact all-pairs check (5,000 more discs far away:
/// more than `EXACT_METRIC_PAIRS` vehicle–obstacle pairs). Both name the contact
/// (`obstacle_contacts`: the vehicle, the disc, when and where it first touched, the deepest
/// overlap).
#[test]
fn a_disc_running_a_vehicle_down_is_reported_touching_its_body() {
    let run_down = |far: usize| {
        let rammer = Obstacle {
            motion: ObstacleMotion::Velocity(Vector2::new(3.0, 0.0)),
            ..Obstacle::fixed(Vector2::new(-6.0, 0.3), 1.0, 1.2)
        };
        let mut obstacles = vec![rammer];
        obstacles.extend((0..far).map(|k| {
            let (a, b) = ((k % 100) as f64, (k / 100) as f64);
            Obstacle::fixed(Vector2::new(1000.0 + 3.0 * a, 1000.0 + 3.0 * b), 0.5, 0.6)
        }));
        let model = VehicleModel::Kinematic(KinematicParams { speed_max: 0.5 });
        let mut sc = scene(model, 10.0, 0.3, obstacles);
        sc.vehicles[0].radius = 0.2;
        sc.numerics.duration = 8.0;
        let mut sim = Simulation::new(&sc).expect("valid scenario");
        let (mut gap, mut margin) = (f64::INFINITY, f64::INFINITY);
        let mut first = None;
        while !sim.finished() {
            sim.step().expect("step");
            let p = sim.vehicles()[0].position();
            let (c, _) = sc.obstacles[0].state_at(sim.time());
            let dist = (p - c).norm();
            let g = dist - 1.0 - 0.2;
            if g < 0.0 && first.is_none() {
                first = Some((sim.time(), p, g));
            }
            gap = gap.min(g);
            margin = margin.min(dist - 1.2 - 0.2);
        }
        let s = sim.finish(0.0).summary;
        (gap, margin, s, first.expect("the disc reaches the body"))
    };
    for far in [0, 5_000] {
        let (gap, margin, s, (t, p, g)) = run_down(far);
        // The contact, from the exact pass (the small scene) and from the disc barriers (the
        // large one) alike: the state after the step in which the body first met the disc.
        assert_eq!(
            s.obstacle_contacts.len(),
            1,
            "{far}: {:?}",
            s.obstacle_contacts
        );
        let c = &s.obstacle_contacts[0];
        assert_eq!((c.vehicle.as_str(), c.obstacle), ("v", 0));
        assert!((c.time_s - t).abs() < 1e-9, "{far}: {c:?} against t = {t}");
        assert!((c.position_m[0] - p.x).abs() < 1e-12, "{far}: {c:?}");
        assert!(g < 0.0, "{g}");
        // The deepest overlap since the first contact.
        assert!((c.gap_m - gap).abs() < 1e-9, "{far}: {c:?} against {gap}");
        assert!(
            gap < -0.5,
            "{far}: the disc ran the vehicle down (gap {gap} m)"
        );
        let reported = s.min_obstacle_gap_m.expect("a gap with obstacles");
        assert!(
            (reported - gap).abs() <= 1e-9,
            "{far}: the summary's body gap {reported} m against {gap} m measured"
        );
        let m = s.min_safety_margin_m.expect("a margin with obstacles");
        assert!(
            (m - margin).abs() <= 1e-9,
            "{far}: margin {m} against {margin}"
        );
        assert!(
            (reported - m - 0.2).abs() <= 1e-9,
            "{far}: the gap is the margin plus the 0.2 m of safety distance beyond the radius"
        );
    }
}
