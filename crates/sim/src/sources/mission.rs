//! The mission sources: go-to-target (eq. 43-47) and formation (Fig. 7), from each vehicle's
//! [`Goal`] of the mission. [`MissionSource`] is both at once (each vehicle has exactly one
//! goal): the default stack's mission level.

use towfleet_task::{FormationTask, TargetTask, Task, TaskContext, TaskEval};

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
            push_goal(goal, self.gain, world, i, ctx, out);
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
fn push_goal(
    goal: Goal,
    gain: Option<f64>,
    world: &WorldView<'_>,
    i: usize,
    ctx: &TaskContext,
    out: &mut TaskOut<'_>,
) {
    match goal {
        Goal::Point { target, speed } => out.push(
            TargetTask {
                target,
                // An underactuated vehicle approaches no faster than it can turn onto the
                // target: Λ₂ ≤ κ·r_max (see APPROACH_TURN_FACTOR).
                gain: gain
                    .unwrap_or(world.scenario.mission.target_gain)
                    .min(APPROACH_TURN_FACTOR * world.turn_rate(i)),
                speed_max: speed,
            }
            .evaluate(ctx),
        ),
        // A zero velocity reference: the vehicle stops.
        Goal::Stop => out.push(
            FormationTask {
                velocity: nalgebra::Vector2::zeros(),
                speed_max: world.max_speeds[i],
            }
            .evaluate(ctx),
        ),
        // `FormationTask::evaluate`, built directly: J = I, ρ = tᵢ (Λσ̃ = 0). The feedback of
        // an underactuated vehicle is scaled so that its gain does not exceed κ·r_max, as the
        // go-to-target gain (APPROACH_TURN_FACTOR): it settles on its slot instead of orbiting.
        Goal::Formation { feedforward } => {
            // With its neighbours in place, uᵢ = −k·deg(i)·eᵢ: the vehicle's own gain.
            let gain = world.scenario.formation.as_ref().map_or(0.0, |f| f.gain)
                * world
                    .graph
                    .map_or(0, |g| g.degree(towfleet_graph::NodeId(i))) as f64;
            let cap = APPROACH_TURN_FACTOR * world.turn_rate(i);
            let feedback = if gain > cap {
                world.formation_feedback[i] * (cap / gain)
            } else {
                world.formation_feedback[i]
            };
            out.push(TaskEval {
                speed_limit: world.max_speeds[i],
                ..TaskEval::velocity(feedback + feedforward)
            })
        }
    }
}

/// The mission of every vehicle: [`TargetSource`] and [`FormationSource`] in one (each vehicle
/// has one goal, so one of the two acts), one look-up of the goal per vehicle. Built-in name
/// `mission`, the default stack's mission level.
#[derive(Clone, Debug, Default)]
pub struct MissionSource {
    /// Gain Λ₂ of the go-to-target task (1/s; default: `mission.target_gain`).
    pub gain: Option<f64>,
}

impl TaskSource for MissionSource {
    fn name(&self) -> &str {
        "mission"
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        push_goal(world.goal(i), self.gain, world, i, ctx, out);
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
            push_goal(goal, None, world, i, ctx, out);
        }
    }
}
