//! Marine vehicles keep the safety distance (issue 12): head-on encounters and traps of random
//! geometry (seeded) for every preset. The smallest distance of the vehicle to every obstacle
//! centre, measured here from its state after every step, stays at or above the safety distance
//! (tolerance 5 mm); the vehicle reaches its target, or is reported stalled.

use nalgebra::{Vector2, Vector3};
use towfleet_dynamics::{GuidanceParams, MarineParams, Preset, VehicleModel, VehicleState};
use towfleet_sim::{Obstacle, Role, Scenario, Simulation, VehicleSpec};
use towfleet_testkit::Rng;

/// How far a vehicle may come inside a safety distance (m): the tolerance of 5 mm.
const SAFETY_TOLERANCE_M: f64 = 5e-3;

fn marine(p: Preset) -> VehicleModel {
    VehicleModel::Marine {
        params: MarineParams::preset(p),
        guidance: GuidanceParams::default(),
    }
}

struct Outcome {
    /// Smallest distance to any obstacle centre minus its safety distance, over every step (m).
    margin: f64,
    reached: bool,
    stalled: bool,
}

fn run(sc: &Scenario) -> Outcome {
    let mut sim = Simulation::new(sc).expect("valid scenario");
    let mut margin = f64::INFINITY;
    while !sim.finished() {
        sim.step().expect("step");
        let p = sim.vehicles()[0].position();
        for o in &sc.obstacles {
            margin = margin.min((p - o.centre).norm() - o.safety_distance);
        }
    }
    let out = sim.finish(0.0);
    Outcome {
        margin,
        reached: out.summary.reached_target,
        stalled: !out.summary.stalled.is_empty(),
    }
}

/// One vehicle of `preset` from the origin to (L, 0) at `speed`, with `obstacles`.
fn scene(preset: Preset, length: f64, speed: f64, obstacles: Vec<Obstacle>) -> Scenario {
    let mut sc = Scenario::new(
        "marine",
        vec![VehicleSpec::new(
            "v",
            Role::Leader,
            marine(preset),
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

#[test]
fn head_on_encounters_keep_the_safety_distance_for_every_preset() {
    for preset in Preset::ALL {
        let u_max = MarineParams::preset(preset).limits.u_max;
        let mut rng = Rng(0x00ba_11a5 ^ preset as u64);
        for case in 0..8 {
            // Obstacles from 0.2 m to 20 m, their centre near the straight path, speeds up to
            // u_max.
            let rho = rng.uniform(0.2f64.ln(), 20f64.ln()).exp();
            let d = rho + 0.5;
            let length = rng.uniform(20.0, 60.0).max(4.0 * d + 10.0);
            let offset = rng.uniform(-0.5, 0.5) * d;
            let speed = rng.uniform(0.3, 1.0) * u_max;
            let obstacle = Obstacle::fixed(Vector2::new(length / 2.0, offset), rho, d);
            let o = run(&scene(preset, length, speed, vec![obstacle]));
            let what = format!(
                "{preset:?} case {case}: obstacle radius {rho:.2} m, offset {offset:.2} m, \
                 speed {speed:.2} m/s"
            );
            assert!(
                o.margin >= -SAFETY_TOLERANCE_M,
                "{what}: {:.3} m inside",
                -o.margin
            );
            assert!(
                o.reached || o.stalled,
                "{what}: neither arrived nor stalled"
            );
        }
    }
}

#[test]
fn traps_keep_the_safety_distance_and_are_reported() {
    for preset in Preset::ALL {
        let u_max = MarineParams::preset(preset).limits.u_max;
        let mut rng = Rng(0x7a_ab5 ^ preset as u64);
        for case in 0..2 {
            // A cup of discs opening towards the vehicle, the target behind it.
            let cup = rng.uniform(3.0, 8.0);
            let rho = rng.uniform(0.3, 0.8);
            let d = rho + 0.3;
            let n = (std::f64::consts::PI * cup / (1.2 * d)) as usize + 1;
            let obstacles = (0..n)
                .map(|k| {
                    let a = -std::f64::consts::FRAC_PI_2
                        + std::f64::consts::PI * k as f64 / (n - 1) as f64;
                    Obstacle::fixed(Vector2::new(20.0 + cup * a.cos(), cup * a.sin()), rho, d)
                })
                .collect();
            let speed = rng.uniform(0.5, 1.0) * u_max;
            let mut sc = scene(preset, 30.0 + cup, speed, obstacles);
            sc.numerics.duration = 200.0;
            let o = run(&sc);
            let what = format!("{preset:?} trap {case}: cup {cup:.2} m, discs {rho:.2} m");
            assert!(
                o.margin >= -SAFETY_TOLERANCE_M,
                "{what}: {:.3} m inside",
                -o.margin
            );
            assert!(
                o.reached || o.stalled,
                "{what}: neither arrived nor stalled"
            );
        }
    }
}

/// Without the reaction margin, the lag of an underactuated vehicle carries it inside the
/// safety distance: the margin is what keeps it (and this test shows the case is real).
#[test]
fn without_the_reaction_margin_a_marine_vehicle_cuts_in() {
    let obstacle = Obstacle::fixed(Vector2::new(22.46, 1.95), 6.09, 6.59);
    let mut sc = scene(Preset::PaperDefault, 44.9, 0.96, vec![obstacle]);
    let with = run(&sc);
    sc.avoidance.reaction_margin = false;
    let without = run(&sc);
    assert!(with.margin >= -SAFETY_TOLERANCE_M, "{}", with.margin);
    assert!(without.margin < -0.05, "{}", without.margin);
}
