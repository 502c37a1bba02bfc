//! Run metrics, computed during the run in O(N + ℓ + nearby) per step: clearances, formation
//! error and its phases, communication range, path lengths, target time and stalls.

use nalgebra::Vector2;
use towfleet_graph::{Graph, NodeId};

use crate::engine::EXACT_METRIC_PAIRS;
use crate::record::Summary;
use crate::scenario::Scenario;

/// A vehicle that moved farther than this (m, default 0.5) since its last progress is not
/// stalled, even if its goal error did not fall (a follower keeping pace with a moving slot).
pub const STALL_DISPLACEMENT: f64 = 0.5;

/// One vehicle's running path length and stall clock.
#[derive(Clone, Copy, Debug)]
struct Track {
    path: f64,
    prev: Vector2<f64>,
    /// Time and goal error at the last progress.
    t_ref: f64,
    e_ref: f64,
    /// Position at the last progress.
    pos_ref: Vector2<f64>,
    stalled_at: Option<f64>,
}

/// What a track update reads.
struct TrackContext<'a> {
    time: f64,
    positions: &'a [Vector2<f64>],
    scenario: &'a Scenario,
    moving: bool,
    leader_slot_error: f64,
    graph: Option<&'a Graph>,
    link_errors: &'a [f64],
    tol: f64,
    arrived: bool,
    leader: Option<usize>,
}

impl Track {
    fn update(&mut self, i: usize, c: &TrackContext<'_>) {
        let p = c.positions[i];
        self.path += (p - self.prev).norm();
        self.prev = p;
        let e = goal_error(i, c);
        let n = &c.scenario.numerics;
        let moved = (p - self.pos_ref).norm_squared() > STALL_DISPLACEMENT * STALL_DISPLACEMENT;
        if e <= c.tol || e < self.e_ref - n.stall_progress || moved {
            self.t_ref = c.time;
            self.e_ref = e;
            self.pos_ref = p;
        } else if c.time - self.t_ref > n.stall_time && self.stalled_at.is_none() && !c.arrived {
            self.stalled_at = Some(c.time);
        }
    }
}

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
    /// Per-vehicle tracks, updated in parallel for large scenes.
    tracks: Vec<Track>,
    was_moving: bool,
    /// Index of the leader (cached: `Scenario::leader` scans the vehicles).
    leader: Option<usize>,
}

/// Vehicle i's goal error (m): the leader's distance to the target once moving (to its slot
/// while forming, anchored), a follower's largest incident link error.
fn goal_error(i: usize, c: &TrackContext<'_>) -> f64 {
    if c.leader == Some(i) {
        match c.scenario.mission.target {
            Some(t) if c.moving => (c.positions[i] - t).norm(),
            _ => c.leader_slot_error,
        }
    } else if let Some(g) = c.graph {
        g.neighbors(NodeId(i))
            .map(|(k, _, _)| c.link_errors.get(k.0).copied().unwrap_or(0.0))
            .fold(0.0, f64::max)
    } else {
        0.0
    }
}

impl Metrics {
    pub(crate) fn new(scenario: &Scenario) -> Self {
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
            tracks: scenario
                .vehicles
                .iter()
                .map(|v| Track {
                    path: 0.0,
                    prev: v.initial.eta.xy(),
                    t_ref: 0.0,
                    e_ref: f64::INFINITY,
                    pos_ref: v.initial.eta.xy(),
                    stalled_at: None,
                })
                .collect(),
            was_moving: false,
            leader: scenario.leader(),
        }
    }

    pub(crate) fn time_to_target(&self) -> Option<f64> {
        self.time_to_target
    }

    /// Folds in the clearances measured while planning (used where exact all-pairs checks
    /// would be too costly).
    pub(crate) fn clearance(&mut self, c: crate::plan::Clearance) {
        if !self.exact_obstacles {
            self.min_margin = self.min_margin.min(c.obstacle_margin);
        }
        if !self.exact_pairs {
            self.min_separation = self.min_separation.min(c.separation);
        }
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
        formation_error: f64,
        leader_slot_error: f64,
        graph: Option<&Graph>,
        link_errors: &[f64],
        pool: Option<&rayon::ThreadPool>,
    ) -> bool {
        let n = positions.len();
        // Clearances: exactly over all pairs in small scenes; large scenes take them from the
        // planning pass (pairs within the barriers' reach), see `clearance`.
        if self.exact_obstacles {
            for p in positions {
                for o in &scenario.obstacles {
                    self.min_margin = self
                        .min_margin
                        .min((p - o.centre).norm() - o.safety_distance);
                }
            }
        }
        if self.exact_pairs {
            for i in 0..n {
                for j in i + 1..n {
                    self.min_separation = self
                        .min_separation
                        .min((positions[i] - positions[j]).norm());
                }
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
                    if let Some(l) = self.leader {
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
        // Target (the communication range is measured in the track pass below).
        if let Some(l) = self.leader
            && let Some(t) = scenario.mission.target
            && moving
            && self.time_to_target.is_none()
            && (positions[l] - t).norm() <= scenario.mission.target_tolerance
        {
            self.time_to_target = Some(time);
        }
        // Path lengths and stalls. A phase switch changes the leader's goal: restart the clocks.
        if moving != self.was_moving {
            self.was_moving = moving;
            for t in &mut self.tracks {
                t.t_ref = time;
                t.e_ref = f64::INFINITY;
            }
        }
        let ctx = TrackContext {
            time,
            positions,
            scenario,
            moving,
            leader_slot_error,
            graph,
            link_errors,
            tol: scenario
                .mission
                .formed_threshold
                .max(scenario.mission.target_tolerance),
            arrived: self.time_to_target.is_some(),
            leader: self.leader,
        };
        // With the tracks, the largest squared leader–follower distance (the communication
        // range once formed, Assumption 2); a maximum, so the same whatever the chunks.
        let leader_at = self
            .leader
            .filter(|_| self.formation_time.is_some())
            .map(|l| (l, positions[l]));
        let update = |first: usize, tracks: &mut [Track]| {
            let mut r2 = 0.0f64;
            for (i, t) in (first..).zip(tracks.iter_mut()) {
                t.update(i, &ctx);
                if let Some((l, pl)) = leader_at
                    && i != l
                {
                    r2 = r2.max((positions[i] - pl).norm_squared());
                }
            }
            r2
        };
        let r2 = match pool {
            Some(pool) if positions.len() >= crate::engine::PARALLEL_MIN_VEHICLES => {
                use rayon::prelude::*;
                let chunk = positions
                    .len()
                    .div_ceil(pool.current_num_threads() * 8)
                    .max(1);
                pool.install(|| {
                    self.tracks
                        .par_chunks_mut(chunk)
                        .enumerate()
                        .map(|(c, tracks)| update(c * chunk, tracks))
                        .reduce(|| 0.0, f64::max)
                })
            }
            _ => update(0, &mut self.tracks),
        };
        if leader_at.is_some() {
            self.max_comm = Some(self.max_comm.unwrap_or(0.0).max(r2.sqrt()));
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
                .zip(&self.tracks)
                .filter(|(_, t)| t.stalled_at.is_some())
                .map(|(v, _)| v.name.clone())
                .collect(),
            path_length_m: self.tracks.iter().map(|t| t.path).collect(),
            leader_position_when_formed_m: self.leader_when_formed,
            steps,
            simulated_time_s: time,
            wall_time_s: wall,
        }
    }
}
