//! [`TaskSource`]: what puts tasks into a level of a vehicle's stack at one step, and the
//! read-only [`WorldView`] it sees.
//!
//! A stack is a list of levels; each level is a list of sources. At every step, for every
//! vehicle, the simulation asks each source of each level, top level first, to
//! [`push`](TaskSource::push) its tasks ([`TaskEval`]s) for that vehicle into the level; the
//! levels are then composed ([`towfleet_task::Composer`]). The built-in sources (obstacles,
//! separation, mission = target + formation, comm-range) are sources like any other and own their state:
//! their candidate lists, rebuilt in [`prepare`](TaskSource::prepare).
//!
//! A source sees the whole world (every vehicle's state, the obstacles, the formation graph,
//! the time and each team's phase), so a task that involves other vehicles (range to the
//! leader, separation, a rendezvous) needs no per-step rebuild by the caller.
//!
//! `push` runs in parallel over vehicles and must only read `self` and the world; the result
//! must depend on nothing else (no interior mutability), so that runs stay bit-identical
//! whatever the thread count.
//!
//! # Example: a planner's own source
//! ```
//! use towfleet_sim::source::{TaskOut, TaskSource, WorldView};
//! use towfleet_task::{TaskContext, TaskEval, TaskKind, nalgebra::{Matrix2, Vector2}};
//!
//! /// Keep every vehicle north of the line y = y0 (a set-based task σ = y ≥ y0).
//! #[derive(Clone, Debug)]
//! struct NorthOf { y0: f64 }
//!
//! impl TaskSource for NorthOf {
//!     fn name(&self) -> &str { "north-of" }
//!     fn push(&self, _: &WorldView<'_>, _: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
//!         let mut e = TaskEval::equality(
//!             Matrix2::new(0.0, 1.0, 0.0, 0.0),
//!             Vector2::new(1.0 * (self.y0 - ctx.position.y), 0.0),
//!         );
//!         e.kind = TaskKind::SetBased;
//!         out.push(e);
//!     }
//! }
//! ```

use nalgebra::Vector2;
use towfleet_dynamics::{ReactionEnvelope, VehicleModel};
use towfleet_graph::{Graph, TargetPotential};
use towfleet_task::{Stack, TaskContext, TaskEval};

use crate::SimError;
use crate::metrics::CONTACT_TOLERANCE_M;
use crate::mission::{Goal, MissionState, Phase};
use crate::scenario::{Obstacle, Scenario, ShapeObstacle};

/// Where a simulation runs its parallel passes: the worker pool (if any) and the chunks the
/// vehicles are split into.
#[derive(Clone, Copy)]
pub struct Exec<'a> {
    pub(crate) pool: Option<&'a rayon::ThreadPool>,
    pub(crate) chunks: usize,
}

impl core::fmt::Debug for Exec<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Exec")
            .field("threads", &self.pool.map_or(1, |p| p.current_num_threads()))
            .field("chunks", &self.chunks)
            .finish()
    }
}

impl Exec<'_> {
    /// Runs `f(k, &mut items[k])` for every item, in parallel on the simulation's pool if it
    /// has one (in order on the calling thread otherwise). `f` must not depend on the order.
    pub fn for_each<T: Send>(&self, items: &mut [T], f: impl Fn(usize, &mut T) + Sync + Send) {
        match self.pool {
            Some(pool) => {
                use rayon::prelude::*;
                pool.install(|| items.par_iter_mut().enumerate().for_each(|(k, t)| f(k, t)));
            }
            None => {
                for (k, t) in items.iter_mut().enumerate() {
                    f(k, t);
                }
            }
        }
    }

    /// `f` over the chunks `0..count` of a range of `n` items, reduced with `merge` (which must
    /// be associative and commutative in its result, like a minimum, a maximum or an or, so
    /// that the result does not depend on the thread count).
    pub fn reduce<R: Send>(
        &self,
        n: usize,
        identity: impl Fn() -> R + Sync + Send,
        f: impl Fn(core::ops::Range<usize>) -> R + Sync + Send,
        merge: impl Fn(R, R) -> R + Sync + Send,
    ) -> R {
        match self.pool {
            Some(pool) => {
                use rayon::prelude::*;
                let chunk = n.div_ceil(self.chunks.max(1)).max(1);
                pool.install(|| {
                    (0..n.div_ceil(chunk))
                        .into_par_iter()
                        .map(|c| f(c * chunk..((c + 1) * chunk).min(n)))
                        .reduce(&identity, &merge)
                })
            }
            None => merge(identity(), f(0..n)),
        }
    }

    /// `f(first, chunk)` over `items` split into [`chunks`](Self::chunks) contiguous chunks
    /// (`first` is the chunk's first index), in parallel on the pool if there is one, the
    /// results reduced with `merge` (order-independent, as for [`reduce`](Self::reduce)).
    /// Allocates nothing.
    pub fn map_chunks_mut<T: Send, R: Send>(
        &self,
        items: &mut [T],
        identity: impl Fn() -> R + Sync + Send,
        f: impl Fn(usize, &mut [T]) -> R + Sync + Send,
        merge: impl Fn(R, R) -> R + Sync + Send,
    ) -> R {
        match self.pool {
            Some(pool) => {
                use rayon::prelude::*;
                let chunk = items.len().div_ceil(self.chunks.max(1)).max(1);
                pool.install(|| {
                    items
                        .par_chunks_mut(chunk)
                        .enumerate()
                        .map(|(c, t)| f(c * chunk, t))
                        .reduce(&identity, &merge)
                })
            }
            None => merge(identity(), f(0, items)),
        }
    }

    /// Number of chunks the vehicles are split into for the parallel passes (1 on one thread).
    pub fn chunks(&self) -> usize {
        self.chunks
    }
}

