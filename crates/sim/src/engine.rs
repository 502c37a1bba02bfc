//! The simulation loop: graph feedback → task stacks → composition → vehicle steps → metrics.
//!
//! One step (time step dt):
//! 1. positions xᵢ are read from the vehicles; the graph layer computes uᵢ = −Σₖ dᵢₖψₖ(zₖ)
//!    (eq. 25-27) in one O(N + ℓ) pass;
//! 2. each vehicle builds its stack, highest priority first: the obstacle tasks of obstacles near
//!    it (scenario order), the separation tasks of vehicles near it (index order), then its
//!    mission task: the leader's go-to-target (eq. 43-47; to its X^f slot while forming in the
//!    anchored reading), a follower's formation task tᵢ = uᵢ + v(t) (eq. 21, Fig. 7) where v(t)
//!    is the leader's velocity over ground once formed and 0 before (Fig. 6);
//! 3. the stack is composed ([`towfleet_task::compose`]) into a desired planar velocity, which
//!    the vehicle layer tracks for one step;
//! 4. the metrics are updated (O(N + ℓ + nearby)).
//!
//! [`Simulation`] owns every buffer; after a warm-up of a few steps (buffers reaching their
//! working size) a step allocates nothing (the test
//! `tests/no_alloc.rs` proves it with a counting allocator). Obstacle and neighbour look-ups go
//! through uniform grids ([`crate::grid`]). The result is a pure function of the scenario:
//! same scenario, bit-identical trajectory and metrics.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::Vector2;
use towfleet_dynamics::{Current, Vehicle};
use towfleet_graph::{DisplacementPotential, DistancePotential, Graph};
use towfleet_task::BarrierParams;

use crate::SimError;
use crate::grid::Grid;
use crate::metrics::Metrics;
use crate::plan::{Clearance, Planner, Shared, plan_range};
use crate::record::{ObstacleInfo, Recording, RunOutput, Sample, SceneInfo, VehicleInfo};
use crate::scenario::{Anchoring, FormationKind, Scenario};

/// Scenes with at most this many vehicle–obstacle pairs (or vehicle pairs) compute clearance
/// metrics exactly over all pairs; larger scenes use the grids (default 4096).
pub const EXACT_METRIC_PAIRS: usize = 4096;

/// The barriers' influence band is at least this factor times v_max/Λ (default 1.1).
pub const BAND_SPEED_FACTOR: f64 = 1.1;

/// The formation feedback of the scenario.
#[derive(Clone, Debug)]
enum FormationPotential {
    Displacement(DisplacementPotential<2>),
    Distance(DistancePotential),
}

impl FormationPotential {
    /// The error of link k at relative position z (m).
    fn link_error(&self, k: usize, z: &Vector2<f64>) -> f64 {
        match self {
            FormationPotential::Displacement(p) => (z - p.desired[k]).norm(),
            FormationPotential::Distance(p) => (z.norm() - p.desired[k]).abs(),
        }
    }
}

/// What the vehicles' motion since the last list builds says about the lists: whether one
/// has moved the obstacle skin, and the bounding box of the displacements since the last
/// neighbour-list build (any two vehicles' relative displacement is at most its diagonal).
#[derive(Clone, Copy, Debug)]
struct Moved {
    obstacles: bool,
    /// Some displacement is not finite.
    invalid: bool,
    lo: Vector2<f64>,
    hi: Vector2<f64>,
}

impl Default for Moved {
    fn default() -> Self {
        Moved {
            obstacles: false,
            invalid: false,
            lo: Vector2::repeat(f64::INFINITY),
            hi: Vector2::repeat(f64::NEG_INFINITY),
        }
    }
}

impl Moved {
    /// Folds in one vehicle's displacement `d` since the last neighbour-list build.
    fn add(&mut self, d: Vector2<f64>) {
        if d.x.is_finite() && d.y.is_finite() {
            self.lo = self.lo.inf(&d);
            self.hi = self.hi.sup(&d);
        } else {
            self.invalid = true;
        }
    }

    /// Both chunks' findings (exact: minima, maxima and ors do not depend on the order).
    fn or(self, other: Moved) -> Moved {
        Moved {
            obstacles: self.obstacles | other.obstacles,
            invalid: self.invalid | other.invalid,
            lo: self.lo.inf(&other.lo),
            hi: self.hi.sup(&other.hi),
        }
    }

