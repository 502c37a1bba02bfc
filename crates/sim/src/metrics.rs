//! Run metrics, computed during the run in O(N + ℓ + nearby) per step: clearances, formation
//! error after forming, communication range, path lengths, arrivals and stalls, and the
//! composition diagnostics of every vehicle. Metrics only observe: the phases and goals they
//! report are decided by the mission ([`crate::mission`]).

use nalgebra::Vector2;
use serde::Serialize;
use towfleet_task::Composition;

use crate::mission::MissionState;
use crate::record::{
    ObstacleContact, ShapeCrossing, StallReport, Summary, TeamSummary, VehicleSummary,
};
use crate::scenario::Scenario;
use crate::shape_index::ShapeIndex;
use crate::source::{Clearance, Exec};

/// Room kept for each team's re-formation times (16), so that the first re-formations of a
/// run record without allocating inside a step.
const REFORMED_CAPACITY: usize = 16;

/// Scenes with at most this many vehicle–obstacle pairs (or vehicle pairs) compute clearance
/// metrics exactly over all pairs; larger scenes take them from what the barrier sources
/// measured (default 4096).
pub const EXACT_METRIC_PAIRS: usize = 4096;

/// How far (m, default 1e-9) a body may overlap a disc's physical radius before it is reported
/// as a contact (`Summary::obstacle_contacts`): the rounding of a distance held at the
/// boundary (a safety distance equal to the radius), not a collision.
pub const CONTACT_TOLERANCE_M: f64 = 1e-9;

/// A stalled vehicle that stayed within this distance (m, default 0.5) of where it last made
/// progress, along a path shorter than twice it, is reported `"stopped"`; one that moved more
/// is `"trapped"` or `"circling"` (see [`crate::StallReport::kind`]).
pub const STALL_DISPLACEMENT: f64 = 0.5;

/// One vehicle's composition diagnostics over a run: how often its stack was degenerate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CompositionStats {
    /// Steps at which some active task lost rank against the tasks above it.
    pub rank_loss_steps: u64,
    /// Smallest singular value kept in a projected Jacobian over the run (∞, `null` in JSON,
    /// when none).
    pub min_sigma: f64,
    /// Steps at which the tie-break added a tangential part.
    pub tie_break_steps: u64,
    /// Steps at which a level's constraints could not all hold (relaxed).
    pub infeasible_steps: u64,
    /// Largest relaxation of a level's constraints (m/s).
    pub max_relaxation: f64,
    /// Tasks skipped for non-finite input (composition errors), summed over steps.
    pub non_finite_tasks: u64,
    /// Steps with at least one active set-based task.
    pub constrained_steps: u64,
}

impl Default for CompositionStats {
    fn default() -> Self {
        Self {
            rank_loss_steps: 0,
            min_sigma: f64::INFINITY,
            tie_break_steps: 0,
            infeasible_steps: 0,
            max_relaxation: 0.0,
            non_finite_tasks: 0,
            constrained_steps: 0,
        }
    }
}

impl CompositionStats {
    /// Folds in one step's composition.
    #[inline]
    pub fn record(&mut self, c: &Composition) {
        // `<`, not `f64::min`: the same minimum (a NaN is skipped either way; σ is never −0)
        // without min's NaN handling.
        if c.sigma_min < self.min_sigma {
            self.min_sigma = c.sigma_min;
        }
        // The common step (nothing degenerate, no constraint kept) stops here.
        if c.rank_loss
            | c.tie_break
            | c.infeasible
            | (c.non_finite > 0)
            | (c.constraints_active > 0)
        {
            self.rank_loss_steps += u64::from(c.rank_loss);
            self.tie_break_steps += u64::from(c.tie_break);
            self.infeasible_steps += u64::from(c.infeasible);
            self.max_relaxation = self.max_relaxation.max(c.relaxation);
            self.non_finite_tasks += c.non_finite as u64;
            self.constrained_steps += u64::from(c.constraints_active > 0);
        }
    }

