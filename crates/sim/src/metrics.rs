//! Run metrics, computed during the run in O(N + ℓ + nearby) per step: clearances, formation
//! error and its phases, communication range, path lengths, target time and stalls.

use nalgebra::Vector2;
use towfleet_graph::{Graph, NodeId};

use crate::engine::EXACT_METRIC_PAIRS;
use crate::grid::Grid;
use crate::record::{Role, Summary};
use crate::scenario::Scenario;

/// A vehicle that moved farther than this (m, default 0.5) since its last progress is not
/// stalled, even if its goal error did not fall (a follower keeping pace with a moving slot).
pub const STALL_DISPLACEMENT: f64 = 0.5;

/// Tracks every metric of [`Summary`] as the run goes.
#[derive(Clone, Debug)]
pub(crate) struct Metrics {
    exact_obstacles: bool,
    exact_pairs: bool,
    min_margin: f64,
    min_separation: f64,
    formation_time: Option<f64>,
    formed: bool,
    reformed: Vec<f64>,
    max_error_after: Option<f64>,
    max_comm: Option<f64>,
    time_to_target: Option<f64>,
    leader_when_formed: Option<[f64; 2]>,
    path: Vec<f64>,
    prev: Vec<Vector2<f64>>,
    /// Per vehicle: (time, goal error) at the last progress.
    progress_ref: Vec<(f64, f64)>,
    /// Per vehicle: position at the last progress.
    progress_pos: Vec<Vector2<f64>>,
    stalled_at: Vec<Option<f64>>,
    was_moving: bool,
}

/// What a vehicle's goal error is measured against.
fn goal_error(
    i: usize,
    positions: &[Vector2<f64>],
    scenario: &Scenario,
    moving: bool,
    leader_slot_error: f64,
    graph: Option<&Graph>,
    link_error: &dyn Fn(usize, &Vector2<f64>) -> f64,
) -> f64 {
    let v = &scenario.vehicles[i];
    if v.role == Role::Leader {
        match scenario.mission.target {
            Some(t) if moving => (positions[i] - t).norm(),
            _ => leader_slot_error,
        }
    } else if let Some(g) = graph {
        g.neighbors(NodeId(i))
            .map(|(k, j, sign)| {
                let z = if sign > 0.0 {
                    positions[i] - positions[j.0]
                } else {
                    positions[j.0] - positions[i]
                };
                link_error(k.0, &z)
            })
            .fold(0.0, f64::max)
    } else {
        0.0
    }
}

impl Metrics {
    pub(crate) fn new(scenario: &Scenario, _graph: Option<&Graph>) -> Self {
        let n = scenario.vehicles.len();
        let m = scenario.obstacles.len();
        Self {
            exact_obstacles: n.saturating_mul(m) <= EXACT_METRIC_PAIRS,
            exact_pairs: n.saturating_mul(n.saturating_sub(1)) / 2 <= EXACT_METRIC_PAIRS,
            min_margin: f64::INFINITY,
            min_separation: f64::INFINITY,
            formation_time: None,
            formed: false,
            reformed: Vec::new(),
            max_error_after: None,
            max_comm: None,
            time_to_target: None,
            leader_when_formed: None,
            path: vec![0.0; n],
            prev: scenario
                .vehicles
                .iter()
                .map(|v| v.initial.eta.xy())
                .collect(),
            progress_ref: vec![(0.0, f64::INFINITY); n],
            progress_pos: scenario
                .vehicles
                .iter()
                .map(|v| v.initial.eta.xy())
                .collect(),
            stalled_at: vec![None; n],
            was_moving: false,
        }
    }

    pub(crate) fn time_to_target(&self) -> Option<f64> {
        self.time_to_target
    }

    /// True while the formation counts as formed (hysteresis of [`Metrics::observe`]).
    pub(crate) fn formed(&self) -> bool {
        self.formed
    }

