//! One vehicle's plan for one step: its task stack (nearby obstacles, nearby vehicles, its
//! mission task), composed into a desired velocity. Reads only shared, immutable state, so
//! vehicles can be planned on any number of threads with identical results.
//!
//! Obstacles and neighbours come from Verlet lists (as in molecular dynamics): when the
//! engine asks for it, each planner queries a grid once per vehicle of its range for
//! everything within reach + skin and keeps those candidates, sorted by index; every step
//! then only filters a vehicle's few candidates by the exact reach. The engine rebuilds the
//! neighbour lists (skin s) at the first step after the displacements since their last build
//! span a bounding box of diagonal s or more (so that no two vehicles can have moved s
//! relative to each other before then), and the obstacle lists (skin 2 s; obstacles do not
//! move) after a vehicle has moved 2 s. So at every planning pass a pair within reach is among
//! the candidates, and the stack is the same as a fresh grid query would give.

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
    /// Candidate obstacles of each vehicle of this planner's range.
    obstacles: NearLists,
    /// Candidate neighbours of each vehicle of this planner's range.
    neighbours: NearLists,
}

impl Planner {
    pub(crate) fn new() -> Self {
        Self {
            evals: Vec::with_capacity(STACK_CAPACITY),
            scratch: Vec::with_capacity(STACK_CAPACITY),
            near: Vec::with_capacity(STACK_CAPACITY),
            obstacles: NearLists::default(),
            neighbours: NearLists::default(),
        }
    }

    /// Rebuilds the obstacle candidate lists of vehicles `first..first + count`: the obstacles
    /// within obstacle reach + obstacle skin, in increasing index order.
    fn build_obstacle_lists(&mut self, sh: &Shared<'_>, first: usize, count: usize) {
        let reach = (sh.obstacle_reach + sh.obstacle_skin) * (1.0 + LIST_RADIUS_SLACK);
        let centres = sh.obstacle_centres;
        self.obstacles.clear();
        for i in first..first + count {
            let p = sh.positions[i];
            self.obstacles.push_list(&mut self.near, |near| {
                sh.obstacle_grid.for_each_near(&p, reach, |k| {
                    if (centres[k] - p).norm_squared() <= reach * reach {
                        near.push(k as u32);
                    }
                });
            });
        }
        self.obstacles.keep_headroom(count);
    }

    /// Rebuilds the neighbour candidate lists of vehicles `first..first + count`: the other
    /// vehicles within neighbour reach + s, in increasing index order.
    fn build_neighbour_lists(&mut self, sh: &Shared<'_>, first: usize, count: usize) {
        self.neighbours.clear();
        if sh.neighbour_reach > 0.0 {
            let reach = (sh.neighbour_reach + sh.neighbour_skin) * (1.0 + LIST_RADIUS_SLACK);
            let positions = sh.positions;
            for i in first..first + count {
                let p = positions[i];
                self.neighbours.push_list(&mut self.near, |near| {
                    sh.neighbour_grid.for_each_near(&p, reach, |j| {
                        if j != i && (positions[j] - p).norm_squared() <= reach * reach {
                            near.push(j as u32);
                        }
                    });
                });
            }
        }
        self.neighbours.keep_headroom(count);
    }
}

/// Index lists of many vehicles in one buffer (compressed rows): list r is
/// `items[start[r]..start[r + 1]]`.
#[derive(Clone, Debug, Default)]
struct NearLists {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl NearLists {
    fn clear(&mut self) {
        self.start.clear();
        self.items.clear();
        self.start.push(0);
    }

    /// Appends the next list: `fill` pushes its indices into `near` (cleared first), which
    /// are then sorted.
    fn push_list(&mut self, near: &mut Vec<u32>, fill: impl FnOnce(&mut Vec<u32>)) {
        near.clear();
        fill(near);
        near.sort_unstable();
        self.items.extend_from_slice(near);
        self.start.push(self.items.len() as u32);
    }