    /// Both vehicles' (or both runs') diagnostics together.
    pub fn merge(self, o: CompositionStats) -> CompositionStats {
        CompositionStats {
            rank_loss_steps: self.rank_loss_steps + o.rank_loss_steps,
            min_sigma: self.min_sigma.min(o.min_sigma),
            tie_break_steps: self.tie_break_steps + o.tie_break_steps,
            infeasible_steps: self.infeasible_steps + o.infeasible_steps,
            max_relaxation: self.max_relaxation.max(o.max_relaxation),
            non_finite_tasks: self.non_finite_tasks + o.non_finite_tasks,
            constrained_steps: self.constrained_steps + o.constrained_steps,
        }
    }
}

/// One vehicle's running path length and stall clock.
#[derive(Clone, Copy, Debug)]
struct Track {
    path: f64,
    prev: Vector2<f64>,
    /// Time and goal error at the last progress.
    t_ref: f64,
    e_ref: f64,
    /// Position, path length and constrained steps at the last progress.
    pos_ref: Vector2<f64>,
    path_ref: f64,
    constrained_ref: u64,
    /// The last stall: when and where it was detected, when progress resumed, and its kind.
    stalled: Option<Stall>,
}

/// A stall seen by a [`Track`].
#[derive(Clone, Copy, Debug)]
struct Stall {
    time: f64,
    position: Vector2<f64>,
    recovered: Option<f64>,
    kind: &'static str,
}

/// What a track update reads.
struct TrackContext<'a> {
    time: f64,
    positions: &'a [Vector2<f64>],
    mission: &'a MissionState,
    /// Each vehicle's largest incident link error (m).
    link_error: &'a [f64],
    tol: f64,
    stall_time: f64,
    stall_progress: f64,
    /// Each vehicle's composition diagnostics (the steps a constraint bound).
    stats: &'a [CompositionStats],
}

impl Track {
    fn update(&mut self, i: usize, c: &TrackContext<'_>) {
        let p = c.positions[i];
        self.path += (p - self.prev).norm();
        self.prev = p;
        let e = c.mission.goal_error(i, c.positions, c.link_error);
        let constrained = c.stats.get(i).map_or(0, |s| s.constrained_steps);
        // Done: the vehicle, or its team's leader, has reached its target; a follower is never
        // done while its links are off (it must form again at the target: one stuck away from
        // its slot after its leader arrived is stalled like any other).
        let done = c.mission.done(i) && !c.mission.is_linked(i);
        // Progress is the goal error falling, however far the vehicle travels meanwhile: a
        // vehicle circling its goal, or running along a wall, is not making any.
        if e <= c.tol || e < self.e_ref - c.stall_progress {
            self.t_ref = c.time;
            self.e_ref = e;
            self.pos_ref = p;
            self.path_ref = self.path;
            self.constrained_ref = constrained;
            if let Some(Stall {
                recovered: recovered @ None,
                ..
            }) = &mut self.stalled
            {
                *recovered = Some(c.time);
            }
        } else if c.time - self.t_ref > c.stall_time
            && !done
            && self.stalled.is_none_or(|s| s.recovered.is_some())
        {
            let moved = (p - self.pos_ref).norm() > STALL_DISPLACEMENT
                || self.path - self.path_ref > 2.0 * STALL_DISPLACEMENT;
            let kind = if !moved {
                "stopped"
            } else if constrained > self.constrained_ref {
                "trapped"
            } else {
                "circling"
            };
            self.stalled = Some(Stall {
                time: c.time,
                position: p,
                recovered: None,
                kind,
            });
        }
    }
}

/// Tracks every metric of [`Summary`] as the run goes.
#[derive(Clone, Debug)]
pub(crate) struct Metrics {
    exact_obstacles: bool,
    /// The scene has polygon or polyline obstacles, whose margins always come from the
    /// barrier sources' reports (an exact all-pairs check would cost every edge).
    shapes: bool,
    exact_pairs: bool,
    min_margin: f64,
    /// Smallest vehicle-to-obstacle body gap (m), see `Summary::min_obstacle_gap_m`.
    min_obstacle_gap: f64,
    /// Each vehicle's entry in `contacts` (`u32::MAX`: none yet; only the first contact is
    /// reported, with the deepest overlap since).
    touched: Vec<u32>,
    /// (vehicle, obstacle, time (s), position (m), least gap (m)) of each first contact, in
    /// order (room for one per vehicle, so that recording one never allocates).
    contacts: Vec<(usize, usize, f64, Vector2<f64>, f64)>,
    min_separation: f64,
    min_gap: f64,
    /// The team whose formation the top-level summary fields describe.
    main_team: usize,
    formation_time: Vec<Option<f64>>,
    reformed: Vec<Vec<f64>>,
    max_error_after: Option<f64>,
    max_comm: Option<f64>,
    leader_when_formed: Option<[f64; 2]>,
    /// Per-vehicle tracks, updated in parallel for large scenes.
    tracks: Vec<Track>,
    /// Whether the next steps update the tracks (see [`Metrics::set_tracks`]).
    tracks_on: bool,
    /// Whether some step ran without them: the summary then reports them as not measured.
    tracks_skipped: bool,
    /// The check for vehicles crossing a polygon's or polyline's boundary (scenes with shapes).
    crossing: Option<CrossingCheck>,
}