/// How the vehicles moved during the last step (m), measured by the integration: what a
/// source with candidate lists accumulates to know when they may be stale.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// The largest distance any vehicle moved (m; NaN if a position became non-finite).
    pub max_step: f64,
    /// The diagonal of the bounding box of all vehicles' displacements (m; NaN likewise): no two
    /// vehicles moved more than this relative to each other.
    pub relative_step: f64,
}

/// What a source sees of the world at one step: read only, the state at the start of the
/// step.
#[derive(Clone, Copy, Debug)]
pub struct WorldView<'a> {
    /// Simulation time (s).
    pub time: f64,
    /// Time step (s).
    pub dt: f64,
    /// Steps taken so far.
    pub step: u64,
    /// The scenario (vehicles, obstacles, settings).
    pub scenario: &'a Scenario,
    /// Every vehicle's planar position (m), scenario order.
    pub positions: &'a [Vector2<f64>],
    /// Every vehicle's velocity over ground (m/s).
    pub velocities: &'a [Vector2<f64>],
    /// Every vehicle's heading ψ (rad).
    pub headings: &'a [f64],
    /// Every vehicle's speed bound (m/s): `speed_max`, or `u_max` for a marine vehicle.
    pub max_speeds: &'a [f64],
    /// Every vehicle's body radius (m).
    pub radii: &'a [f64],
    /// Every vehicle's reaction envelope: how far it may overshoot a barrier at a given speed
    /// (see [`reaction_margin`](Self::reaction_margin)).
    pub envelopes: &'a [ReactionEnvelope],
    /// Every vehicle's [`Vehicle::brake_turn_time`](towfleet_dynamics::Vehicle::brake_turn_time)
    /// now (s; 0 for kinematic vehicles): how long it turns before its thrust can brake its
    /// motion through the water, added to its reaction at its speed of approach
    /// ([`reaction_margin`](Self::reaction_margin)).
    pub brake_turn_times: &'a [f64],
    /// A bound on the current's speed over the run (m/s; 0 in still water): the candidate
    /// lists' reach allows for the drift it adds while a vehicle reacts
    /// ([`max_reaction_margin`](Self::max_reaction_margin)).
    pub current_bound: f64,
    /// The current of the step being planned (m/s, earth frame; zero in still water), the one
    /// the vehicles are then integrated in: the reaction margins allow for its drift towards
    /// what a vehicle avoids ([`reaction_margin`](Self::reaction_margin)), and a kinematic
    /// vehicle's composition keeps within its speed through the water about it.
    pub current: Vector2<f64>,
    /// Every obstacle's centre now (m), scenario order: [`Obstacle::centre`] for a fixed one,
    /// where its motion has taken it for a moving one.
    pub obstacle_centres: &'a [Vector2<f64>],
    /// Every obstacle's velocity now (m/s; zero for a fixed one).
    pub obstacle_velocities: &'a [Vector2<f64>],
    /// The towfish's tether, with a `[tow]`: the depressor it must stay within reach of.
    pub tether: Option<crate::tow::Tether>,
    /// The formation graph, if any.
    pub graph: Option<&'a Graph>,
    /// The graph layer's feedback uᵢ = −Σₖ dᵢₖψₖ(zₖ) of every vehicle (m/s; zero without a
    /// formation).
    pub formation_feedback: &'a [Vector2<f64>],
    /// The formation's link potential ψₖ (the feedback above is −Σₖ dᵢₖψₖ), if any: for a
    /// source that needs one link's share of a vehicle's feedback.
    pub potential: Option<&'a TargetPotential<2>>,
    /// Teams, phases, goals and arrivals.
    pub mission: &'a MissionState,
    /// The Verlet skin candidate lists should use (m): see [`crate::Simulation::set_skin`].
    pub skin: f64,
    /// How the vehicles moved during the last step.
    pub motion: Motion,
    /// The simulation's parallel execution, for sources whose `prepare` has per-vehicle work.
    pub exec: Exec<'a>,
}

