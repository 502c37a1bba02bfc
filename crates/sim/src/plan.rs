//! One vehicle's plan for one step: its task stack (nearby obstacles, nearby vehicles, its
//! mission task), composed into a desired velocity. Reads only shared, immutable state, so
//! vehicles can be planned on any number of threads with identical results.

use std::ops::Range;

use nalgebra::Vector2;
use towfleet_task::{
    BarrierParams, FormationTask, ObstacleTask, SeparationTask, TargetTask, Task, TaskContext,
    TaskEval, compose,
};

use crate::engine::Phase;
use crate::grid::Grid;
use crate::scenario::{Anchoring, Scenario};

/// Initial capacity of the per-vehicle task stack (tasks); it grows, once, if a vehicle ever
/// has more obstacles and neighbours nearby.
const STACK_CAPACITY: usize = 32;

/// Per-thread scratch of the planning pass, reused every step. Aligned to 128 bytes so that
/// two threads' planners never share a cache line (their `Vec` lengths change on every push;
/// sharing a line made two threads slower than one).
#[derive(Clone, Debug)]
#[repr(align(128))]
pub(crate) struct Planner {
    evals: Vec<TaskEval>,
    scratch: Vec<f64>,
    near: Vec<u32>,
}

impl Planner {
    pub(crate) fn new() -> Self {
        Self {
            evals: Vec::with_capacity(STACK_CAPACITY),
            scratch: Vec::with_capacity(STACK_CAPACITY),
            near: Vec::with_capacity(STACK_CAPACITY),
        }
    }
}

/// Smallest clearances seen while planning: to obstacles (distance − safety distance) and
/// between vehicles, over the pairs within reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Clearance {
    pub(crate) obstacle_margin: f64,
    pub(crate) separation: f64,
}

impl Default for Clearance {
    fn default() -> Self {
        Self {
            obstacle_margin: f64::INFINITY,
            separation: f64::INFINITY,
        }
    }
}

impl Clearance {
    pub(crate) fn merge(self, other: Clearance) -> Clearance {
        Clearance {
            obstacle_margin: self.obstacle_margin.min(other.obstacle_margin),
            separation: self.separation.min(other.separation),
        }
    }
}

/// Everything a plan reads.
pub(crate) struct Shared<'a> {
    pub(crate) scenario: &'a Scenario,
    pub(crate) headings: &'a [f64],
    pub(crate) max_speeds: &'a [f64],
    pub(crate) leader: Option<usize>,
    pub(crate) positions: &'a [Vector2<f64>],
    pub(crate) velocities: &'a [Vector2<f64>],
    pub(crate) feedback: &'a [Vector2<f64>],
    pub(crate) slots: &'a [Vector2<f64>],
    pub(crate) obstacle_grid: &'a Grid,
    pub(crate) obstacle_reach: f64,
    pub(crate) obstacle_centres: &'a [Vector2<f64>],
    pub(crate) neighbour_grid: &'a Grid,
    pub(crate) neighbour_reach: f64,
    pub(crate) neighbour_slack: f64,
    pub(crate) barrier: BarrierParams,
    pub(crate) phase: Phase,
    pub(crate) time: f64,
    pub(crate) v_mission: Vector2<f64>,
    pub(crate) has_graph: bool,
    pub(crate) arrived: bool,
}

/// Plans vehicles `first..first + out.len()` into `out`.
pub(crate) fn plan_range(
    sh: &Shared<'_>,
    first: usize,
    out: &mut [Vector2<f64>],
    pl: &mut Planner,
) -> Clearance {
    let mut c = Clearance::default();
    let range: Range<usize> = first..first + out.len();
    for (i, o) in range.zip(out.iter_mut()) {
        *o = plan_one(sh, i, pl, &mut c);
    }
    c
}