/// Grid cell of the crossing check's shape index (m, default 1): about its queries'
/// [`CROSSING_REACH`]; the index grows the cell within its memory budget for large shapes.
const CROSSING_CELL: f64 = 1.0;

/// How far the crossing check looks round a vehicle for its clearance bound (m, default 2):
/// a vehicle is tested against the edges again only once it has moved, in all, as far as its
/// clearance then was (at most this); until then no edge can be within its step's reach.
/// Larger spaces the tests out further where there is room, at a costlier test.
const CROSSING_REACH: f64 = 2.0;

/// Relative slack taken off a computed clearance bound (default 1e-9, dimensionless), so that
/// the rounding of the distance and of the motions subtracted from it never certifies a step
/// that touched an edge.
const CROSSING_SLACK: f64 = 1e-9;

/// Whether each vehicle's motion over a step met a shape's boundary ([`ShapeIndex::crossed`]).
#[derive(Clone, Debug)]
struct CrossingCheck {
    index: ShapeIndex,
    /// The positions at the start of the step (m).
    from: Vec<Vector2<f64>>,
    /// Whether each vehicle crossed already (only the first is reported).
    crossed: Vec<bool>,
    /// A lower bound on each vehicle's distance to every edge at the start of the step (m; 0:
    /// test this step): the distance when last tested, less every motion since.
    clear: Vec<f64>,
    /// (vehicle, shape, time (s), position (m)), in the order they happened.
    events: Vec<(usize, usize, f64, Vector2<f64>)>,
}

impl CrossingCheck {
    /// Records the vehicles whose motion from `from` to `positions` (m) met an edge, each the
    /// first time, at `time` (s); a vehicle whose clearance bound exceeds its motion is not
    /// tested (no edge can be within its reach), and its bound shrinks by the motion.
    fn check(&mut self, time: f64, positions: &[Vector2<f64>]) {
        for (i, (from, to)) in self.from.iter().zip(positions).enumerate() {
            if self.crossed[i] {
                continue;
            }
            // No edge within the step's motion of where it started: nothing to test (a NaN
            // motion fails the comparison and is tested, which reports nothing).
            let moved = (to - from).norm();
            if moved < self.clear[i] {
                self.clear[i] -= moved;
                continue;
            }
            if let Some(shape) = self.index.crossed(*from, *to) {
                self.crossed[i] = true;
                self.events.push((i, shape, time, *to));
                continue;
            }
            self.clear[i] = self.index.distance_bound(*to, CROSSING_REACH) * (1.0 - CROSSING_SLACK);
        }
    }
}