impl WorldView<'_> {
    /// Number of vehicles.
    pub fn vehicle_count(&self) -> usize {
        self.positions.len()
    }

    /// The obstacles as the scenario gives them (radius, safety distance, motion; their centres
    /// now are [`obstacle_centres`](Self::obstacle_centres)).
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.scenario.obstacles
    }

    /// The polygon and polyline obstacles.
    pub fn shapes(&self) -> &[ShapeObstacle] {
        &self.scenario.shapes
    }

    /// Vehicle `i`'s reaction margin now towards a point at `centre` (m): its
    /// [`ReactionEnvelope`] at its speed of approach to that point (the component of its
    /// velocity over ground towards it), for this scenario's step, with the way it makes
    /// while it turns to brake ([`brake_turn_times`](Self::brake_turn_times)), plus the
    /// current's drift over the reaction ([`current_drift`](Self::current_drift)). The
    /// built-in barriers keep it on top of every safety distance (0 for kinematic vehicles,
    /// and with `avoidance.reaction_margin` off).
    #[inline(always)]
    pub fn reaction_margin(&self, i: usize, centre: Vector2<f64>) -> f64 {
        let e = &self.envelopes[i];
        // Kinematic vehicles (most of a swarm) stop here, always inlined in the barrier loops
        // (the marine part is left to the compiler: out of line it cost `medium` 6 %).
        if e.u_max <= 0.0 {
            return 0.0;
        }
        let to = centre - self.positions[i];
        self.marine_reaction_margin(e, i, to, to.norm())
    }

    /// [`reaction_margin`](Self::reaction_margin) with the offset `to` = centre − `positions[i]`
    /// (m) and its length `dist` = |to| (m, `to.norm()`) at hand, as a barrier source has them
    /// after filtering its candidates: the same value, bit for bit.
    #[inline(always)]
    pub fn reaction_margin_towards(&self, i: usize, to: Vector2<f64>, dist: f64) -> f64 {
        let e = &self.envelopes[i];
        if e.u_max <= 0.0 {
            return 0.0;
        }
        self.marine_reaction_margin(e, i, to, dist)
    }

    /// [`reaction_margin`](Self::reaction_margin) of a vehicle with a lag (`e.u_max > 0`),
    /// towards `to` (m, from the vehicle) of length `n`. Always inlined: out of line it cost
    /// `medium` 6-10 % instructions under callgrind (the compiler's choice moved with the
    /// plan's size).
    #[inline(always)]
    fn marine_reaction_margin(
        &self,
        e: &ReactionEnvelope,
        i: usize,
        to: Vector2<f64>,
        n: f64,
    ) -> f64 {
        let approach = if n > 0.0 {
            (self.velocities[i].dot(&to) / n).max(0.0)
        } else {
            self.velocities[i].norm()
        };
        // Moving away (or not at all): the envelope at speed 0, its first sample, exactly what
        // `at(0, dt)` gives, without the look-up (half the pairs of a formation); a NaN speed
        // still goes to `at`.
        let reaction = if approach <= 0.0 {
            e.samples[0]
        } else {
            self.reaction_at(e, i, approach)
        };
        reaction + self.current_drift(e, i, to, n)
    }

    /// Vehicle `i`'s reaction (m) at `approach` (m/s), its speed towards what it avoids: the
    /// envelope there, plus the way it makes at that speed while it turns to brake
    /// ([`brake_turn_times`](Self::brake_turn_times): a vehicle sliding sideways cannot brake
    /// until its heading's line is on its motion). The sum is held to the envelope's reaction
    /// at full speed (the candidate lists' reach, [`max_reaction_margin`](
    /// Self::max_reaction_margin)) unless the envelope alone is above it.
    ///
    /// Measured on 864 runs of a lone marine vehicle sent at a straight, a slanted and a round
    /// obstacle with its target behind (four presets, barrier gains 0.5 to 2, tie-break ratios
    /// 0.1 and 0.3, four starting headings): the largest cut into a safety distance fell from
    /// 0.252 m to 0.008 m with this term and the tie-break's motion hint
    /// ([`towfleet_task::Stack::set_motion`]); 0.018 m with the hint alone, 0.14 m with the
    /// term alone (the term then with the exact angle, `atan2`).
    #[inline(always)]
    fn reaction_at(&self, e: &ReactionEnvelope, i: usize, approach: f64) -> f64 {
        let at = e.at(approach, self.dt);
        let full = e.max(self.dt);
        let cap = if at > full { at } else { full };
        // Comparisons rather than `f64::min`/`max` (their NaN handling cost `medium` 3 %
        // instructions): `at` is a number (`at` maps a NaN speed to u_max), so a NaN sum (a
        // NaN approach) gives the cap.
        let with_turn = at + approach * self.brake_turn_times[i];
        if with_turn < cap { with_turn } else { cap }
    }

    /// The drift a current adds to vehicle `i`'s reaction towards `to` (m, from the vehicle;
    /// `n` its length): the current's component along `to` (its speed when `n` is 0; nothing
    /// when it flows away) times how long the current carries it, plus one step. The
    /// envelopes are measured in still water, where the vehicle stops relative to the water and
    /// the ground alike; in a current it stops relative to the water, carried by the current
    /// meanwhile (the envelope's longest reaction time per unit speed,
    /// [`ReactionEnvelope::drift_time`]), and holds its ground only once it has turned to face
    /// the current and made way against it ([`ReactionEnvelope::hold_time`] from its heading):
    /// the longer of the two. 0 in still water, and for kinematic vehicles (which follow their
    /// command over ground within the step). The current is the simulation's own: the planner
    /// is taken to know it (measured, or as the guidance's observer estimates it, within 2 %
    /// after its transient: `crates/dynamics/tests/current.rs`).
    #[inline]
    pub fn current_drift(&self, e: &ReactionEnvelope, i: usize, to: Vector2<f64>, n: f64) -> f64 {
        if self.current_bound <= 0.0 || e.u_max <= 0.0 {
            return 0.0;
        }
        self.flow_drift(e, i, to, n, self.current)
    }

    /// [`current_drift`](Self::current_drift) for a flow `flow` (m/s) relative to what the
    /// vehicle avoids: the current, or for an obstacle moving at v_o the current less v_o
    /// (in the obstacle's frame the water, and the vehicle at rest in it, come at it at
    /// V_c − v_o). Out of line: in still water it is never called, and inlined it kept the
    /// compiler from inlining the reaction margin into the barrier loops (`medium` +15 %
    /// instructions under callgrind).
    #[inline(never)]
    fn flow_drift(
        &self,
        e: &ReactionEnvelope,
        i: usize,
        to: Vector2<f64>,
        n: f64,
        flow: Vector2<f64>,
    ) -> f64 {
        let towards = if n > 0.0 {
            (flow.dot(&to) / n).max(0.0)
        } else {
            flow.norm()
        };
        if towards.is_nan() || towards <= 0.0 {
            return 0.0;
        }
        let carried = e.drift_time().max(e.hold_time(self.headings[i], flow));
        towards * (carried + self.dt)
    }

    /// As [`reaction_margin`](Self::reaction_margin), towards a point at `centre` (m) moving at
    /// `velocity` (m/s): the envelope at the speed at which the two close in.
    #[inline]
    pub fn reaction_margin_moving(
        &self,
        i: usize,
        centre: Vector2<f64>,
        velocity: Vector2<f64>,
    ) -> f64 {
        let e = &self.envelopes[i];
        if e.u_max <= 0.0 {
            return 0.0;
        }
        let to = centre - self.positions[i];
        let n = to.norm();
        let relative = self.velocities[i] - velocity;
        let approach = if n > 0.0 {
            (relative.dot(&to) / n).max(0.0)
        } else {
            relative.norm()
        };
        // In the obstacle's frame the vehicle is carried towards it at the flow V_c − v_o
        // until it has turned and made way ([`flow_drift`](Self::flow_drift)): an obstacle
        // meeting a stopped vehicle head-on takes the whole turn about.
        self.reaction_at(e, i, approach) + self.flow_drift(e, i, to, n, self.current - velocity)
    }

    /// Vehicle `i`'s largest yaw rate (rad/s): r_max of a marine vehicle, ∞ for a kinematic one
    /// (it turns within a step).
    #[inline]
    pub fn turn_rate(&self, i: usize) -> f64 {
        match &self.scenario.vehicles[i].model {
            VehicleModel::Marine { params, .. } => params.limits.r_max,
            VehicleModel::Kinematic(_) => f64::INFINITY,
        }
    }

    /// The largest reaction margin any vehicle can have (m) towards something fixed: its
    /// envelope at full speed, and the drift of the current's bound over the longest hold.
    pub fn max_reaction_margin(&self) -> f64 {
        self.max_reaction_margin_in(self.current_bound)
    }

    /// The largest reaction margin any vehicle can have (m) in a flow of speed at most `flow`
    /// (m/s; towards a moving obstacle, the current's bound plus the obstacle's speed): its
    /// envelope at full speed, plus the flow over the longer of the envelope's drift time and
    /// the longest hold time ([`current_drift`](Self::current_drift)), plus one step.
    pub fn max_reaction_margin_in(&self, flow: f64) -> f64 {
        self.envelopes
            .iter()
            .map(|e| {
                if e.u_max <= 0.0 {
                    0.0
                } else if flow > 0.0 {
                    let carried = e.drift_time().max(e.longest_hold_time(flow));
                    e.max(self.dt) + flow * (carried + self.dt)
                } else {
                    e.max(self.dt)
                }
            })
            .fold(0.0, f64::max)
    }

    /// What a task of vehicle `i` sees: time, position, velocity, heading.
    #[inline]
    pub fn context(&self, i: usize) -> TaskContext {
        TaskContext {
            time: self.time,
            position: self.positions[i],
            velocity: self.velocities[i],
            heading: self.headings[i],
        }
    }

    /// Vehicle `i`'s goal this step.
    #[inline]
    pub fn goal(&self, i: usize) -> Goal {
        self.mission.goal(i)
    }

    /// The leader of vehicle `i`'s team, if any.
    #[inline]
    pub fn leader_of(&self, i: usize) -> Option<usize> {
        self.mission.leader_of(i)
    }

    /// The phase of vehicle `i`'s team.
    pub fn phase(&self, i: usize) -> Phase {
        self.mission.phase_of(i)
    }
}

