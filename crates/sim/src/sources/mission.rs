//! The mission sources: go-to-target (eq. 43-47) and formation (Fig. 7), from each vehicle's
//! [`Goal`] of the mission. [`MissionSource`] is both at once (each vehicle has exactly one
//! goal): the default stack's mission level.

use towfleet_task::{FormationTask, TargetTask, Task, TaskContext, TaskEval};

use crate::SimError;
use crate::mission::Goal;
use crate::source::{TaskOut, TaskSource, WorldView};

/// Go-to-target for every vehicle whose goal is a point (a leader's target or slot, a
/// vehicle's own target, a lone vehicle's start point), and the stop of an arrived leader:
/// J = I, v = Λ₂(P − η) saturated at the goal's speed (eq. 43-47). Built-in name `target`.
#[derive(Clone, Debug, Default)]
pub struct TargetSource {
    /// Gain Λ₂ (1/s; default: `mission.target_gain`).
    pub gain: Option<f64>,
}

impl TaskSource for TargetSource {
    fn name(&self) -> &str {
        "target"
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        let goal = world.goal(i);
        if !matches!(goal, Goal::Formation { .. }) {
            out.push(goal_task(goal, self.gain, &[], world, i, ctx));
        }
    }
}

/// A vehicle that turns at most at r_max approaches a point at most at κ·r_max·(its distance)
/// (κ = this, default 0.5, dimensionless): the go-to-target gain Λ₂ is capped at κ·r_max. At
/// distance D and speed u ≤ κ·r_max·D, circling the point would take a yaw rate u/D ≤ κ·r_max,
/// which the heading loop has to spare, so it turns onto the point instead of orbiting it (an
/// underactuated vehicle tracking Λ₂(P − η) with Λ₂ > r_max can settle on a circle round P).
/// Kinematic vehicles turn at once (r_max = ∞): no cap.
pub const APPROACH_TURN_FACTOR: f64 = 0.5;

/// The task of vehicle `i`'s goal: go-to-target for a point, a zero velocity reference (stop)
/// for an arrived leader, the formation velocity tᵢ = uᵢ + v(t) for a formation place.
#[inline(always)]
fn goal_task(
    goal: Goal,
    gain: Option<f64>,
    scales: &[Option<TurnScales>],
    world: &WorldView<'_>,
    i: usize,
    ctx: &TaskContext,
) -> TaskEval {
    match goal {
        Goal::Point { target, speed } => TargetTask {
            target,
            // An underactuated vehicle approaches no faster than it can turn onto the
            // target: Λ₂ ≤ κ·r_max (see APPROACH_TURN_FACTOR).
            gain: gain
                .unwrap_or(world.scenario.mission.target_gain)
                .min(APPROACH_TURN_FACTOR * world.turn_rate(i)),
            speed_max: speed,
        }
        .evaluate(ctx),
        // A zero velocity reference: the vehicle stops.
        Goal::Stop => FormationTask {
            velocity: nalgebra::Vector2::zeros(),
            speed_max: world.max_speeds[i],
        }
        .evaluate(ctx),
        // `FormationTask::evaluate`, built directly: J = I, ρ = tᵢ (Λσ̃ = 0). The feedback of
        // an underactuated vehicle is turn-limited (see `turn_limited_feedback`).
        Goal::Formation { feedforward } => {
            // The scales from `init`, or computed here for a source that was not initialised.
            let feedback = match scales
                .get(i)
                .copied()
                .unwrap_or_else(|| turn_scales(world, i))
            {
                Some(s) => turn_limited_feedback(world, i, &s),
                None => world.formation_feedback[i],
            };
            TaskEval {
                speed_limit: world.max_speeds[i],
                ..TaskEval::velocity(feedback + feedforward)
            }
        }
    }
}

/// Vehicle `i`'s formation feedback uᵢ scaled by its [`TurnScales`] `s` so that no mode of its
/// team's formation dynamics is faster than cap = κ·r_max (1/s), the go-to-target rule of
/// [`APPROACH_TURN_FACTOR`] for a formation. uᵢ = u_L + u_F splits into the links to its team
/// leader (who does not follow the feedback) and those to other followers; with the gain k and
/// the link counts W_L, W_F the followers' error dynamics have row i of Gershgorin bound
/// k·(s_L W_L + 2 s_F W_F), so s_L = min(1, cap/(2k W_L)) and s_F = min(1, cap/(4k W_F))
/// (s_F = min(1, cap/(2k W_F)) without leader links) keep every mode at or below `cap`. Scaling
/// the whole uᵢ by cap/(k·deg i) instead leaves the mode in which two linked followers move
/// against each other up to (W_L + 2W_F)/deg times faster: with the paper's doubled AUV1–AUV2
/// link, 5/3·cap, which sustained a 0.1 m limit cycle of the two AUVs at their slots.
#[inline]
fn turn_limited_feedback(
    world: &WorldView<'_>,
    i: usize,
    s: &TurnScales,
) -> nalgebra::Vector2<f64> {
    let total = world.formation_feedback[i];
    if !s.leader_links {
        return total * s.alone;
    }
    let (Some(graph), Some(potential)) = (world.graph, world.potential) else {
        return total;
    };
    let leader = world.mission.leader_of(i);
    let xi = world.positions[i];
    let mut to_leader = nalgebra::Vector2::zeros();
    for (link, j, sign) in graph.neighbors(towfleet_graph::NodeId(i)) {
        if Some(j.0) == leader {
            let xj = world.positions[j.0];
            // d_ik = +1 at the tail: z = xᵢ − xⱼ and uᵢ −= ψ; at the head uᵢ += ψ(xⱼ − xᵢ).
            to_leader += if sign > 0.0 {
                -towfleet_graph::Potential::psi(potential, link, &(xi - xj))
            } else {
                towfleet_graph::Potential::psi(potential, link, &(xj - xi))
            };
        }
    }
    to_leader * s.leader + (total - to_leader) * s.others
}