impl Metrics {
    pub(crate) fn new(scenario: &Scenario, mission: &MissionState) -> Self {
        let n = scenario.vehicles.len();
        let m = scenario.obstacles.len();
        let main_team = scenario.leader().map_or(0, |l| mission.team_of(l));
        let teams = mission.teams().len();
        Self {
            exact_obstacles: n.saturating_mul(m) <= EXACT_METRIC_PAIRS,
            shapes: !scenario.shapes.is_empty(),
            exact_pairs: n.saturating_mul(n.saturating_sub(1)) / 2 <= EXACT_METRIC_PAIRS,
            min_margin: f64::INFINITY,
            min_obstacle_gap: f64::INFINITY,
            touched: vec![u32::MAX; n],
            contacts: Vec::with_capacity(n),
            min_separation: f64::INFINITY,
            min_gap: f64::INFINITY,
            main_team,
            formation_time: vec![None; teams],
            // Not `vec![…; teams]`: clones of a Vec do not keep its capacity.
            reformed: (0..teams)
                .map(|_| Vec::with_capacity(REFORMED_CAPACITY))
                .collect(),
            max_error_after: None,
            max_comm: None,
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
                    path_ref: 0.0,
                    constrained_ref: 0,
                    stalled: None,
                })
                .collect(),
            tracks_on: true,
            tracks_skipped: false,
            crossing: (!scenario.shapes.is_empty()).then(|| CrossingCheck {
                index: ShapeIndex::new(&scenario.shapes, CROSSING_CELL),
                from: scenario
                    .vehicles
                    .iter()
                    .map(|v| v.initial.eta.xy())
                    .collect(),
                crossed: vec![false; n],
                clear: vec![0.0; n],
                events: Vec::with_capacity(n),
            }),
        }
    }

    /// Each vehicle's first contact with a disc's body (`Summary::obstacle_contacts`) at `time`
    /// (s), and the deepest overlap of every vehicle in contact (exact scenes: all pairs).
    fn record_contacts(
        &mut self,
        time: f64,
        positions: &[Vector2<f64>],
        radii: &[f64],
        scenario: &Scenario,
        obstacle_centres: &[Vector2<f64>],
    ) {
        for (i, (p, r)) in positions.iter().zip(radii).enumerate() {
            for (k, (o, c)) in scenario.obstacles.iter().zip(obstacle_centres).enumerate() {
                let g = (p - c).norm() - o.radius - r;
                if g < -CONTACT_TOLERANCE_M {
                    self.contact(i, k, time, *p, g);
                }
            }
        }
    }

    /// The contacts the disc barriers found at the start of the step at `time` (s), with the
    /// vehicles' positions then (m): (vehicle, obstacle, gap (m)). Only where the exact pass
    /// ([`record_contacts`](Self::record_contacts)) does not run.
    pub(crate) fn source_contacts(
        &mut self,
        time: f64,
        positions: &[Vector2<f64>],
        found: &[(u32, u32, f64)],
    ) {
        if self.exact_obstacles {
            return;
        }
        for &(i, k, g) in found {
            self.contact(i as usize, k as usize, time, positions[i as usize], g);
        }
    }

    /// Vehicle `i`'s contact with disc `k` at `time` (s), at `p` (m), gap `g` (m): its first
    /// is recorded, later ones deepen its overlap.
    fn contact(&mut self, i: usize, k: usize, time: f64, p: Vector2<f64>, g: f64) {
        match self.contacts.get_mut(self.touched[i] as usize) {
            Some(c) => c.4 = c.4.min(g),
            None => {
                self.touched[i] = self.contacts.len() as u32;
                self.contacts.push((i, k, time, p, g));
            }
        }
    }

    /// Keeps the positions at the start of a step (m), for the crossing check after it (scenes
    /// with polygons or polylines; nothing otherwise).
    pub(crate) fn step_starts(&mut self, positions: &[Vector2<f64>]) {
        if let Some(c) = &mut self.crossing {
            c.from.copy_from_slice(positions);
        }
    }

    /// The vehicles whose motion since [`step_starts`](Self::step_starts) met a shape's
    /// boundary, each the first time, at `time` (s).
    fn check_crossings(&mut self, time: f64, positions: &[Vector2<f64>]) {
        if let Some(c) = &mut self.crossing {
            c.check(time, positions);
        }
    }

    /// Whether the following steps update the per-vehicle tracks (path lengths, stall
    /// detection, the follower–leader range); on by default.
    pub(crate) fn set_tracks(&mut self, on: bool) {
        self.tracks_on = on;
    }

    /// Whether the per-vehicle tracks are updated ([`set_tracks`](Self::set_tracks)).
    pub(crate) fn tracks_on(&self) -> bool {
        self.tracks_on
    }

    /// The smallest safety margin to any obstacle (m; negative inside a safety distance) and
    /// the smallest centre distance between two vehicles (m) so far (∞ when none was seen).
    pub(crate) fn closest(&self) -> (f64, f64) {
        (self.min_margin, self.min_separation)
    }

    /// Folds in the clearances the barrier sources measured (used where exact all-pairs
    /// checks would be too costly, and always for the shapes).
    pub(crate) fn clearance(&mut self, c: Clearance) {
        if !self.exact_obstacles || self.shapes {
            self.min_margin = self.min_margin.min(c.obstacle_margin);
            self.min_obstacle_gap = self.min_obstacle_gap.min(c.obstacle_gap);
        }
        if !self.exact_pairs {
            self.min_separation = self.min_separation.min(c.separation);
            self.min_gap = self.min_gap.min(c.gap);
        }
    }

    /// Records the state at `time` (after the mission's update of the same step).
    #[allow(
        clippy::too_many_arguments,
        reason = "one call site, the engine's state split by field"
    )]
    pub(crate) fn observe(
        &mut self,
        time: f64,
        positions: &[Vector2<f64>],
        radii: &[f64],
        obstacle_centres: &[Vector2<f64>],
        scenario: &Scenario,
        mission: &MissionState,
        formation_error: f64,
        has_graph: bool,
        link_error: &[f64],
        stats: &[CompositionStats],
        exec: &Exec<'_>,
    ) {
        let n = positions.len();
        self.check_crossings(time, positions);
        // Clearances: exactly over all pairs in small scenes; large scenes take them from the
        // barrier sources (pairs within the barriers' reach), see `clearance`.
        // `<` rather than `f64::min`: the same here (a NaN candidate is skipped either way and
        // the minima start at ∞ and stay numbers) without min's NaN handling.
        if self.exact_obstacles {
            let (mut m, mut gap) = (self.min_margin, self.min_obstacle_gap);
            for (p, r) in positions.iter().zip(radii) {
                for (o, c) in scenario.obstacles.iter().zip(obstacle_centres) {
                    let dist = (p - c).norm();
                    let margin = dist - o.safety_distance - r;
                    if margin < m {
                        m = margin;
                    }
                    let g = dist - o.radius - r;
                    if g < gap {
                        gap = g;
                    }
                }
            }
            (self.min_margin, self.min_obstacle_gap) = (m, gap);
            // Once some body has touched a disc (the least gap of the run below the
            // tolerance), every step finds whose, in a second pass: the pass above keeps
            // its cost in runs without contact.
            if gap < -CONTACT_TOLERANCE_M {
                self.record_contacts(time, positions, radii, scenario, obstacle_centres);
            }
        }
        if self.exact_pairs {
            let (mut sep, mut gap) = (self.min_separation, self.min_gap);
            for i in 0..n {
                for j in i + 1..n {
                    let d = (positions[i] - positions[j]).norm();
                    if d < sep {
                        sep = d;
                    }
                    let g = d - radii[i] - radii[j];
                    if g < gap {
                        gap = g;
                    }
                }
            }
            (self.min_separation, self.min_gap) = (sep, gap);
        }
        // Formation history, from the mission's events.
        for (t, e) in mission.events().iter().enumerate() {
            if e.first_formed {
                self.formation_time[t] = Some(time);
                if t == self.main_team
                    && let Some(l) = mission.teams()[t].leader
                {
                    self.leader_when_formed = Some([positions[l].x, positions[l].y]);
                }
            }
            if e.reformed {
                self.reformed[t].push(time);
            }
        }
        let main_formed = self.formation_time.get(self.main_team).copied().flatten();
        if has_graph && main_formed.is_some() {
            self.max_error_after = Some(self.max_error_after.unwrap_or(0.0).max(formation_error));
        }
        if !self.tracks_on {
            self.tracks_skipped = true;
            return;
        }
        // A team that starts moving changes its leader's goal: restart its members' clocks.
        for (t, e) in mission.events().iter().enumerate() {
            if e.first_formed {
                for &i in &mission.teams()[t].members {
                    self.tracks[i].t_ref = time;
                    self.tracks[i].e_ref = f64::INFINITY;
                }
            }
        }
        let ctx = TrackContext {
            time,
            positions,
            mission,
            link_error,
            tol: scenario
                .mission
                .formed_threshold
                .max(scenario.mission.target_tolerance),
            stall_time: scenario.numerics.stall_time,
            stall_progress: scenario.numerics.stall_progress,
            stats,
        };
        // With the tracks, the largest squared distance of a follower to its team's leader
        // once the team formed (the communication range, Assumption 2); a maximum, so the same
        // whatever the chunks.
        let teams = mission.teams();
        let leader_range = |i: usize| -> f64 {
            match mission.leader_of(i) {
                Some(l) if l != i && teams[mission.team_of(i)].ever_formed => {
                    (positions[i] - positions[l]).norm_squared()
                }
                _ => f64::NEG_INFINITY,
            }
        };
        let r2 = exec.map_chunks_mut(
            &mut self.tracks,
            || f64::NEG_INFINITY,
            |first, ts| {
                let mut r2 = f64::NEG_INFINITY;
                for (i, t) in (first..).zip(ts.iter_mut()) {
                    t.update(i, &ctx);
                    // `>`: `f64::max` without its NaN handling (squares, never NaN or −0).
                    let d2 = leader_range(i);
                    if d2 > r2 {
                        r2 = d2;
                    }
                }
                r2
            },
            f64::max,
        );
        if r2 > f64::NEG_INFINITY {
            self.max_comm = Some(self.max_comm.unwrap_or(0.0).max(r2.sqrt()));
        }
    }

    /// The summary at the end of the run.
    #[allow(
        clippy::too_many_arguments,
        reason = "one call site, the engine's state split by field"
    )]
    pub(crate) fn summary(
        &self,
        scenario: &Scenario,
        mission: &MissionState,
        stats: &[CompositionStats],
        steps: u64,
        time: f64,
        wall: f64,
        final_error: f64,
        stack: String,
    ) -> Summary {
        let band = scenario.avoidance.barrier.activation_band.max(0.0);
        let min_margin = if scenario.obstacles.is_empty() && scenario.shapes.is_empty() {
            None
        } else if self.min_margin.is_finite() {
            Some(self.min_margin)
        } else {
            // Large scene, no vehicle ever within reach of an obstacle: the margin exceeds the band.
            Some(band)
        };
        // The same for the body gap: at least the margin, so at least the band when no
        // vehicle came within reach.
        let min_gap = min_margin.map(|m| {
            if self.min_obstacle_gap.is_finite() {
                self.min_obstacle_gap
            } else {
                m
            }
        });
        let finite = |x: f64| (scenario.vehicles.len() >= 2 && x.is_finite()).then_some(x);
        let leader = scenario.leader();
        let time_to_target = leader.and_then(|l| mission.arrival(l));
        let main = self.main_team;
        let total = stats
            .iter()
            .copied()
            .fold(CompositionStats::default(), CompositionStats::merge);
        Summary {
            scenario: scenario.name.clone(),
            method: scenario.avoidance.compose.method.name(),
            stack,
            reached_target: time_to_target.is_some(),
            time_to_target_s: time_to_target,
            formation_time_s: self.formation_time.get(main).copied().flatten(),
            reformed_times_s: self.reformed.get(main).cloned().unwrap_or_default(),
            min_safety_margin_m: min_margin,
            min_obstacle_gap_m: min_gap,
            min_vehicle_separation_m: finite(self.min_separation),
            min_vehicle_gap_m: finite(self.min_gap),
            final_formation_error_m: final_error,
            max_formation_error_after_formed_m: self.max_error_after,
            max_comm_range_m: self.max_comm.filter(|_| !self.tracks_skipped),
            arrived: mission.arrivals().iter().filter(|a| a.is_some()).count(),
            with_target: (0..scenario.vehicles.len())
                .filter(|&i| mission.target(i).is_some())
                .count(),
            shape_crossings: self
                .crossing
                .iter()
                .flat_map(|c| &c.events)
                .map(|&(i, k, t, p)| ShapeCrossing {
                    vehicle: scenario.vehicles[i].name.clone(),
                    shape: scenario.shapes[k]
                        .name
                        .clone()
                        .unwrap_or_else(|| scenario.shape_field(k)),
                    kind: match scenario.shapes[k].shape {
                        crate::scenario::Shape::Polygon(_) => "polygon",
                        crate::scenario::Shape::Polyline(_) => "polyline",
                    },
                    time_s: t,
                    position_m: [p.x, p.y],
                })
                .collect(),
            obstacle_contacts: self
                .contacts
                .iter()
                .map(|&(i, k, t, p, g)| ObstacleContact {
                    vehicle: scenario.vehicles[i].name.clone(),
                    obstacle: k,
                    time_s: t,
                    position_m: [p.x, p.y],
                    gap_m: g,
                })
                .collect(),
            stalled: scenario
                .vehicles
                .iter()
                .zip(&self.tracks)
                .filter(|_| !self.tracks_skipped)
                .filter_map(|(v, t)| {
                    t.stalled.map(|s| StallReport {
                        vehicle: v.name.clone(),
                        time_s: s.time,
                        position_m: [s.position.x, s.position.y],
                        kind: s.kind,
                        recovered_s: s.recovered,
                    })
                })
                .collect(),
            path_length_m: self.tracks.iter().map(|t| self.path(t)).collect(),
            leader_position_when_formed_m: self.leader_when_formed,
            composition: total,
            teams: mission
                .teams()
                .iter()
                .enumerate()
                .filter(|(_, t)| !t.links.is_empty())
                .map(|(k, t)| TeamSummary {
                    leader: t.leader.map(|l| scenario.vehicles[l].name.clone()),
                    members: t.members.len(),
                    formation_time_s: self.formation_time[k],
                    reformed_times_s: self.reformed[k].clone(),
                    time_to_target_s: t.leader.and_then(|l| mission.arrival(l)),
                })
                .collect(),
            vehicles: scenario
                .vehicles
                .iter()
                .enumerate()
                .map(|(i, v)| VehicleSummary {
                    name: v.name.clone(),
                    target_m: mission.target(i).map(|t| [t.x, t.y]),
                    arrival_time_s: mission.arrival(i),
                    path_length_m: self.path(&self.tracks[i]),
                    composition: stats[i],
                })
                .collect(),
            steps,
            simulated_time_s: time,
            wall_time_s: wall,
            tow: None,
            tracks_skipped: self.tracks_skipped,
        }
    }

    /// A track's path length (m), NaN when some step skipped the tracks (not measured).
    fn path(&self, t: &Track) -> f64 {
        if self.tracks_skipped {
            f64::NAN
        } else {
            t.path
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::ShapeObstacle;

    /// The crossing check's clearance bound skips only steps that cannot meet an edge: over
    /// random walks (steps up to 0.3 m) among a zigzag polyline and a square, it reports the
    /// same first crossing, at the same step, as testing every step exactly.
    #[test]
    fn skipping_certified_steps_misses_no_crossing() {
        let v = Vector2::new;
        let shapes = vec![
            ShapeObstacle::polyline(vec![v(0.0, 0.0), v(3.0, 2.0), v(6.0, -1.0), v(9.0, 1.5)])
                .expect("valid"),
            ShapeObstacle::polygon(vec![v(2.0, 4.0), v(4.0, 4.0), v(4.0, 6.0), v(2.0, 6.0)])
                .expect("valid"),
        ];
        let index = ShapeIndex::new(&shapes, CROSSING_CELL);
        let mut seed = 0x5eed_c055_u64;
        let mut uniform = |lo: f64, hi: f64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
        };
        let (mut found, mut skipped) = (0, 0);
        for walk in 0..400 {
            let mut check = CrossingCheck {
                index: index.clone(),
                from: vec![v(uniform(-1.0, 10.0), uniform(-3.0, 7.0))],
                crossed: vec![false],
                clear: vec![0.0],
                events: Vec::new(),
            };
            let mut p = check.from[0];
            let mut exact = None;
            for step in 0..200 {
                let q = p + v(uniform(-0.3, 0.3), uniform(-0.3, 0.3));
                if exact.is_none() {
                    exact = index.crossed(p, q).map(|s| (s, step));
                }
                check.from[0] = p;
                let before = check.events.len();
                let clear = check.clear[0];
                check.check(step as f64, &[q]);
                if check.events.len() == before && clear > 0.0 && check.clear[0] < clear {
                    skipped += 1;
                }
                p = q;
            }
            let got = check.events.first().map(|&(_, s, t, _)| (s, t as usize));
            assert_eq!(got, exact, "walk {walk}");
            found += usize::from(exact.is_some());
        }
        // The walks do cross, and most steps were skipped.
        assert!(found > 50, "{found}");
        assert!(skipped > 400 * 200 / 2, "{skipped}");
    }
}