/// The `disc` of [`TaskOut::report_obstacle_distance`] for a shape (no disc contact).
pub(crate) const NO_DISC: u32 = u32::MAX;

/// How many contacts of bodies with discs one [`Clearance`] holds (default 4): those of one
/// chunk of vehicles in one step (the engine reads every chunk's; more in one chunk and step
/// are not recorded that step).
pub(crate) const CONTACTS_PER_CHUNK: usize = 4;

/// The (vehicle, obstacle, gap (m)) of bodies found touching a disc, at most
/// [`CONTACTS_PER_CHUNK`]: a fixed array, so that a [`Clearance`] stays `Copy` and a step
/// never allocates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Contacts {
    found: [(u32, u32, f64); CONTACTS_PER_CHUNK],
    len: u8,
}

impl Contacts {
    /// Adds one while there is room.
    fn add(&mut self, c: (u32, u32, f64)) {
        if let Some(slot) = self.found.get_mut(usize::from(self.len)) {
            *slot = c;
            self.len += 1;
        }
    }

    /// These, then `other`'s, while there is room.
    fn merge(&self, other: &Contacts) -> Contacts {
        let mut all = *self;
        for &c in other.as_slice() {
            all.add(c);
        }
        all
    }

    /// The contacts held.
    pub(crate) fn as_slice(&self) -> &[(u32, u32, f64)] {
        &self.found[..usize::from(self.len)]
    }
}