    /// Whether two vehicles may have moved `skin` or more relative to each other.
    fn neighbours_stale(&self, skin: f64) -> bool {
        self.invalid || (self.lo.x <= self.hi.x && (self.hi - self.lo).norm() >= skin)
    }
}

/// The formation phase of Fig. 6.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// v(t) = 0: the vehicles form.
    Forming,
    /// v(t) active: the leader goes to the target.
    Moving,
}

/// Scenes with fewer vehicles than this are stepped on one thread (default 512): below, the
/// cost of forking each step's work to the pool exceeds the work.
pub const PARALLEL_MIN_VEHICLES: usize = 512;

/// The Verlet skin s of the neighbour candidate lists is the distance a vehicle covers in this
/// many steps (default 4) at [`SPEED_BOUND_FACTOR`] times its speed cap plus the current's
/// bound. The neighbour lists are rebuilt as soon as two vehicles may have moved s relative to
/// each other since their last build (the diagonal of the bounding box of all displacements
/// reaches s), whatever the speeds, so the skin sets only how often that happens. A formation
/// moving as a whole hardly rebuilds them.
const SKIN_STEPS: f64 = 4.0;

/// The obstacle lists' skin is this factor times s (default 2). Obstacles do not move, so those
/// lists stay valid until a vehicle has moved the whole of their skin (every 2 s of travel),
/// and obstacles are sparse enough that the wider radius adds few candidates.
const OBSTACLE_SKIN_FACTOR: f64 = 2.0;

/// Margin on a vehicle's speed cap in the skin (default 2): a marine vehicle's speed over
/// ground can exceed its surge limit by its sway and in transients.
const SPEED_BOUND_FACTOR: f64 = 2.0;

/// Steps between progress callbacks in [`Simulation::run`] (default 16).
const PROGRESS_BATCH: u64 = 16;

/// Chunks of vehicles per stepping thread (default 8), for load balance.
const CHUNKS_PER_THREAD: usize = 8;

/// Number of stepping threads: `numerics.threads`, or the machine's parallelism when 0, and 1
/// for small scenes.
fn threads_for(scenario: &Scenario) -> usize {
    let n = scenario.vehicles.len();
    let wanted = match scenario.numerics.threads {
        0 => std::thread::available_parallelism().map_or(1, |p| p.get()),
        t => t,
    };
    if n < PARALLEL_MIN_VEHICLES {
        1
    } else {
        wanted.clamp(1, n)
    }
}

/// A running simulation. Build with [`Simulation::new`], advance with [`Simulation::step`] or
/// run to the end with [`Simulation::run`]. Reuse is cheap; every buffer lives here.
#[derive(Clone)]
pub struct Simulation {
    scenario: Scenario,
    vehicles: Vec<Vehicle>,
    graph: Option<Graph>,
    potential: Option<FormationPotential>,
    slots: Vec<Vector2<f64>>,
    leader: Option<usize>,
    positions: Vec<Vector2<f64>>,
    velocities: Vec<Vector2<f64>>,
    feedback: Vec<Vector2<f64>>,
    desired: Vec<Vector2<f64>>,
    link_errors: Vec<f64>,
    /// Heading ψ of every vehicle (rad), refreshed with the positions.
    headings: Vec<f64>,
    /// Speed bound of every vehicle (m/s).
    max_speeds: Vec<f64>,
    /// (tail, head) of every formation link, for per-link loops over chunks.
    link_ends: Vec<(usize, usize)>,
    obstacle_centres: Vec<Vector2<f64>>,
    obstacle_grid: Grid,
    obstacle_reach: f64,
    barrier: BarrierParams,
    neighbour_grid: Grid,
    neighbour_reach: f64,
    /// Verlet skin s of the neighbour lists (m), see [`SKIN_STEPS`]; the obstacle lists' is
    /// [`OBSTACLE_SKIN_FACTOR`]·s.
    skin: f64,
    /// Positions at the last obstacle-list build.
    obstacle_origin: Vec<Vector2<f64>>,
    /// Positions at the last neighbour-list build.
    neighbour_origin: Vec<Vector2<f64>>,
    /// Some vehicle has moved the obstacle skin since the last obstacle-list build.
    obstacles_stale: bool,
    /// Two vehicles may have moved s relative to each other since the last neighbour-list build.
    neighbours_stale: bool,
    /// Candidate-list builds so far.
    list_builds: u64,
    planners: Vec<Planner>,
    /// The worker pool for scenes of [`PARALLEL_MIN_VEHICLES`] or more vehicles, built once.
    pool: Option<Arc<rayon::ThreadPool>>,
    current: Current,
    phase: Phase,
    time: f64,
    steps: u64,
    metrics: Metrics,
    recording: Recording,
}

