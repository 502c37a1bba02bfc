//! Closed-loop behaviour of the task layer on a single-integrator vehicle (ṗ = v_d): the safety
//! distance holds, the activation does not chatter at the boundary, a head-on goal is passed by
//! the tie-break, and stacks with several active constraints (rank-deficient) stay smooth.

use nalgebra::Vector2;
use towfleet_task::{
    BarrierParams, ComposeOptions, Composition, ObstacleTask, SeparationTask, TargetTask, Task,
    TaskContext, TaskEval, compose,
};

/// Time step of the closed-loop checks (s).
const DT: f64 = 0.01;

struct Run {
    min_clearance: f64,
    toggles: usize,
    max_velocity_jump: f64,
    final_position: Vector2<f64>,
}

/// Integrates ṗ = v_d for `steps` steps through obstacles `obstacles` toward `target`,
/// with static neighbours `neighbours` kept at `BarrierParams::default()` distance.
fn simulate(
    start: Vector2<f64>,
    target: Vector2<f64>,
    obstacles: &[Vector2<f64>],
    neighbours: &[Vector2<f64>],
    steps: usize,
) -> Run {
    let params = BarrierParams::default();
    let mut p = start;
    let mut prev: Option<(Composition, Vector2<f64>)> = None;
    let mut run = Run {
        min_clearance: f64::INFINITY,
        toggles: 0,
        max_velocity_jump: 0.0,
        final_position: p,
    };
    let mut evals: Vec<TaskEval> = Vec::with_capacity(8);
    for _ in 0..steps {
        let ctx = TaskContext::at(p);
        evals.clear();
        for &c in obstacles {
            evals.push(ObstacleTask { centre: c, params }.evaluate(&ctx));
            run.min_clearance = run
                .min_clearance
                .min((p - c).norm() - params.safety_distance);
        }
        for &n in neighbours {
            evals.push(
                SeparationTask {
                    neighbour: n,
                    params,
                }
                .evaluate(&ctx),
            );
            run.min_clearance = run
                .min_clearance
                .min((p - n).norm() - params.safety_distance);
        }
        evals.push(TargetTask::new(target).evaluate(&ctx));
        let c = compose(&evals, &ComposeOptions::default());
        if let Some((pc, pv)) = prev {
            if (pc.constraints_active > 0) != (c.constraints_active > 0) {
                run.toggles += 1;
            }
            if std::env::var("DBG").is_ok() && (c.velocity - pv).norm() > 0.05 {
                eprintln!(
                    "p={p:?} v={:?} prev={:?} active={} tie={}",
                    c.velocity, pv, c.constraints_active, c.tie_break
                );
            }
            run.max_velocity_jump = run.max_velocity_jump.max((c.velocity - pv).norm());
        }
        p += c.velocity * DT;
        prev = Some((c, c.velocity));
    }
    run.final_position = p;
    run
}

#[test]
fn glancing_pass_holds_distance_without_chattering() {
    // Goal slightly off the line through the centre: the vehicle slides around the circle.
    let r = simulate(
        Vector2::new(0.0, 0.1),
        Vector2::new(6.0, 0.0),
        &[Vector2::new(3.0, 0.0)],
        &[],
        1200,
    );
    assert!(
        r.min_clearance > -1e-3,
        "safety distance violated by {}",
        -r.min_clearance
    );
    // On once when the band is entered, off once when the obstacle is passed.
    assert!(r.toggles <= 2, "constraint toggled {} times", r.toggles);
    // Smooth: the velocity changes by less than 0.1 m/s in any 0.01 s step.
    assert!(
        r.max_velocity_jump < 0.1,
        "velocity jumped by {}",
        r.max_velocity_jump
    );
    assert!((r.final_position - Vector2::new(6.0, 0.0)).norm() < 0.05);
}

#[test]
fn head_on_goal_is_passed_not_stalled() {
    // The paper's Case 3 geometry: goal straight behind the obstacle centre.
    let r = simulate(
        Vector2::new(3.0, 0.0),
        Vector2::new(15.0, 0.0),
        &[Vector2::new(6.0, 0.0)],
        &[],
        2000,
    );
    assert!(r.min_clearance > -1e-3, "violated by {}", -r.min_clearance);
    assert!(
        (r.final_position - Vector2::new(15.0, 0.0)).norm() < 0.05,
        "stalled at {}",
        r.final_position
    );
}

#[test]
fn two_constraints_at_once_stay_smooth() {
    // A gap narrower than two safety distances: obstacle and a static neighbour both active.
    // The vehicle cannot pass; it must stop smoothly outside both circles, not chatter.
    let r = simulate(
        Vector2::new(0.0, 0.0),
        Vector2::new(6.0, 0.0),
        &[Vector2::new(3.0, 0.45)],
        &[Vector2::new(3.0, -0.45)],
        1500,
    );
    assert!(r.min_clearance > -1e-3, "violated by {}", -r.min_clearance);
    assert!(
        r.max_velocity_jump < 0.1,
        "velocity jumped by {}",
        r.max_velocity_jump
    );
    assert!(
        r.final_position.x < 3.0,
        "passed through a gap narrower than 2d: {}",
        r.final_position
    );
}