/// Smallest clearances a source measured while pushing tasks, reported to the run's metrics
/// (large scenes take their clearance metrics from these: see `Summary`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// Smallest (distance to an obstacle centre − its safety distance − the vehicle's radius),
    /// or (signed distance to a polygon's or polyline's boundary − its margin − the vehicle's
    /// radius) (m).
    pub obstacle_margin: f64,
    /// Smallest distance between a vehicle's body and an obstacle's: distance to a disc's
    /// centre − the disc's physical radius − the vehicle's radius, or signed distance to a
    /// polygon's or polyline's boundary − the vehicle's radius (m; negative: they touch).
    /// Never below `obstacle_margin` (a safety distance is at least its disc's radius, a
    /// shape's margin at least 0).
    pub obstacle_gap: f64,
    /// max(`obstacle_gap`, −[`CONTACT_TOLERANCE_M`]) (m): a disc whose margin is at or above
    /// this can neither lower the least gap nor touch the body (a margin is never above its
    /// gap), so its gap is not formed.
    pub(crate) gap_filter: f64,
    /// The bodies found touching a disc (by the disc barriers).
    pub(crate) contacts: Contacts,
    /// Smallest centre-to-centre distance between two vehicles (m).
    pub separation: f64,
    /// Smallest distance between two vehicles' bodies (centre distance − both radii) (m).
    pub gap: f64,
}