fn plan_one(sh: &Shared<'_>, i: usize, pl: &mut Planner, clear: &mut Clearance) -> Vector2<f64> {
    let sc = sh.scenario;
    let p = sh.positions[i];
    let ctx = TaskContext {
        time: sh.time,
        position: p,
        velocity: sh.velocities[i],
        heading: sh.headings[i],
    };
    pl.evals.clear();
    // Obstacles near i, in scenario order (their priority order).
    pl.near.clear();
    let reach = sh.obstacle_reach;
    let centres = sh.obstacle_centres;
    let reach2 = reach * reach;
    sh.obstacle_grid.for_each_near(&p, reach, |k| {
        if (centres[k] - p).norm_squared() <= reach2 {
            pl.near.push(k as u32);
        }
    });
    pl.near.sort_unstable();
    for &k in &pl.near {
        let o = &sc.obstacles[k as usize];
        clear.obstacle_margin = clear
            .obstacle_margin
            .min((p - o.centre).norm() - o.safety_distance);
        let params = BarrierParams {
            safety_distance: o.safety_distance,
            ..sh.barrier
        };
        pl.evals.push(
            ObstacleTask {
                centre: o.centre,
                params,
            }
            .evaluate(&ctx),
        );
    }
    // Neighbours near i, in index order.
    if sh.neighbour_reach > 0.0 {
        pl.near.clear();
        let reach = sh.neighbour_reach;
        let positions = sh.positions;
        let reach2 = reach * reach;
        // The grid holds positions up to NEIGHBOUR_REBUILD_EVERY steps old: widen the cell search
        // by how far a vehicle can have moved since, then filter on the current positions.
        sh.neighbour_grid
            .for_each_near(&p, reach + sh.neighbour_slack, |j| {
                if j != i && (positions[j] - p).norm_squared() <= reach2 {
                    pl.near.push(j as u32);
                }
            });
        pl.near.sort_unstable();
        let params = BarrierParams {
            safety_distance: sc.avoidance.separation,
            ..sh.barrier
        };
        for &j in &pl.near {
            let q = sh.positions[j as usize];
            clear.separation = clear.separation.min((q - p).norm());
            pl.evals.push(
                SeparationTask {
                    neighbour: q,
                    params,
                }
                .evaluate(&ctx),
            );
        }
    }
    pl.evals.push(mission_task(sh, i, &ctx));
    pl.scratch.resize(pl.evals.len(), 0.0);
    // `compose` fails only for a scratch buffer shorter than the stack, which the resize above
    // rules out; the zero velocity (stop) is the safe answer should that ever change.
    match compose(&pl.evals, &mut pl.scratch, &sc.avoidance.compose) {
        Ok(c) => c.velocity,
        Err(_) => Vector2::zeros(),
    }
}

/// The lowest-priority task of vehicle i: the leader's go-to-target (to its X^f slot while
/// forming, anchored), or a follower's formation velocity tᵢ = uᵢ + v(t).
fn mission_task(sh: &Shared<'_>, i: usize, ctx: &TaskContext) -> TaskEval {
    let sc = sh.scenario;
    let max_speed = sh.max_speeds[i];
    let anchored = sc
        .formation
        .as_ref()
        .is_some_and(|f| f.anchoring == Anchoring::Anchored);
    let to = |target: Vector2<f64>, speed: f64| {
        TargetTask {
            target,
            gain: sc.mission.target_gain,
            speed_max: speed,
        }
        .evaluate(ctx)
    };
    if sh.leader == Some(i) {
        if sh.arrived {
            // Mission over: the leader stops (a zero velocity reference) rather than trying to
            // hold a point, which an underactuated vehicle can only orbit (Brockett 1983).
            return FormationTask {
                velocity: Vector2::zeros(),
                speed_max: max_speed,
            }
            .evaluate(ctx);
        }
        let speed = sc.mission.speed.min(max_speed);
        match (sh.phase, sc.mission.target) {
            (Phase::Moving, Some(target)) => to(target, speed),
            _ if anchored || !sh.has_graph => to(sh.slots[i], speed),
            _ => FormationTask {
                velocity: sh.feedback[i],
                speed_max: max_speed,
            }
            .evaluate(ctx),
        }
    } else if sh.has_graph {
        FormationTask {
            velocity: sh.feedback[i] + sh.v_mission,
            speed_max: max_speed,
        }
        .evaluate(ctx)
    } else {
        // No formation: a follower holds its start point.
        to(sh.slots[i], max_speed)
    }
}