    /// Keeps room for twice the current entries, and at least [`LIST_HEADROOM_PER_VEHICLE`]
    /// per vehicle of the range (and [`LIST_HEADROOM_ITEMS`]): a rebuild allocates only when a
    /// scene's candidates exceed both (a formation closing in on itself or reaching a much
    /// denser obstacle field), as the task stacks and grid cells grow only past their
    /// high-water marks.
    fn keep_headroom(&mut self, vehicles: usize) {
        let want = (2 * self.items.len())
            .max(LIST_HEADROOM_PER_VEHICLE * vehicles)
            .max(LIST_HEADROOM_ITEMS);
        if self.items.capacity() < want {
            self.items.reserve(want - self.items.len());
        }
    }

    /// List r (empty when there is none).
    fn get(&self, r: usize) -> &[u32] {
        match (self.start.get(r), self.start.get(r + 1)) {
            (Some(&a), Some(&b)) => &self.items[a as usize..b as usize],
            _ => &[],
        }
    }
}

/// Relative widening of the candidate-list radius (default 1e-9, dimensionless): the coverage
/// argument (a pair within reach now was within reach + skin at the build, the pair having
/// moved less than the skin relative to each other) holds in exact arithmetic; the widening absorbs the rounding of the
/// distances compared. Extra candidates cost nothing: each step filters by the exact reach.
const LIST_RADIUS_SLACK: f64 = 1e-9;

/// Candidate-list room kept per vehicle (entries, default 8): a chunk's candidates vary from
/// build to build as vehicles pass obstacles and each other, by more than a factor of two
/// where a chunk starts with few.
const LIST_HEADROOM_PER_VEHICLE: usize = 8;

/// Initial capacity of a candidate-list buffer (entries, default 256).
const LIST_HEADROOM_ITEMS: usize = 256;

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
    /// Grid of the vehicles' positions at this step; read only when `rebuild_neighbours`.
    pub(crate) neighbour_grid: &'a Grid,
    pub(crate) neighbour_reach: f64,
    /// Verlet skin of the obstacle lists (m): they reach this far beyond the obstacle reach.
    pub(crate) obstacle_skin: f64,
    /// Verlet skin of the neighbour lists (m): they reach this far beyond the neighbour reach.
    pub(crate) neighbour_skin: f64,
    /// Rebuild the obstacle candidate lists at this step.
    pub(crate) rebuild_obstacles: bool,
    /// Rebuild the neighbour candidate lists at this step.
    pub(crate) rebuild_neighbours: bool,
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
    if sh.rebuild_obstacles {
        pl.build_obstacle_lists(sh, first, out.len());
    }
    if sh.rebuild_neighbours {
        pl.build_neighbour_lists(sh, first, out.len());
    }
    let mut c = Clearance::default();
    let range: Range<usize> = first..first + out.len();
    for (r, (i, o)) in range.zip(out.iter_mut()).enumerate() {
        *o = plan_one(sh, i, r, pl, &mut c);
    }
    c
}

/// Plans vehicle i, row r of the planner's lists.
fn plan_one(
    sh: &Shared<'_>,
    i: usize,
    r: usize,
    pl: &mut Planner,
    clear: &mut Clearance,
) -> Vector2<f64> {
    let sc = sh.scenario;
    let p = sh.positions[i];
    let ctx = TaskContext {
        time: sh.time,
        position: p,
        velocity: sh.velocities[i],
        heading: sh.headings[i],
    };
    pl.evals.clear();
    // Obstacles within reach of i, in scenario order (their priority order): the candidates
    // are sorted, so filtering keeps the order.
    let reach2 = sh.obstacle_reach * sh.obstacle_reach;
    for &k in pl.obstacles.get(r) {
        let o = &sc.obstacles[k as usize];
        if (o.centre - p).norm_squared() > reach2 {
            continue;
        }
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
        let reach2 = sh.neighbour_reach * sh.neighbour_reach;
        let params = BarrierParams {
            safety_distance: sc.avoidance.separation,
            ..sh.barrier
        };
        for &j in pl.neighbours.get(r) {
            let q = sh.positions[j as usize];
            if (q - p).norm_squared() > reach2 {
                continue;
            }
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