impl Default for Clearance {
    fn default() -> Self {
        Self {
            obstacle_margin: f64::INFINITY,
            obstacle_gap: f64::INFINITY,
            gap_filter: f64::INFINITY,
            contacts: Contacts::default(),
            separation: f64::INFINITY,
            gap: f64::INFINITY,
        }
    }
}

impl Clearance {
    /// Both findings (minima, so independent of the order).
    pub fn merge(self, other: Clearance) -> Clearance {
        Clearance {
            obstacle_margin: self.obstacle_margin.min(other.obstacle_margin),
            obstacle_gap: self.obstacle_gap.min(other.obstacle_gap),
            gap_filter: self.gap_filter.min(other.gap_filter),
            contacts: self.contacts.merge(&other.contacts),
            separation: self.separation.min(other.separation),
            gap: self.gap.min(other.gap),
        }
    }
}

/// Where a source puts its tasks for one vehicle: the open level of the vehicle's stack, and
/// the clearances it measured.
#[derive(Debug)]
pub struct TaskOut<'a> {
    pub(crate) stack: &'a mut Stack,
    pub(crate) clearance: &'a mut Clearance,
    /// Other vehicles reported within reach of this one (see
    /// [`report_vehicle_distance`](Self::report_vehicle_distance)).
    pub(crate) neighbours: u32,
    /// A task of this vehicle asks for a speed (a barrier with a positive reference, e.g. a
    /// moving obstacle closing in): the composition is then bounded by the vehicle's maximum
    /// speed, as among other vehicles.
    pub demands_speed: bool,
}

impl TaskOut<'_> {
    /// Adds a task to the level being filled.
    #[inline]
    pub fn push(&mut self, eval: TaskEval) {
        self.stack.push(eval);
    }

    /// Whether the composition of this vehicle's stack is bounded by its maximum speed: it has
    /// another vehicle within reach, or a task that demands a speed.
    #[inline]
    pub(crate) fn speed_bounded(&self) -> bool {
        self.neighbours > 0 || self.demands_speed
    }

    /// Reports a clearance to an obstacle, disc or shape (m; negative inside the safety
    /// distance or margin).
    #[inline]
    pub fn report_obstacle_margin(&mut self, margin: f64) {
        // `<` rather than `f64::min` (here and below): the same minima (a NaN report is
        // skipped either way; they start at ∞), without min's NaN handling in the loops.
        if margin < self.clearance.obstacle_margin {
            self.clearance.obstacle_margin = margin;
        }
    }

    /// Reports a body gap to an obstacle (m): the distance between the vehicle's body and the
    /// disc's (centre distance − both radii) or the shape's boundary (signed distance − the
    /// vehicle's radius); negative when they touch. The summary's `min_obstacle_gap_m`.
    #[inline]
    pub fn report_obstacle_gap(&mut self, gap: f64) {
        if gap < self.clearance.obstacle_gap {
            self.clearance.obstacle_gap = gap;
            self.clearance.gap_filter = gap.max(-CONTACT_TOLERANCE_M);
        }
    }

    /// [`report_obstacle_margin`](Self::report_obstacle_margin) and
    /// [`report_obstacle_gap`](Self::report_obstacle_gap) of an obstacle at (signed) distance
    /// `dist` (m) from the vehicle's centre: `safety` (m) is the safety distance (or a shape's
    /// margin) plus the vehicle's radius, `bodies()` (m) the disc's radius (0 for a shape)
    /// plus the vehicle's, `bodies() ≤ safety`; `disc` the obstacle's index ([`NO_DISC`] for a
    /// shape) and `vehicle` the vehicle's, for the contacts. The gap is formed only when it can
    /// be a new least or a contact (`Clearance::gap_filter`): with `bodies ≤ safety`,
    /// `dist − safety ≤ dist − bodies` also after rounding (both subtractions round
    /// monotonically), so a margin at or above the filter cannot lead to either.
    #[inline(always)]
    pub(crate) fn report_obstacle_distance(
        &mut self,
        dist: f64,
        safety: f64,
        bodies: impl FnOnce() -> f64,
        disc: u32,
        vehicle: usize,
    ) {
        let margin = dist - safety;
        self.report_obstacle_margin(margin);
        if margin < self.clearance.gap_filter {
            self.gap_found(dist - bodies(), disc, vehicle);
        }
    }

    /// The least gap, and a contact of `vehicle` with disc `disc` when the gap is below the
    /// tolerance.
    #[cold]
    fn gap_found(&mut self, gap: f64, disc: u32, vehicle: usize) {
        self.report_obstacle_gap(gap);
        if gap < -CONTACT_TOLERANCE_M && disc != NO_DISC {
            self.clearance.contacts.add((vehicle as u32, disc, gap));
        }
    }

    /// Reports the centre distance and body gap to another vehicle (m). A vehicle with another
    /// one within reach is planned as in a crowd: its composition is bounded by its maximum
    /// speed and uses the blocked turn ([`crate::scenario::Avoidance::crowd_turn`]).
    #[inline]
    pub fn report_vehicle_distance(&mut self, distance: f64, gap: f64) {
        self.neighbours += 1;
        if distance < self.clearance.separation {
            self.clearance.separation = distance;
        }
        if gap < self.clearance.gap {
            self.clearance.gap = gap;
        }
    }
}