    /// Updates every metric with the state at `time`; returns true when the formation counts
    /// as formed for the first time (the phase switch of Fig. 6).
    #[allow(
        clippy::too_many_arguments,
        reason = "one call site, the engine's state split by field"
    )]
    pub(crate) fn observe(
        &mut self,
        time: f64,
        positions: &[Vector2<f64>],
        scenario: &Scenario,
        obstacle_grid: &Grid,
        obstacle_reach: f64,
        neighbour_grid: &Grid,
        neighbour_reach: f64,
        formation_error: f64,
        leader_slot_error: f64,
        graph: Option<&Graph>,
        link_error: impl Fn(usize, &Vector2<f64>) -> f64,
    ) -> bool {
        let n = positions.len();
        // Clearance to obstacles.
        for p in positions {
            if self.exact_obstacles {
                for o in &scenario.obstacles {
                    self.min_margin = self
                        .min_margin
                        .min((p - o.centre).norm() - o.safety_distance);
                }
            } else {
                obstacle_grid.for_each_near(p, obstacle_reach, |k| {
                    let o = &scenario.obstacles[k];
                    self.min_margin = self
                        .min_margin
                        .min((p - o.centre).norm() - o.safety_distance);
                });
            }
        }
        // Vehicle separation.
        if self.exact_pairs {
            for i in 0..n {
                for j in i + 1..n {
                    self.min_separation = self
                        .min_separation
                        .min((positions[i] - positions[j]).norm());
                }
            }
        } else if neighbour_reach > 0.0 {
            for (i, p) in positions.iter().enumerate() {
                neighbour_grid.for_each_near(p, neighbour_reach, |j| {
                    if j > i {
                        self.min_separation = self.min_separation.min((positions[j] - p).norm());
                    }
                });
            }
        }
        // Formation phases (hysteresis: formed below the threshold, broken above twice it).
        let thr = scenario.mission.formed_threshold;
        let mut first = false;
        if graph.is_some() {
            if !self.formed && formation_error < thr && leader_slot_error < thr {
                self.formed = true;
                if self.formation_time.is_none() {
                    self.formation_time = Some(time);
                    first = true;
                    if let Some(l) = scenario.leader() {
                        self.leader_when_formed = Some([positions[l].x, positions[l].y]);
                    }
                } else {
                    self.reformed.push(time);
                }
            } else if self.formed && formation_error > 2.0 * thr {
                self.formed = false;
            }
            if self.formation_time.is_some() {
                self.max_error_after =
                    Some(self.max_error_after.unwrap_or(0.0).max(formation_error));
            }
        }
        let moving =
            self.formation_time.is_some() || !scenario.mission.form_first || graph.is_none();
        // Communication range and target.
        if let Some(l) = scenario.leader() {
            if self.formation_time.is_some() {
                let r = positions
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| i != l)
                    .map(|(_, p)| (p - positions[l]).norm())
                    .fold(0.0, f64::max);
                self.max_comm = Some(self.max_comm.unwrap_or(0.0).max(r));
            }
            if let Some(t) = scenario.mission.target
                && moving
                && self.time_to_target.is_none()
                && (positions[l] - t).norm() <= scenario.mission.target_tolerance
            {
                self.time_to_target = Some(time);
            }
        }
        // Path lengths and stalls. A phase switch changes the leader's goal: restart the clocks.
        if moving != self.was_moving {
            self.was_moving = moving;
            self.progress_ref.fill((time, f64::INFINITY));
        }
        let tol = scenario
            .mission
            .formed_threshold
            .max(scenario.mission.target_tolerance);
        let (stall_time, stall_progress) = (
            scenario.numerics.stall_time,
            scenario.numerics.stall_progress,
        );
        for i in 0..n {
            self.path[i] += (positions[i] - self.prev[i]).norm();
            self.prev[i] = positions[i];
            let e = goal_error(
                i,
                positions,
                scenario,
                moving,
                leader_slot_error,
                graph,
                &link_error,
            );
            let (t_ref, e_ref) = self.progress_ref[i];
            let moved = (positions[i] - self.progress_pos[i]).norm() > STALL_DISPLACEMENT;
            if e <= tol || e < e_ref - stall_progress || moved {
                self.progress_ref[i] = (time, e);
                self.progress_pos[i] = positions[i];
            } else if time - t_ref > stall_time
                && self.stalled_at[i].is_none()
                && self.time_to_target.is_none()
            {
                self.stalled_at[i] = Some(time);
            }
            if e <= tol {
                // Reaching the goal clears an earlier stall verdict only if it never recurs.
                self.progress_ref[i] = (time, e);
            }
        }
        first
    }

    /// The summary at the end of the run.
    pub(crate) fn summary(
        &self,
        scenario: &Scenario,
        steps: u64,
        time: f64,
        wall: f64,
        final_error: f64,
    ) -> Summary {
        let band = scenario.avoidance.barrier.activation_band.max(0.0);
        let min_margin = if scenario.obstacles.is_empty() {
            None
        } else if self.min_margin.is_finite() {
            Some(self.min_margin)
        } else {
            // Large scene, no vehicle ever within reach of an obstacle: the margin exceeds the band.
            Some(band)
        };
        let min_sep = if scenario.vehicles.len() < 2 || !self.min_separation.is_finite() {
            None
        } else {
            Some(self.min_separation)
        };
        Summary {
            scenario: scenario.name.clone(),
            method: scenario.avoidance.compose.method.name(),
            reached_target: self.time_to_target.is_some(),
            time_to_target_s: self.time_to_target,
            formation_time_s: self.formation_time,
            reformed_times_s: self.reformed.clone(),
            min_safety_margin_m: min_margin,
            min_vehicle_separation_m: min_sep,
            final_formation_error_m: final_error,
            max_formation_error_after_formed_m: self.max_error_after,
            max_comm_range_m: self.max_comm,
            stalled: scenario
                .vehicles
                .iter()
                .zip(&self.stalled_at)
                .filter(|(_, s)| s.is_some())
                .map(|(v, _)| v.name.clone())
                .collect(),
            path_length_m: self.path.clone(),
            leader_position_when_formed_m: self.leader_when_formed,
            steps,
            simulated_time_s: time,
            wall_time_s: wall,
        }
    }
}