impl Simulation {
    /// Validates `scenario` and prepares a simulation at t = 0.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        scenario.validate()?;
        let n = scenario.vehicles.len();
        let mut vehicles = Vec::with_capacity(n);
        for v in &scenario.vehicles {
            vehicles.push(Vehicle::new(v.model, v.initial).map_err(|source| {
                SimError::Vehicle {
                    vehicle: v.name.clone(),
                    source,
                }
            })?);
        }
        let (graph, potential, slots) = match &scenario.formation {
            Some(f) => {
                let shape = towfleet_graph::Formation::new(f.positions.clone());
                let potential = match f.kind {
                    FormationKind::Displacement => FormationPotential::Displacement(
                        DisplacementPotential::from_formation(&shape, &f.graph, f.gain)?,
                    ),
                    FormationKind::Distance => FormationPotential::Distance(
                        DistancePotential::from_formation(&shape, &f.graph, f.gain)?,
                    ),
                };
                (Some(f.graph.clone()), Some(potential), f.positions.clone())
            }
            None => (
                None,
                None,
                scenario
                    .vehicles
                    .iter()
                    .map(|v| v.initial.eta.xy())
                    .collect(),
            ),
        };
        // The influence band must exceed v_max/Λ: beyond it the barrier could only bind an
        // approach faster than Λδ, so it never drops out while it constrains.
        let v_max = vehicles.iter().map(|v| v.max_speed()).fold(0.0, f64::max);
        let mut barrier = scenario.avoidance.barrier;
        barrier.activation_band = barrier
            .activation_band
            .max(BAND_SPEED_FACTOR * v_max / barrier.gain);
        let obstacle_centres: Vec<Vector2<f64>> =
            scenario.obstacles.iter().map(|o| o.centre).collect();
        let max_safety = scenario
            .obstacles
            .iter()
            .map(|o| o.safety_distance)
            .fold(0.0, f64::max);
        let obstacle_reach = max_safety + barrier.activation_band.max(0.0);
        let mut obstacle_grid = Grid::new();
        obstacle_grid.rebuild(&obstacle_centres, obstacle_reach.max(1e-3));
        let separation = scenario.avoidance.separation;
        let neighbour_reach = if separation > 0.0 {
            separation + barrier.activation_band.max(0.0)
        } else {
            0.0
        };
        let positions: Vec<Vector2<f64>> = vehicles.iter().map(|v| v.position()).collect();
        // Bound on any vehicle's speed over ground: its speed cap (with a margin for the sway
        // and transients of a marine vehicle) plus the current's bound.
        let current_bound = match &scenario.current {
            Current::None => 0.0,
            Current::Constant(c) => c.norm(),
            Current::GaussMarkov(g) => g.speed_max(),
        };
        let skin = SKIN_STEPS * scenario.numerics.dt * (SPEED_BOUND_FACTOR * v_max + current_bound);
        let threads = threads_for(scenario);
        let pool = if threads > 1 {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .ok()
                .map(Arc::new)
        } else {
            None
        };
        let threads = if pool.is_some() { threads } else { 1 };
        let leader = scenario.leader();
        let phase = if scenario.mission.form_first && graph.is_some() {
            Phase::Forming
        } else {
            Phase::Moving
        };
        let total_steps = (scenario.numerics.duration / scenario.numerics.dt).ceil() as u64;
        let every = scenario.numerics.record_every as u64;
        let records = (total_steps / every + 2) as usize;
        let mut recording = Recording {
            vehicles: n,
            times: Vec::with_capacity(records),
            samples: Vec::with_capacity(records * n),
        };
        let metrics = Metrics::new(scenario);
        let headings = vehicles.iter().map(|v| v.state.eta.z).collect();
        let max_speeds = vehicles.iter().map(|v| v.max_speed()).collect();
        let mut sim = Self {
            scenario: scenario.clone(),
            vehicles,
            graph,
            potential,
            slots,
            leader,
            velocities: vec![Vector2::zeros(); n],
            feedback: vec![Vector2::zeros(); n],
            desired: vec![Vector2::zeros(); n],
            headings,
            max_speeds,
            link_ends: scenario
                .formation
                .as_ref()
                .map_or(Vec::new(), |f| f.graph.links().collect()),
            link_errors: vec![
                0.0;
                scenario
                    .formation
                    .as_ref()
                    .map_or(0, |f| f.graph.link_count())
            ],
            positions,
            obstacle_centres,
            obstacle_grid,
            obstacle_reach,
            barrier,
            neighbour_grid: Grid::new(),
            neighbour_reach,
            skin,
            obstacle_origin: vec![Vector2::zeros(); n],
            neighbour_origin: vec![Vector2::zeros(); n],
            obstacles_stale: true,
            neighbours_stale: true,
            list_builds: 0,
            planners: (0..if threads > 1 {
                threads * CHUNKS_PER_THREAD
            } else {
                1
            })
                .map(|_| Planner::new())
                .collect(),
            pool,
            current: scenario.current,
            phase,
            time: 0.0,
            steps: 0,
            metrics,
            recording: Recording::default(),
        };
        sim.record_into(&mut recording);
        sim.recording = recording;
        sim.observe();
        Ok(sim)
    }

    /// The Verlet skin s of the neighbour candidate lists (m); the obstacle lists' skin is 2 s.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Sets the Verlet skin s (m; a negative or non-finite value is taken as 0) and rebuilds
    /// the candidate lists before the next step. The skin trades list rebuilds (neighbour lists
    /// every time two vehicles may have moved s relative to each other, obstacle lists every
    /// 2 s of a vehicle's travel) against candidates checked per step; it never changes the result, which is bit-identical whatever the skin
    /// (`tests/verlet.rs`). With 0 the lists are rebuilt at every step. The default is the
    /// distance a vehicle covers in 4 steps at twice its speed cap plus the current's bound.
    pub fn set_skin(&mut self, skin: f64) {
        self.skin = if skin.is_finite() { skin.max(0.0) } else { 0.0 };
        self.obstacles_stale = true;
        self.neighbours_stale = true;
    }

    /// At how many steps candidate lists (obstacle, neighbour or both) were rebuilt.
    pub fn list_builds(&self) -> u64 {
        self.list_builds
    }

    /// Simulation time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Stepping threads in use.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The vehicles, in scenario order.
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// The desired velocities of the last step (m/s), in scenario order.
    pub fn desired_velocities(&self) -> &[Vector2<f64>] {
        &self.desired
    }

    /// True when the run should stop: duration reached, or (with `stop_at_target`) the target
    /// reached and the formation formed again around the leader (or no formation).
    pub fn finished(&self) -> bool {
        let n = &self.scenario.numerics;
        let formed = self.graph.is_none() || self.metrics.formed();
        self.time >= n.duration - 0.5 * n.dt
            || (self.scenario.mission.stop_at_target
                && self.metrics.time_to_target().is_some()
                && formed)
    }

    fn record_into(&self, rec: &mut Recording) {
        rec.times.push(self.time);
        for v in &self.vehicles {
            let s = &v.state;
            rec.samples.push(Sample {
                x: s.eta.x,
                y: s.eta.y,
                psi: s.eta.z,
                u: s.nu.x,
                v: s.nu.y,
                r: s.nu.z,
            });
        }
    }

    /// Metrics of the current state, and the phase switch.
    fn observe(&mut self) {
        let formation_error = self.update_link_errors();
        let formed = self.metrics.observe(
            self.time,
            &self.positions,
            &self.scenario,
            formation_error,
            self.leader_slot_error(),
            self.graph.as_ref(),
            &self.link_errors,
            self.pool.as_deref(),
        );
        if self.phase == Phase::Forming && formed {
            self.phase = Phase::Moving;
        }
    }

    /// Recomputes every link's error (m) and returns the largest; 0 without a formation.
    fn update_link_errors(&mut self) -> f64 {
        let Some(p) = &self.potential else {
            return 0.0;
        };
        let positions = &self.positions;
        let ends = &self.link_ends;
        let fill = |first: usize, out: &mut [f64]| {
            let mut worst = 0.0f64;
            for (k, e) in (first..).zip(out.iter_mut()) {
                let (t, h) = ends[k];
                *e = p.link_error(k, &(positions[t] - positions[h]));
                worst = worst.max(*e);
            }
            worst
        };
        match &self.pool {
            Some(pool) => {
                use rayon::prelude::*;
                let chunk = self.link_errors.len().div_ceil(self.planners.len()).max(1);
                pool.install(|| {
                    self.link_errors
                        .par_chunks_mut(chunk)
                        .enumerate()
                        .map(|(c, out)| fill(c * chunk, out))
                        .reduce(|| 0.0, f64::max)
                })
            }
            None => fill(0, &mut self.link_errors),
        }
    }

    /// While forming in the anchored reading, the leader's distance to its X^f slot (m); else 0.
    fn leader_slot_error(&self) -> f64 {
        match (self.leader, &self.scenario.formation) {
            (Some(l), Some(f))
                if f.anchoring == Anchoring::Anchored && self.phase == Phase::Forming =>
            {
                (self.positions[l] - self.slots[l]).norm()
            }
            _ => 0.0,
        }
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<(), SimError> {
        let dt = self.scenario.numerics.dt;
        // 1. Graph feedback uᵢ (eq. 25-27): one pass over the links on one thread; on several,
        // each chunk of vehicles gathers over its incident links (bit-identical, see
        // `Graph::formation_feedback_nodes`).
        if let (Some(g), Some(p)) = (&self.graph, &self.potential) {
            let x = &self.positions;
            match &self.pool {
                None => match p {
                    FormationPotential::Displacement(p) => {
                        g.formation_feedback(p, x, &mut self.feedback)?
                    }
                    FormationPotential::Distance(p) => {
                        g.formation_feedback(p, x, &mut self.feedback)?
                    }
                },
                Some(pool) => {
                    use rayon::prelude::*;
                    let chunk = self.feedback.len().div_ceil(self.planners.len()).max(1);
                    pool.install(|| {
                        self.feedback
                            .par_chunks_mut(chunk)
                            .enumerate()
                            .try_for_each(|(c, u)| match p {
                                FormationPotential::Displacement(p) => {
                                    g.formation_feedback_nodes(p, x, c * chunk, u)
                                }
                                FormationPotential::Distance(p) => {
                                    g.formation_feedback_nodes(p, x, c * chunk, u)
                                }
                            })
                    })?
                }
            }
        }
        // Verlet lists, rebuilt in the planning pass: the obstacle lists once a vehicle has moved
        // their skin, the neighbour lists once two may have moved s relative to each other.
        let obstacle_skin = OBSTACLE_SKIN_FACTOR * self.skin;
        let rebuild_obstacles = self.obstacles_stale;
        let rebuild_neighbours = self.neighbours_stale;
        if rebuild_obstacles {
            self.obstacle_origin.copy_from_slice(&self.positions);
            self.obstacles_stale = false;
        }
        if rebuild_neighbours {
            if self.neighbour_reach > 0.0 {
                self.neighbour_grid
                    .rebuild(&self.positions, self.neighbour_reach + self.skin);
            }
            self.neighbour_origin.copy_from_slice(&self.positions);
            self.neighbours_stale = false;
        }
        if rebuild_obstacles || rebuild_neighbours {
            self.list_builds += 1;
        }
        // v(t): the leader's velocity over ground once moving (Fig. 6); zero again once the
        // target is reached (the mission is over and the leader holds station).
        let v_mission = match (self.phase, self.leader) {
            (Phase::Moving, Some(l)) if self.metrics.time_to_target().is_none() => {
                self.velocities[l]
            }
            _ => Vector2::zeros(),
        };
        // 2-3. Stacks and composition, in parallel over contiguous chunks of vehicles. Each
        // vehicle's plan reads only the state at the start of the step, so the result does not
        // depend on the number of threads.
        let shared = Shared {
            scenario: &self.scenario,
            headings: &self.headings,
            max_speeds: &self.max_speeds,
            leader: self.leader,
            positions: &self.positions,
            velocities: &self.velocities,
            feedback: &self.feedback,
            slots: &self.slots,
            obstacle_grid: &self.obstacle_grid,
            obstacle_reach: self.obstacle_reach,
            obstacle_centres: &self.obstacle_centres,
            neighbour_grid: &self.neighbour_grid,
            neighbour_reach: self.neighbour_reach,
            obstacle_skin,
            neighbour_skin: self.skin,
            rebuild_obstacles,
            rebuild_neighbours,
            barrier: self.barrier,
            phase: self.phase,
            time: self.time,
            v_mission,
            has_graph: self.graph.is_some(),
            arrived: self.metrics.time_to_target().is_some(),
        };
        // Work is split into more chunks than threads (CHUNKS_PER_THREAD each), so that rayon
        // can balance vehicles with long stacks (near obstacles) across threads.
        let chunks = self.planners.len();
        let chunk = self.vehicles.len().div_ceil(chunks).max(1);
        let current = self.current.sample(dt);
        let integrator = self.scenario.numerics.integrator;
        // Steps a chunk of vehicles and refreshes their positions and velocities (nothing
        // reads those during this phase). Returns the first vehicle whose state became
        // non-finite, whether one has moved far enough to stale the obstacle lists (their
        // skin), and the displacements' bounding box, which stales the neighbour lists once
        // two vehicles may have moved s relative to each other.
        let obstacle_skin2 = obstacle_skin * obstacle_skin;
        let step_chunk = |vehicles: &mut [Vehicle],
                          desired: &[Vector2<f64>],
                          positions: &mut [Vector2<f64>],
                          velocities: &mut [Vector2<f64>],
                          headings: &mut [f64],
                          origins: (&[Vector2<f64>], &[Vector2<f64>])|
         -> (Option<usize>, Moved) {
            let mut bad = None;
            let mut moved = Moved::default();
            for (k, ((((((v, d), p), w), h), oo), on)) in vehicles
                .iter_mut()
                .zip(desired)
                .zip(positions.iter_mut())
                .zip(velocities.iter_mut())
                .zip(headings.iter_mut())
                .zip(origins.0)
                .zip(origins.1)
                .enumerate()
            {
                // A kinematic agent's command is its velocity through the water: ask for v_d − V_c
                // so that its velocity over ground is v_d (within its speed cap), as an AUV that
                // measures its ground velocity (DVL) does. The marine guidance already regulates
                // the measured velocity over ground.
                let command = match v.model {
                    towfleet_dynamics::VehicleModel::Kinematic(_) => *d - current,
                    towfleet_dynamics::VehicleModel::Marine { .. } => *d,
                };
                v.step(command, current, dt, integrator);
                *p = v.position();
                *w = v.ground_velocity();
                *h = v.state.eta.z;
                // A NaN position counts as moved (the step then fails on it anyway).
                let d2 = (*p - oo).norm_squared();
                moved.obstacles |= d2.is_nan() || d2 >= obstacle_skin2;
                moved.add(*p - on);
                if bad.is_none() && !v.is_finite() {
                    bad = Some(k);
                }
            }
            (bad, moved)
        };
        let (clearance, (bad, moved)) = match &self.pool {
            None => {
                let c = plan_range(&shared, 0, &mut self.desired, &mut self.planners[0]);
                let stepped = step_chunk(
                    &mut self.vehicles,
                    &self.desired,
                    &mut self.positions,
                    &mut self.velocities,
                    &mut self.headings,
                    (&self.obstacle_origin, &self.neighbour_origin),
                );
                (c, stepped)
            }
            Some(pool) => {
                use rayon::prelude::*;
                let planners = &mut self.planners;
                let desired = &mut self.desired;
                let c = pool.install(|| {
                    desired
                        .par_chunks_mut(chunk)
                        .zip(planners.par_iter_mut())
                        .enumerate()
                        .map(|(t, (out, planner))| plan_range(&shared, t * chunk, out, planner))
                        .reduce(Clearance::default, Clearance::merge)
                });
                let vehicles = &mut self.vehicles;
                let desired = &self.desired;
                let positions = &mut self.positions;
                let velocities = &mut self.velocities;
                let headings = &mut self.headings;
                let (oo, on) = (&self.obstacle_origin, &self.neighbour_origin);
                let stepped = pool.install(|| {
                    vehicles
                        .par_chunks_mut(chunk)
                        .zip(desired.par_chunks(chunk))
                        .zip(positions.par_chunks_mut(chunk))
                        .zip(velocities.par_chunks_mut(chunk))
                        .zip(headings.par_chunks_mut(chunk))
                        .zip(oo.par_chunks(chunk))
                        .zip(on.par_chunks(chunk))
                        .enumerate()
                        .map(|(t, ((((((vs, ds), ps), ws), hs), oos), ons))| {
                            let (bad, moved) = step_chunk(vs, ds, ps, ws, hs, (oos, ons));
                            (bad.map(|k| t * chunk + k), moved)
                        })
                        .reduce(
                            || (None, Moved::default()),
                            |(a, m), (b, n)| {
                                let first = match (a, b) {
                                    (Some(a), Some(b)) => Some(a.min(b)),
                                    (a, b) => a.or(b),
                                };
                                (first, m.or(n))
                            },
                        )
                });
                (c, stepped)
            }
        };
        self.obstacles_stale = moved.obstacles;
        self.neighbours_stale = moved.neighbours_stale(self.skin);
        self.metrics.clearance(clearance);
        if let Some(i) = bad {
            return Err(SimError::NonFiniteState {
                vehicle: self.scenario.vehicles[i].name.clone(),
                time: self.time + dt,
            });
        }
        self.steps += 1;
        self.time = self.steps as f64 * dt;
        // 4. Metrics and recording.
        self.observe();
        if self
            .steps
            .is_multiple_of(self.scenario.numerics.record_every as u64)
            || self.finished()
        {
            let mut rec = std::mem::take(&mut self.recording);
            self.record_into(&mut rec);
            self.recording = rec;
        }
        Ok(())
    }

    /// Advances up to `n` steps, stopping early when [`finished`](Self::finished). With a
    /// worker pool the whole batch runs inside it, so the per-step parallel loops are forked
    /// from a worker (no job is injected from outside, which would allocate in rayon's queue).
    pub fn step_n(&mut self, n: u64) -> Result<(), SimError> {
        let batch = |sim: &mut Self| {
            for _ in 0..n {
                if sim.finished() {
                    break;
                }
                sim.step()?;
            }
            Ok(())
        };
        match self.pool.clone() {
            Some(pool) => pool.install(|| batch(self)),
            None => batch(self),
        }
    }

    /// Runs to the end, calling `progress(step, total_steps, time)` after every step.
    pub fn run(mut self, progress: &mut dyn FnMut(u64, u64, f64)) -> Result<RunOutput, SimError> {
        let total = (self.scenario.numerics.duration / self.scenario.numerics.dt).round() as u64;
        let start = Instant::now();
        while !self.finished() {
            // Batches keep the callback (not `Send`) outside the worker pool.
            self.step_n(PROGRESS_BATCH)?;
            progress(self.steps, total, self.time);
        }
        let wall = start.elapsed().as_secs_f64();
        Ok(self.finish(wall))
    }

    /// Ends the run: the recording, scene and summary.
    pub fn finish(self, wall_time_s: f64) -> RunOutput {
        let sc = &self.scenario;
        let scene = SceneInfo {
            name: sc.name.clone(),
            vehicles: sc
                .vehicles
                .iter()
                .map(|v| VehicleInfo {
                    name: v.name.clone(),
                    role: v.role,
                    kind: match v.model {
                        towfleet_dynamics::VehicleModel::Kinematic(_) => "kinematic",
                        towfleet_dynamics::VehicleModel::Marine { .. } => "marine",
                    },
                })
                .collect(),
            links: self
                .graph
                .as_ref()
                .map(|g| g.links().collect())
                .unwrap_or_default(),
            obstacles: sc
                .obstacles
                .iter()
                .map(|o| ObstacleInfo {
                    centre: o.centre,
                    radius: o.radius,
                    safety_distance: o.safety_distance,
                })
                .collect(),
            target: sc.mission.target,
        };
        let final_error = self.link_errors.iter().copied().fold(0.0, f64::max);
        let summary = self
            .metrics
            .summary(sc, self.steps, self.time, wall_time_s, final_error);
        RunOutput {
            scene,
            recording: self.recording,
            summary,
        }
    }
}

/// Validates and runs `scenario` to the end, calling `progress(step, total_steps, time)` after
/// every step.
pub fn run(
    scenario: &Scenario,
    progress: &mut dyn FnMut(u64, u64, f64),
) -> Result<RunOutput, SimError> {
    Simulation::new(scenario)?.run(progress)
}