/// What puts tasks into a level of a vehicle's stack at one step.
///
/// Required: [`push`](TaskSource::push). Everything else has a default; `()` is a source
/// that adds nothing. To go into a [`Scenario`]'s stack a source must also be `Clone` (every
/// simulation starts from its own copy; see [`SourceBox`]).
pub trait TaskSource: Send + Sync {
    /// A short name for reports and errors (default `"task"`).
    fn name(&self) -> &str {
        "task"
    }

    /// Called when a simulation starts, before the first step (default: nothing), and again
    /// after [`crate::Simulation::set_obstacle`] changed an obstacle between steps: it must
    /// (re)build from `world` whatever it derives from the obstacles, and a source that keeps
    /// state across steps must tolerate being initialised again. An error stops
    /// [`crate::Simulation::new`] (or is `set_obstacle`'s).
    fn init(&mut self, _world: &WorldView<'_>) -> Result<(), SimError> {
        Ok(())
    }

    /// Called once per step before any vehicle's tasks are pushed (default: nothing): the
    /// place to rebuild per-vehicle state such as candidate lists (in parallel through
    /// `world.exec` if it is large).
    fn prepare(&mut self, _world: &WorldView<'_>) {}

    /// Pushes this source's tasks for vehicle `vehicle` (whose task context is `ctx`) into
    /// `out`. Runs in parallel over vehicles; must allocate nothing after warm-up.
    fn push(&self, world: &WorldView<'_>, vehicle: usize, ctx: &TaskContext, out: &mut TaskOut<'_>);

    /// How many times this source has rebuilt per-vehicle state (candidate lists) so far
    /// (default 0); reported by benchmarks.
    fn rebuilds(&self) -> u64 {
        0
    }
}

impl TaskSource for () {
    fn name(&self) -> &str {
        "none"
    }
    fn push(&self, _: &WorldView<'_>, _: usize, _: &TaskContext, _: &mut TaskOut<'_>) {}
}

/// A [`TaskSource`] that can be cloned behind a box: every `TaskSource + Clone`.
pub trait CloneSource: TaskSource {
    /// A boxed copy.
    fn clone_box(&self) -> Box<dyn CloneSource>;
}

impl<T: TaskSource + Clone + 'static> CloneSource for T {
    fn clone_box(&self) -> Box<dyn CloneSource> {
        Box::new(self.clone())
    }
}

/// A task source in a scenario's stack: cloned for each simulation. The built-in sources are
/// held by value and dispatched statically (their `push` runs for every vehicle at every step);
/// any other source is boxed.
#[derive(Clone)]
pub struct SourceBox(Inner);

enum Inner {
    Obstacles(crate::sources::ObstacleSource),
    Separation(crate::sources::SeparationSource),
    Target(crate::sources::TargetSource),
    Formation(crate::sources::FormationSource),
    Mission(crate::sources::MissionSource),
    CommRange(crate::sources::CommRangeSource),
    Custom(Box<dyn CloneSource>),
}