/// The scales of [`turn_limited_feedback`] for one vehicle: s_F alone (no leader links), s_L
/// and s_F with them. They depend only on the vehicle's turn rate, the formation gain and its
/// link counts, so the mission sources compute them once, in `init`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TurnScales {
    /// Whether the vehicle has links to its team leader (W_L > 0).
    leader_links: bool,
    /// min(1, cap/(2k W_F)): the scale of the whole uᵢ without leader links.
    alone: f64,
    /// s_L = min(1, cap/(2k W_L)).
    leader: f64,
    /// s_F = min(1, cap/(4k W_F)).
    others: f64,
}

/// Vehicle `i`'s [`TurnScales`] at cap = κ·r_max ([`APPROACH_TURN_FACTOR`]); `None` where its
/// feedback is not turn-limited (a kinematic vehicle, r_max = ∞, or no formation graph).
fn turn_scales(world: &WorldView<'_>, i: usize) -> Option<TurnScales> {
    let cap = APPROACH_TURN_FACTOR * world.turn_rate(i);
    if !cap.is_finite() {
        return None;
    }
    let (Some(_), Some(_), Some(f)) = (
        world.graph,
        world.potential,
        world.scenario.formation.as_ref(),
    ) else {
        return None;
    };
    let k = f.gain;
    let (w_l, w_f) = world.mission.link_counts(i);
    let (w_l, w_f) = (f64::from(w_l), f64::from(w_f));
    let scale = |bound: f64| if bound > cap { cap / bound } else { 1.0 };
    Some(TurnScales {
        leader_links: w_l != 0.0,
        alone: scale(2.0 * k * w_f),
        leader: scale(2.0 * k * w_l),
        others: scale(4.0 * k * w_f),
    })
}

/// Every vehicle's [`turn_scales`].
fn all_turn_scales(world: &WorldView<'_>) -> Vec<Option<TurnScales>> {
    (0..world.vehicle_count())
        .map(|i| turn_scales(world, i))
        .collect()
}

/// The mission of every vehicle: [`TargetSource`] and [`FormationSource`] in one (each vehicle
/// has one goal, so one of the two acts), one look-up of the goal per vehicle. Built-in name
/// `mission`, the default stack's mission level.
#[derive(Clone, Debug, Default)]
pub struct MissionSource {
    /// Gain Λ₂ of the go-to-target task (1/s; default: `mission.target_gain`).
    pub gain: Option<f64>,
    /// Every vehicle's turn-limited feedback scales, from `init` (empty before: computed per
    /// push then).
    scales: Vec<Option<TurnScales>>,
}

impl MissionSource {
    /// The mission source with go-to-target gain Λ₂ = `gain` (1/s; `None`:
    /// `mission.target_gain`).
    pub fn new(gain: Option<f64>) -> Self {
        Self {
            gain,
            scales: Vec::new(),
        }
    }
}

impl TaskSource for MissionSource {
    fn name(&self) -> &str {
        "mission"
    }

    fn init(&mut self, world: &WorldView<'_>) -> Result<(), SimError> {
        self.scales = all_turn_scales(world);
        Ok(())
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        out.push(self.task(world, i, ctx));
    }
}

impl MissionSource {
    /// The one task this source pushes for vehicle `i` (its `push` pushes exactly this).
    #[inline(always)]
    pub(crate) fn task(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext) -> TaskEval {
        goal_task(world.goal(i), self.gain, &self.scales, world, i, ctx)
    }
}

/// The formation velocity tᵢ = uᵢ + v(t) (eq. 21) as a task with J = I, for every vehicle
/// whose goal is to keep its place in a formation. Built-in name `formation`.
#[derive(Clone, Debug, Default)]
pub struct FormationSource;

impl TaskSource for FormationSource {
    fn name(&self) -> &str {
        "formation"
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        let goal = world.goal(i);
        if matches!(goal, Goal::Formation { .. }) {
            out.push(goal_task(goal, None, &[], world, i, ctx));
        }
    }
}