impl Clone for Inner {
    fn clone(&self) -> Self {
        match self {
            Inner::Obstacles(s) => Inner::Obstacles(s.clone()),
            Inner::Separation(s) => Inner::Separation(s.clone()),
            Inner::Target(s) => Inner::Target(s.clone()),
            Inner::Formation(s) => Inner::Formation(s.clone()),
            Inner::Mission(s) => Inner::Mission(s.clone()),
            Inner::CommRange(s) => Inner::CommRange(s.clone()),
            Inner::Custom(s) => Inner::Custom(s.clone_box()),
        }
    }
}

/// Calls `$body` with `$s` bound to the source inside `$inner`, whatever its kind.
macro_rules! each {
    ($inner:expr, $s:ident => $body:expr) => {
        match $inner {
            Inner::Obstacles($s) => $body,
            Inner::Separation($s) => $body,
            Inner::Target($s) => $body,
            Inner::Formation($s) => $body,
            Inner::Mission($s) => $body,
            Inner::CommRange($s) => $body,
            Inner::Custom($s) => $body,
        }
    };
}

impl SourceBox {
    /// Boxes `source` (a built-in source is kept by value).
    pub fn new<S: TaskSource + Clone + 'static>(source: S) -> Self {
        use std::any::Any;
        let any: &dyn Any = &source;
        let inner = if let Some(s) = any.downcast_ref::<crate::sources::ObstacleSource>() {
            Inner::Obstacles(s.clone())
        } else if let Some(s) = any.downcast_ref::<crate::sources::SeparationSource>() {
            Inner::Separation(s.clone())
        } else if let Some(s) = any.downcast_ref::<crate::sources::TargetSource>() {
            Inner::Target(s.clone())
        } else if let Some(s) = any.downcast_ref::<crate::sources::FormationSource>() {
            Inner::Formation(s.clone())
        } else if let Some(s) = any.downcast_ref::<crate::sources::MissionSource>() {
            Inner::Mission(s.clone())
        } else if let Some(s) = any.downcast_ref::<crate::sources::CommRangeSource>() {
            Inner::CommRange(s.clone())
        } else {
            Inner::Custom(Box::new(source))
        };
        SourceBox(inner)
    }

    /// The source.
    pub fn get(&self) -> &dyn TaskSource {
        match &self.0 {
            Inner::Obstacles(s) => s,
            Inner::Separation(s) => s,
            Inner::Target(s) => s,
            Inner::Formation(s) => s,
            Inner::Mission(s) => s,
            Inner::CommRange(s) => s,
            Inner::Custom(s) => &**s,
        }
    }

    /// The source, mutably.
    pub fn get_mut(&mut self) -> &mut dyn TaskSource {
        match &mut self.0 {
            Inner::Obstacles(s) => s,
            Inner::Separation(s) => s,
            Inner::Target(s) => s,
            Inner::Formation(s) => s,
            Inner::Mission(s) => s,
            Inner::CommRange(s) => s,
            Inner::Custom(s) => &mut **s,
        }
    }

    /// The built-in default stack's sources, `(obstacles + separation) / mission`, if
    /// `levels` is exactly that stack: the planner then calls them directly, without the
    /// per-vehicle walk over levels and the dispatch on each source's kind.
    pub(crate) fn default_stack(
        levels: &[Vec<SourceBox>],
    ) -> Option<(
        &crate::sources::ObstacleSource,
        &crate::sources::SeparationSource,
        &crate::sources::MissionSource,
    )> {
        match levels {
            [safety, mission] => match (safety.as_slice(), mission.as_slice()) {
                (
                    [
                        SourceBox(Inner::Obstacles(o)),
                        SourceBox(Inner::Separation(s)),
                    ],
                    [SourceBox(Inner::Mission(m))],
                ) => Some((o, s, m)),
                _ => None,
            },
            _ => None,
        }
    }

    /// The built-in obstacle source, if this is one (for the crate's tests).
    #[cfg(test)]
    pub(crate) fn as_obstacles(&self) -> Option<&crate::sources::ObstacleSource> {
        match &self.0 {
            Inner::Obstacles(s) => Some(s),
            _ => None,
        }
    }

    /// [`TaskSource::push`] of the source, statically dispatched for the built-ins.
    #[inline]
    pub fn push(
        &self,
        world: &WorldView<'_>,
        vehicle: usize,
        ctx: &TaskContext,
        out: &mut TaskOut<'_>,
    ) {
        each!(&self.0, s => s.push(world, vehicle, ctx, out))
    }
}

impl core::fmt::Debug for SourceBox {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "SourceBox({})", self.get().name())
    }
}
