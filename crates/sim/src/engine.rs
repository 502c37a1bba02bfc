//! The simulation loop, in named stages (each a method of [`Simulation`]):
//!
//! 1. [`feedback`](Simulation::step): the graph layer's uᵢ = −Σₖ dᵢₖψₖ(zₖ) (eq. 25-27) in one
//!    O(N + ℓ) pass;
//! 2. *prepare*: the mission gives every vehicle its goal (Fig. 6: v(t) = 0 while forming, the
//!    leader's velocity once moving), and every task source prepares (rebuilds its candidate
//!    lists when they are stale);
//! 3. *plan*: for each vehicle, in parallel, every source of every level pushes its tasks into
//!    the vehicle's stack, which is composed ([`towfleet_task::Composer`]) into a desired
//!    planar velocity;
//! 4. *integrate*: the vehicle layer tracks the desired velocity for one step (eq. 1-2), in
//!    parallel;
//! 5. *observe*: link errors, the mission's update (phases, arrivals), the metrics and the
//!    recording.
//!
//! [`Simulation`] owns every buffer; after a warm-up of a few steps (buffers reaching their
//! working size) a step allocates nothing (`tests/no_alloc.rs` proves it with a counting
//! allocator). The result is a pure function of the scenario: same scenario, bit-identical
//! trajectory and metrics, whatever the thread count.

use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Instant;

use nalgebra::Vector2;
use towfleet_dynamics::{
    BATCH_LANES, Current, Integrator, ReactionEnvelope, Vehicle, VehicleModel,
};
use towfleet_graph::{Formation, Graph, TargetPotential};
use towfleet_task::{ComposeOptions, Composer, SlackCheck, SlackOutcome, Stack, TaskContext};

use crate::SimError;
use crate::metrics::{CompositionStats, Metrics};
use crate::mission::{MissionState, Phase};
use crate::mix::{Mix, MixCounters};
use crate::record::{
    ObstacleInfo, Recording, RunOutput, Sample, SceneInfo, ShapeInfo, VehicleInfo,
};
use crate::scenario::Scenario;
use crate::source::{Clearance, Contacts, Exec, Motion, SourceBox, TaskOut, TaskSource, WorldView};
use crate::tow::Tow;

/// Scenes with fewer vehicles than this are stepped on one thread (default 512): below, the
/// cost of forking each step's work to the pool exceeds the work. [`ThreadPlan`] caps the
/// threads further, at one per [`VEHICLES_PER_THREAD`] vehicles rounded up, unless they are
/// forced ([`Simulation::with_exact_threads`]).
pub const PARALLEL_MIN_VEHICLES: usize = 512;

/// The Verlet skin s of the candidate lists is the distance a vehicle covers in this many
/// steps (default 4) at [`SPEED_BOUND_FACTOR`] times its speed cap plus the current's bound.
/// The lists are rebuilt as soon as they may be stale, whatever the speeds, so the skin sets
/// only how often that happens.
const SKIN_STEPS: f64 = 4.0;

/// Margin on a vehicle's speed cap in the skin (default 2): a marine vehicle's speed over
/// ground can exceed its surge limit by its sway and in transients.
const SPEED_BOUND_FACTOR: f64 = 2.0;

/// Steps between progress callbacks in [`Simulation::run`] (default 16).
const PROGRESS_BATCH: u64 = 16;

/// Chunks of vehicles per stepping thread (default 8), for load balance.
const CHUNKS_PER_THREAD: usize = 8;

/// Initial capacity of a vehicle's task stack (tasks, default 32); it grows, once, if a
/// vehicle ever has more tasks.
const STACK_CAPACITY: usize = 32;

/// Initial capacity of a vehicle's stack in levels (default 8).
const LEVEL_CAPACITY: usize = 8;

/// Estimated work of one step (instructions, default 3·10⁶) from which a simulation with a
/// worker pool runs the step on it; a lighter step runs on the calling thread, whose result is
/// the same bit for bit. The estimate, made before every step from the scene and the last
/// step's stacks: [`KINEMATIC_STEP_WORK`] or [`MARINE_STEP_WORK`] per vehicle plus
/// [`TASK_WORK`] per task composed. Measured on this project's 2-core host (`towfleet bench
/// --workload large --vehicles N`, two threads against one in interleaved pairs): the fork and
/// join of the step's five parallel passes outweighed splitting the work up to about
/// 1,500 kinematic vehicles (2.2·10⁶ instructions then), and two threads were faster from
/// 2,000 (3.0·10⁶). The fork-join cost is a time, so the threshold is one of work: since
/// session 12's cheaper step (1,280 instructions per `large` vehicle-step, not 1,500) it is
/// about 2,300 `large` vehicles. [`Simulation::with_exact_threads`] always runs on its pool.
pub const PARALLEL_MIN_WORK: f64 = 3.0e6;

/// A simulation whose steps run on its pool keeps them there while their estimated work stays
/// above this fraction of [`PARALLEL_MIN_WORK`] (default 0.5, dimensionless): a run whose work
/// hovers about the threshold does not switch between the pool and one thread. Switching
/// costs more than either: measured in session 13 (`towfleet bench --workload large
/// --vehicles 2000`, two threads against one in interleaved pairs, each `--repeat 5`), with
/// 0.8 the run went to the pool in 22 % of its steps and ran at 0.85-0.93 of one thread's
/// speed, where every step on the pool ran at 1.14 (medians of 8 and 12 pairs; the control,
/// one thread against one, 0.95). A step on the pool was about as fast as on one thread from
/// 1,000 to 1,500 vehicles (medians 1.02 and 1.01), about 1.5·10⁶ instructions of estimated
/// work at 1,200: the smallest work a run stays on the pool for.
pub const PARALLEL_HYSTERESIS: f64 = 0.5;

/// A kinematic vehicle-step's instructions beyond its tasks (default 60): the fit of the
/// bench workloads' callgrind counts per vehicle-step against their tasks per vehicle-step
/// (session 12: `cruise` 786 at 1.10 tasks, `large` 1,280 at 1.85), the step batched four
/// vehicles to an AVX register. Nearly all of a kinematic vehicle's work is its tasks'.
pub const KINEMATIC_STEP_WORK: f64 = 60.0;

/// A marine vehicle-step's instructions beyond its tasks (default 600; `cruise-marine`: 1,674
/// at 1.61 tasks, 1,674 − 660 × 1.61 ≈ 610): the guidance, the current observer and four RK4
/// stages, batched four vehicles to an AVX register (`Vehicle::step_all_over_ground`; about
/// 1,150 one by one, where the CPU has no AVX).
pub const MARINE_STEP_WORK: f64 = 600.0;

/// Instructions per task composed (default 660), the slope of the same fit.
pub const TASK_WORK: f64 = 660.0;

/// Vehicles per stepping thread (default 512): a scene of N vehicles runs on at most
/// ⌈N / 512⌉ threads (1 up to 512 vehicles, 2 up to 1,024, ...). More threads fork each step's
/// work into pieces too small to pay for the fork (600 vehicles on 600 threads ran 90 times
/// slower than on 2). Rounded up, not down: 1,000 crossing vehicles (`bench` `crowd`) step
/// 1.75 times faster on 2 threads than on 1.
pub const VEHICLES_PER_THREAD: usize = 512;

/// Why a [`ThreadPlan`] uses fewer threads than were asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ThreadCap {
    /// More threads were asked for than the machine runs in parallel
    /// (`std::thread::available_parallelism`).
    Parallelism,
    /// More threads were asked for than the scene has vehicles for: one thread per
    /// [`VEHICLES_PER_THREAD`] vehicles at most, rounded up.
    Vehicles,
}

impl std::fmt::Display for ThreadCap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ThreadCap::Parallelism => f.write_str("the machine's parallelism"),
            ThreadCap::Vehicles => {
                write!(
                    f,
                    "one thread per {VEHICLES_PER_THREAD} vehicles, rounded up"
                )
            }
        }
    }
}

/// How many stepping threads a scenario runs on, and why: `numerics.threads` (0: the machine's
/// parallelism) capped at the machine's parallelism and at ⌈N / [`VEHICLES_PER_THREAD`]⌉ (at
/// least 1) for N vehicles. [`Simulation::new`] follows it; [`Simulation::with_exact_threads`] does not.
///
/// # Example
///
/// ```
/// use towfleet_sim::{ThreadCap, ThreadPlan};
/// // 600 vehicles asked to run on 600 threads of an 8-core machine: two threads.
/// let plan = ThreadPlan::for_counts(600, 600, 8);
/// assert_eq!((plan.requested, plan.used, plan.cap), (600, 2, Some(ThreadCap::Vehicles)));
/// // 300 vehicles on 2 threads: one.
/// assert_eq!(ThreadPlan::for_counts(2, 300, 8).used, 1);
/// // 10,000 vehicles on 5,000 threads of the same machine: two.
/// let plan = ThreadPlan::for_counts(5000, 10_000, 2);
/// assert_eq!((plan.used, plan.cap), (2, Some(ThreadCap::Parallelism)));
/// // 0 asks for the machine's parallelism, which is not a cap to warn about.
/// assert_eq!(ThreadPlan::for_counts(0, 10_000, 2).cap, None);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ThreadPlan {
    /// Threads asked for (`numerics.threads`; 0: the machine's parallelism).
    pub requested: usize,
    /// Threads the simulation steps on (at least 1).
    pub used: usize,
    /// The cap that made `used` smaller than a non-zero `requested`, or `None` when nothing was
    /// cut (`requested` 0 is not reported: the default follows the machine and the scene).
    pub cap: Option<ThreadCap>,
}

impl ThreadPlan {
    /// The plan of `scenario` on this machine.
    pub fn new(scenario: &Scenario) -> Self {
        let parallelism = std::thread::available_parallelism().map_or(1, |p| p.get());
        Self::for_counts(
            scenario.numerics.threads,
            scenario.vehicles.len(),
            parallelism,
        )
    }

    /// The plan for `requested` threads (0: `parallelism`) and `vehicles` vehicles on a machine
    /// that runs `parallelism` threads at once.
    pub fn for_counts(requested: usize, vehicles: usize, parallelism: usize) -> Self {
        let parallelism = parallelism.max(1);
        let by_vehicles = vehicles.div_ceil(VEHICLES_PER_THREAD).max(1);
        let wanted = if requested == 0 {
            parallelism
        } else {
            requested
        };
        let used = wanted.min(parallelism).min(by_vehicles);
        let cap = if by_vehicles < parallelism {
            ThreadCap::Vehicles
        } else {
            ThreadCap::Parallelism
        };
        Self {
            requested,
            used,
            cap: (requested != 0 && used < requested).then_some(cap),
        }
    }
}

impl std::fmt::Display for ThreadPlan {
    /// `600 threads asked for, 2 used (capped at one thread per 512 vehicles)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} threads asked for, {} used",
            self.requested, self.used
        )?;
        if let Some(cap) = self.cap {
            write!(f, " (capped at {cap})")?;
        }
        Ok(())
    }
}

/// Most threads [`Simulation::with_exact_threads`] accepts (default 256).
pub const MAX_EXACT_THREADS: usize = 256;

/// Per-thread scratch of the planning pass, reused every step: one vehicle's stack and the
/// composer's buffers. Aligned to 128 bytes so that two threads' planners never share a cache
/// line (their `Vec` lengths change on every push; sharing a line made two threads slower
/// than one).
#[derive(Clone, Debug)]
#[repr(align(128))]
struct Planner {
    stack: Stack,
    composer: Composer,
    /// What this thread's stacks were made of ([`Simulation::mix`]), counted while
    /// `track_mix`.
    mix: MixCounters,
    track_mix: bool,
    /// Tasks composed since the engine last took the count (for [`PARALLEL_MIN_WORK`]).
    tasks: usize,
    /// The bodies the disc barriers found touching a disc in this planner's chunk at the last
    /// step, for the metrics of scenes too large for their exact pass.
    contacts: Contacts,
}

impl Planner {
    fn new(sources: usize) -> Self {
        Self {
            stack: Stack::with_capacity(STACK_CAPACITY, LEVEL_CAPACITY),
            composer: Composer::with_capacity(STACK_CAPACITY, LEVEL_CAPACITY),
            mix: MixCounters::new(sources),
            track_mix: false,
            tasks: 0,
            contacts: Contacts::default(),
        }
    }

    /// Plans vehicles `first..first + out.len()`: every source of every level pushes its tasks,
    /// the stack is composed. Returns the clearances the sources measured.
    fn plan(
        &mut self,
        world: &WorldView<'_>,
        levels: &[Vec<SourceBox>],
        first: usize,
        out: &mut [Vector2<f64>],
        stats: &mut [CompositionStats],
    ) -> Clearance {
        // Compiled twice: in still water the loop has no trace of the current's speed disc
        // (one loop for both cost `large` 1 % more instructions under callgrind).
        if world.current.x != 0.0 || world.current.y != 0.0 {
            self.plan_in::<true>(world, levels, first, out, stats)
        } else {
            self.plan_in::<false>(world, levels, first, out, stats)
        }
    }

    /// [`plan`](Self::plan), `FLOWING` when there is a current.
    #[inline(always)]
    fn plan_in<const FLOWING: bool>(
        &mut self,
        world: &WorldView<'_>,
        levels: &[Vec<SourceBox>],
        first: usize,
        out: &mut [Vector2<f64>],
        stats: &mut [CompositionStats],
    ) -> Clearance {
        let avoidance = &world.scenario.avoidance;
        let opts = &avoidance.compose;
        let crowd = ComposeOptions {
            blocked_turn: avoidance.crowd_turn,
            ..*opts
        };
        let mut clearance = Clearance::default();
        let track = self.track_mix;
        // The default stack, its sources called directly (the same pushes in the same order).
        let default = if track {
            None
        } else {
            SourceBox::default_stack(levels)
        };
        // The current this step integrates with (m/s).
        let current = world.current;
        for (r, (o, st)) in out.iter_mut().zip(stats.iter_mut()).enumerate() {
            let i = first + r;
            let ctx = world.context(i);
            // A kinematic vehicle in a current is commanded v_d − V_c through the water,
            // within its speed cap: the ground velocities it can fly are the disc
            // |v − V_c| ≤ speed_max, which its composition then keeps within (barriers kept
            // for a ground velocity its cap would bend are not kept). In still water the disc
            // is the plain speed bound, applied only where scaling could break a barrier.
            let water =
                FLOWING && matches!(world.scenario.vehicles[i].model, VehicleModel::Kinematic(_));
            self.stack.clear();
            let mut sink = TaskOut {
                stack: &mut self.stack,
                clearance: &mut clearance,
                neighbours: 0,
                demands_speed: false,
            };
            // Whether the closed forms were tried already, none applying.
            let mut general = false;
            if let Some((obstacles, separation, mission)) = default {
                // The vehicle's own velocity task first, so that the composer's closed forms
                // (no barrier active, every active one slack, or one binding and the others
                // clear) can be tried over the barriers once they are pushed ([`SlackCheck`]),
                // and the stack put in priority order and composed only when none applies.
                let own = mission.task(world, i, &ctx);
                obstacles.push(world, i, &ctx, &mut sink);
                separation.push(world, i, &ctx, &mut sink);
                if let Some(check) = SlackCheck::new(&own, opts) {
                    // The two commonest answers inline, under the bound the composition below
                    // would have (see there; the unbounded call compiled apart, its bound a
                    // constant); the third closed form, and which path composes the stack
                    // when none applies, out of line.
                    let bounded = sink.speed_bounded();
                    let evals = sink.stack.evals();
                    let closed = if water {
                        check.over_disc(evals, current, world.max_speeds[i])
                    } else if bounded {
                        check.over(evals, world.max_speeds[i])
                    } else {
                        check.over(evals, f64::INFINITY)
                    };
                    if let Some(c) = closed {
                        *o = c.velocity;
                        self.tasks += sink.stack.len() + 1;
                        st.record(&c);
                        continue;
                    }
                    let (centre, bound) = if water {
                        (current, world.max_speeds[i])
                    } else if bounded {
                        (Vector2::zeros(), world.max_speeds[i])
                    } else {
                        (Vector2::zeros(), f64::INFINITY)
                    };
                    let motion = motion_hint(world, i, &ctx);
                    let with = if bounded { &crowd } else { opts };
                    match check.compose_over(sink.stack.evals(), centre, bound, motion, with) {
                        SlackOutcome::Composed(c) => {
                            *o = c.velocity;
                            self.tasks += sink.stack.len() + 1;
                            st.record(&c);
                            continue;
                        }
                        SlackOutcome::General => general = true,
                        SlackOutcome::Stack => {}
                    }
                }
                // The stack in priority order: the barriers' level, then the own task's.
                sink.stack.end_level();
                sink.stack.push(own);
                sink.stack.end_level();
            } else {
                let mut k = 0;
                for level in levels {
                    for s in level {
                        s.push(world, i, &ctx, &mut sink);
                        if track {
                            self.mix.end_source(k, sink.stack.len());
                            k += 1;
                        }
                    }
                    sink.stack.end_level();
                }
            }
            let crowded = sink.neighbours > 0;
            // Alone, no speed bound on the composition: the vehicle caps its speed itself,
            // scaling the velocity, which keeps every barrier that allows an approach (ρ ≤ 0).
            // Among other vehicles a reciprocal barrier may demand a speed (ρ > 0), and so may
            // a moving obstacle closing in, which scaling could break: the composition then
            // keeps within the vehicle's maximum speed.
            let bounded = sink.speed_bounded();
            // A vehicle with a lag keeps going round a centre the way it goes (the tie-break's
            // motion hint, `Stack::set_motion`): told to slide one way and then the other, it
            // turns neither. A kinematic vehicle takes the stateless rule. (Measured and
            // dropped: the stateless rule also for a marine vehicle with a neighbour within
            // reach. It kept 32 black-box runs of a formation in a current and of three
            // towfish in a bay safe that cut in by up to 0.085 m with the hint, but vehicles
            // side by side at a wall then chattered again and crept in without end: 0.54 m
            // inside where the hint keeps them 0.04 m outside. And the hint as the velocity through the
            // water, v − V_c: the Case 3 current sweep then had 547 successes against 587.)
            self.stack.set_motion(motion_hint(world, i, &ctx));
            if water {
                self.stack.set_speed_disc(current, world.max_speeds[i]);
            } else if bounded {
                self.stack.set_speed_bound(world.max_speeds[i]);
            }
            let opts = if bounded { &crowd } else { opts };
            // A stack none of whose closed forms applies skips their tests (made already).
            let c = if general {
                self.composer.compose_general(&self.stack, opts)
            } else {
                self.composer.compose(&self.stack, opts)
            };
            if bounded || water {
                self.stack.set_speed_bound(f64::INFINITY);
            }
            *o = c.velocity;
            self.tasks += self.stack.len();
            st.record(&c);
            if track {
                self.mix.composed(&c, crowded, self.stack.evals());
            }
        }
        self.contacts = clearance.contacts;
        clearance
    }
}

/// The tie-break's motion hint for vehicle `i` ([`Stack::set_motion`]): a marine vehicle's
/// velocity, none (0) for a kinematic one.
#[inline(always)]
fn motion_hint(world: &WorldView<'_>, i: usize, ctx: &TaskContext) -> Vector2<f64> {
    if matches!(
        world.scenario.vehicles[i].model,
        VehicleModel::Marine { .. }
    ) {
        ctx.velocity
    } else {
        Vector2::zeros()
    }
}

/// Whether `x` is finite, as `x.is_finite()`, in two instructions: x − x is 0 exactly when x
/// is finite (∞ − ∞ and NaN − NaN are NaN), where `is_finite` compiles to integer bit tests.
/// For the step's loops, on sums of several components (a finite sum means finite terms).
#[inline(always)]
#[allow(clippy::eq_op, reason = "x − x is the test: NaN unless x is finite")]
fn finite(x: f64) -> bool {
    x - x == 0.0
}

/// How a chunk of vehicles moved in one step: the largest squared displacement and the
/// displacements' bounding box (exact across chunks: maxima, minima and ors).
#[derive(Clone, Copy, Debug)]
struct Moved {
    max2: f64,
    invalid: bool,
    lo: Vector2<f64>,
    hi: Vector2<f64>,
}

impl Default for Moved {
    fn default() -> Self {
        Moved {
            max2: 0.0,
            invalid: false,
            lo: Vector2::repeat(f64::INFINITY),
            hi: Vector2::repeat(f64::NEG_INFINITY),
        }
    }
}

/// A vehicle's command for its step: for a kinematic agent its velocity through the water,
/// v_d − V_c, so that its velocity over ground is v_d (within its speed cap), as an AUV that
/// measures its ground velocity (DVL) does; the marine guidance already regulates the
/// measured velocity over ground, so it gets v_d.
#[inline(always)]
fn command(v: &Vehicle, d: &Vector2<f64>, current: Vector2<f64>) -> Vector2<f64> {
    match v.model {
        VehicleModel::Kinematic(_) => *d - current,
        VehicleModel::Marine { .. } => *d,
    }
}

/// Vehicles per group of the integrate stage's loop ([`step_grouped`]; default 32, eight
/// batches of [`BATCH_LANES`]): a group is stepped, then its bookkeeping done, while its
/// vehicles are still in the L1 cache (about 17 KB of `Vehicle`s). Against groups of one
/// batch the loop's per-group work is paid once per eight batches: `large` 3,629 → 3,540 M
/// instructions under callgrind, and its 1,000-vehicle run about 2 % faster in wall time
/// (paired runs); 128 saves another 0.3 % of instructions with four times the data between
/// the two passes.
const STEP_GROUP: usize = 8 * BATCH_LANES;

/// The integrate stage's loop over a chunk, in groups of [`STEP_GROUP`] vehicles, whose
/// kinematic steps, and marine steps integrated by RK4, run side by side in SIMD lanes
/// ([`Vehicle::step_all_over_ground`], bit for bit the one-by-one steps). Returns what the
/// plain loop returns: the first vehicle whose state became non-finite, and how the chunk moved.
#[inline(never)]
#[allow(
    clippy::too_many_arguments,
    reason = "the integrate stage's chunk, its arrays split by field, and the step's constants"
)]
fn step_grouped(
    vehicles: &mut [Vehicle],
    desired: &[Vector2<f64>],
    positions: &mut [Vector2<f64>],
    velocities: &mut [Vector2<f64>],
    headings: &mut [f64],
    current: Vector2<f64>,
    dt: f64,
    integrator: Integrator,
) -> (Option<usize>, Moved) {
    let mut bad = None;
    let mut moved = Moved::default();
    // In still water (the current exactly +0) every command is the desired velocity itself:
    // v_d − (+0) is v_d bit for bit, −0 and NaN included.
    let still = current.x.to_bits() == 0 && current.y.to_bits() == 0;
    // The commands through the water (m/s) of a group, in a current only. (Zeroed once per
    // call: an `Option` of it, or zeroing it per group in a current only, ran `case3` 3-6 %
    // slower in wall time, whatever the instruction counts, measured.)
    let mut through_water = [Vector2::zeros(); STEP_GROUP];
    for (g, ((((vs, ds), ps), ws), hs)) in vehicles
        .chunks_mut(STEP_GROUP)
        .zip(desired.chunks(STEP_GROUP))
        .zip(positions.chunks_mut(STEP_GROUP))
        .zip(velocities.chunks_mut(STEP_GROUP))
        .zip(headings.chunks_mut(STEP_GROUP))
        .enumerate()
    {
        let commands: &[Vector2<f64>] = if still {
            ds
        } else {
            for ((c, v), d) in through_water.iter_mut().zip(vs.iter()).zip(ds) {
                *c = command(v, d, current);
            }
            &through_water[..vs.len()]
        };
        Vehicle::step_all_over_ground(vs, commands, current, dt, integrator, ws);
        for (k, ((v, p), h)) in vs.iter().zip(ps.iter_mut()).zip(hs.iter_mut()).enumerate() {
            after_step(g * STEP_GROUP + k, v, p, h, &mut moved, &mut bad);
        }
    }
    (bad, moved)
}

/// The integrate stage's bookkeeping after vehicle `k`'s step: its displacement into `moved`,
/// its position `p` and heading `h` refreshed, and `k` kept in `bad` if its state is the first
/// to turn non-finite.
#[inline(always)]
fn after_step(
    k: usize,
    v: &Vehicle,
    p: &mut Vector2<f64>,
    h: &mut f64,
    moved: &mut Moved,
    bad: &mut Option<usize>,
) {
    let q = v.position();
    let d = q - *p;
    *p = q;
    *h = v.state.eta.z;
    // One test for the common case: a finite displacement means finite old and new positions
    // (an infinite or NaN end gives a non-finite difference), so a finite sum of it and the
    // state's other four components means a finite displacement and state; else each is
    // looked at (`Moved::add` and `Vehicle::is_finite`, as they would have been).
    let (e, n) = (&v.state.eta, &v.state.nu);
    if finite(d.x + d.y + e.z + n.x + n.y + n.z) {
        moved.add_finite(d);
        return;
    }
    moved.add(d);
    if bad.is_none() && !v.is_finite() {
        *bad = Some(k);
    }
}

impl Moved {
    #[inline]
    fn add(&mut self, d: Vector2<f64>) {
        // A finite sum means finite components (one test, see `finite`); else each is looked at.
        if finite(d.x + d.y) || (d.x.is_finite() && d.y.is_finite()) {
            self.add_finite(d);
        } else {
            self.invalid = true;
        }
    }

    /// [`Moved::add`] of a displacement known to be finite.
    #[inline(always)]
    fn add_finite(&mut self, d: Vector2<f64>) {
        // Comparisons rather than `f64::max`/`min` (finite values here: the same results, but
        // for the sign of a zero corner, which no length of the box sees).
        let n2 = d.norm_squared();
        if n2 > self.max2 {
            self.max2 = n2;
        }
        for k in 0..2 {
            if d[k] < self.lo[k] {
                self.lo[k] = d[k];
            }
            if d[k] > self.hi[k] {
                self.hi[k] = d[k];
            }
        }
    }

    fn or(self, o: Moved) -> Moved {
        Moved {
            max2: self.max2.max(o.max2),
            invalid: self.invalid | o.invalid,
            lo: self.lo.inf(&o.lo),
            hi: self.hi.sup(&o.hi),
        }
    }

    fn motion(&self) -> Motion {
        if self.invalid {
            return Motion {
                max_step: f64::NAN,
                relative_step: f64::NAN,
            };
        }
        Motion {
            max_step: self.max2.sqrt(),
            relative_step: if self.lo.x <= self.hi.x {
                (self.hi - self.lo).norm()
            } else {
                0.0
            },
        }
    }
}

/// The state every stage reads: compact per-vehicle arrays, refreshed after each integration.
#[derive(Clone, Debug)]
struct State {
    positions: Vec<Vector2<f64>>,
    velocities: Vec<Vector2<f64>>,
    headings: Vec<f64>,
    max_speeds: Vec<f64>,
    radii: Vec<f64>,
    /// Each vehicle's reaction envelope (none for kinematic vehicles, or with
    /// `avoidance.reaction_margin` off).
    envelopes: Vec<ReactionEnvelope>,
    /// Each vehicle's [`Vehicle::brake_turn_time`] for this step's plan (s; 0 but for the
    /// vehicles in `lagged`).
    brake_turns: Vec<f64>,
    /// The vehicles with a reaction envelope (`u_max > 0`), whose `brake_turns` are refreshed
    /// before each plan.
    lagged: Vec<usize>,
    /// The formation feedback uᵢ of this step.
    feedback: Vec<Vector2<f64>>,
    /// A bound on the current's speed (m/s): [`WorldView::current_bound`].
    current_bound: f64,
    /// Every obstacle's centre (m) and velocity (m/s) now, scenario order.
    obstacle_centres: Vec<Vector2<f64>>,
    obstacle_velocities: Vec<Vector2<f64>>,
    /// The moving obstacles' indices (the others keep their centre).
    moving: Vec<usize>,
}

impl State {
    /// The moving obstacles' centres at time `t` (s) and their velocities over the step to
    /// `t + dt` ([`crate::scenario::Obstacle::step_state`]).
    fn move_obstacles(&mut self, obstacles: &[crate::scenario::Obstacle], t: f64, dt: f64) {
        for &k in &self.moving {
            let (c, v) = obstacles[k].step_state(t, dt);
            self.obstacle_centres[k] = c;
            self.obstacle_velocities[k] = v;
        }
    }
}

/// Each vehicle's reaction envelope: [`ReactionEnvelope::of`] its model (a table for the
/// presets; a model met twice is measured once), or none with `avoidance.reaction_margin` off.
fn envelopes(scenario: &Scenario) -> Vec<ReactionEnvelope> {
    let mut seen: Vec<(VehicleModel, ReactionEnvelope)> = Vec::new();
    scenario
        .vehicles
        .iter()
        .map(|v| {
            if !scenario.avoidance.reaction_margin {
                return ReactionEnvelope::NONE;
            }
            if let Some((_, e)) = seen.iter().find(|(m, _)| *m == v.model) {
                return *e;
            }
            let e = ReactionEnvelope::of(&v.model);
            seen.push((v.model, e));
            e
        })
        .collect()
}

/// The worker pool when this step runs on it (see [`PARALLEL_MIN_WORK`]), borrowing only the
/// two fields (a method would borrow the whole simulation).
macro_rules! pool_now {
    ($s:expr) => {
        if $s.parallel {
            $s.pool.as_deref()
        } else {
            None
        }
    };
}

/// The read-only view of the world of `$s` (a `&Simulation` or `&mut Simulation`), borrowing
/// its fields one by one so that the sources can be borrowed mutably beside it.
macro_rules! world {
    ($s:expr) => {
        WorldView {
            time: $s.time,
            dt: $s.scenario.numerics.dt,
            step: $s.steps,
            scenario: &$s.scenario,
            positions: &$s.state.positions,
            velocities: &$s.state.velocities,
            headings: &$s.state.headings,
            max_speeds: &$s.state.max_speeds,
            radii: &$s.state.radii,
            envelopes: &$s.state.envelopes,
            brake_turn_times: &$s.state.brake_turns,
            current_bound: $s.state.current_bound,
            current: $s.current_now,
            obstacle_centres: &$s.state.obstacle_centres,
            obstacle_velocities: &$s.state.obstacle_velocities,
            tether: $s.tow.as_ref().map(|t| t.tether(t.spec().towfish)),
            graph: $s.graph.as_ref(),
            formation_feedback: &$s.state.feedback,
            potential: $s.potential.as_ref(),
            mission: &$s.mission,
            skin: $s.skin,
            motion: $s.motion,
            exec: Exec {
                pool: pool_now!($s),
                chunks: $s.planners.len(),
            },
        }
    };
}

/// A running simulation. Build with [`Simulation::new`], advance with [`Simulation::step`] or
/// run to the end with [`Simulation::run`]. Reuse is cheap; every buffer lives here.
#[derive(Clone)]
pub struct Simulation {
    scenario: Scenario,
    vehicles: Vec<Vehicle>,
    graph: Option<Graph>,
    potential: Option<TargetPotential<2>>,
    /// (tail, head) of every formation link, for per-link loops over chunks.
    link_ends: Vec<(usize, usize)>,
    /// Every link's squared error (m²).
    link_errors: Vec<f64>,
    /// Each vehicle's largest incident link error (m), from `link_errors`.
    vehicle_link_errors: Vec<f64>,
    state: State,
    desired: Vec<Vector2<f64>>,
    stats: Vec<CompositionStats>,
    mission: MissionState,
    /// The stack's sources, level by level: this simulation's own copies, with their state.
    levels: Vec<Vec<SourceBox>>,
    /// The Verlet skin s of the candidate lists (m), see [`SKIN_STEPS`].
    skin: f64,
    /// How the vehicles moved during the last step.
    motion: Motion,
    planners: Vec<Planner>,
    /// The worker pool for scenes of [`PARALLEL_MIN_VEHICLES`] or more vehicles, built once.
    pool: Option<Arc<rayon::ThreadPool>>,
    /// Whether this step runs on the pool (see [`PARALLEL_MIN_WORK`]).
    parallel: bool,
    /// The estimated work from which a step runs on the pool (instructions; see
    /// [`Simulation::set_parallel_min_work`]).
    min_work: f64,
    /// The last step's estimated work (instructions).
    work: f64,
    /// The vehicles' share of a step's estimated work (instructions, [`KINEMATIC_STEP_WORK`]
    /// and [`MARINE_STEP_WORK`] summed).
    vehicle_work: f64,
    /// Tasks composed in the last step (every vehicle's stack length, summed).
    last_tasks: usize,
    /// Steps that ran on the pool.
    parallel_steps: u64,
    /// Whether the integrate stage steps its vehicles in groups of [`BATCH_LANES`]: the CPU
    /// has SIMD lanes, and the scene has kinematic vehicles or marine ones integrated by RK4.
    /// Otherwise (marine vehicles by Euler, or no AVX) nothing would be batched, and the plain
    /// loop is cheaper.
    grouped: bool,
    /// Whether `state.feedback` already holds the feedback of the current positions: the
    /// observe stage computed it with the link errors (one pass over the links on one
    /// thread), so the next step's feedback stage has nothing to do.
    feedback_fresh: bool,
    current: Current,
    /// The current of the step being taken, sampled at its start (m/s; after it, the last
    /// step's).
    current_now: Vector2<f64>,
    /// The two-part tow, with a `[tow]`.
    tow: Option<Tow>,
    time: f64,
    steps: u64,
    metrics: Metrics,
    recording: Recording,
}

impl Simulation {
    /// Validates `scenario` and prepares a simulation at t = 0, stepping on the threads of its
    /// [`ThreadPlan`] (`numerics.threads` capped at the machine's parallelism and at one thread
    /// per [`VEHICLES_PER_THREAD`] vehicles).
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        Self::build(scenario, ThreadPlan::new(scenario).used, PARALLEL_MIN_WORK)
    }

    /// As [`Simulation::new`], but stepping on exactly `threads` threads (at least 1) for a
    /// scene of [`PARALLEL_MIN_VEHICLES`] or more vehicles, whatever the machine's parallelism
    /// and the scene's size: for tests that the result does not depend on the thread count
    /// (`tests/threads.rs`) and for measurements. A scene below [`PARALLEL_MIN_VEHICLES`]
    /// still runs on one thread. More threads than cores only slow the run down.
    ///
    /// # Errors
    ///
    /// [`SimError::InvalidValue`] for `threads` 0 or above [`MAX_EXACT_THREADS`], and the
    /// errors of [`Simulation::new`].
    pub fn with_exact_threads(scenario: &Scenario, threads: usize) -> Result<Self, SimError> {
        if threads == 0 || threads > MAX_EXACT_THREADS {
            return Err(SimError::InvalidValue {
                field: "simulation.threads".into(),
                value: threads as f64,
                reason: "an exact thread count must be between 1 and MAX_EXACT_THREADS (256)",
            });
        }
        Self::build(scenario, threads, 0.0)
    }

    fn build(scenario: &Scenario, threads: usize, min_work: f64) -> Result<Self, SimError> {
        scenario.validate()?;
        let n = scenario.vehicles.len();
        let mut vehicles = Vec::with_capacity(n);
        for (i, v) in scenario.vehicles.iter().enumerate() {
            vehicles.push(Vehicle::new(v.model, v.initial).map_err(|source| {
                SimError::Vehicle {
                    vehicle: v.name.clone(),
                    field: format!("vehicles[{i}]"),
                    source,
                }
            })?);
        }
        let (graph, potential) = match &scenario.formation {
            Some(f) => {
                let shape = Formation::new(f.positions.clone());
                let potential = TargetPotential::from_formation(f.kind, &shape, &f.graph, f.gain)?;
                (Some(f.graph.clone()), Some(potential))
            }
            None => (None, None),
        };
        let v_max = vehicles.iter().map(|v| v.max_speed()).fold(0.0, f64::max);
        // Bound on any vehicle's speed over ground: its speed cap (with a margin for the sway
        // and transients of a marine vehicle) plus the current's bound.
        let current_bound = match &scenario.current {
            Current::None => 0.0,
            Current::Constant(c) => c.norm(),
            Current::GaussMarkov(g) => g.speed_max(),
        };
        let skin = SKIN_STEPS * scenario.numerics.dt * (SPEED_BOUND_FACTOR * v_max + current_bound);
        let threads = if n < PARALLEL_MIN_VEHICLES {
            1
        } else {
            threads.clamp(1, n)
        };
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
        let total_steps = (scenario.numerics.duration / scenario.numerics.dt).ceil() as u64;
        let every = scenario.numerics.record_every as u64;
        let records = (total_steps / every + 2) as usize;
        let recording = Recording {
            vehicles: n,
            times: Vec::with_capacity(records),
            samples: Vec::with_capacity(records * n),
        };
        let mission = MissionState::new(scenario);
        let metrics = Metrics::new(scenario, &mission);
        let lagged = envelopes(scenario);
        let state = State {
            positions: vehicles.iter().map(|v| v.position()).collect(),
            velocities: vec![Vector2::zeros(); n],
            headings: vehicles.iter().map(|v| v.state.eta.z).collect(),
            max_speeds: vehicles.iter().map(|v| v.max_speed()).collect(),
            radii: scenario.vehicles.iter().map(|v| v.radius).collect(),
            brake_turns: vec![0.0; n],
            lagged: (0..n).filter(|&i| lagged[i].u_max > 0.0).collect(),
            envelopes: lagged,
            current_bound,
            feedback: vec![Vector2::zeros(); n],
            obstacle_centres: scenario
                .obstacles
                .iter()
                .map(|o| o.state_at(0.0).0)
                .collect(),
            obstacle_velocities: scenario
                .obstacles
                .iter()
                .map(|o| o.step_state(0.0, scenario.numerics.dt).1)
                .collect(),
            moving: (0..scenario.obstacles.len())
                .filter(|&k| scenario.obstacles[k].is_moving())
                .collect(),
        };
        // Batches need the CPU's SIMD lanes, and something to batch: kinematic vehicles (any
        // integrator), or marine ones integrated by RK4.
        let rk4 = scenario.numerics.integrator == Integrator::Rk4;
        let grouped = towfleet_dynamics::simd_available()
            && vehicles.iter().any(|v| match v.model {
                VehicleModel::Kinematic(_) => true,
                VehicleModel::Marine { .. } => rk4,
            });
        let mut sim = Self {
            scenario: scenario.clone(),
            vehicles,
            link_ends: graph.as_ref().map_or(Vec::new(), |g| g.links().collect()),
            link_errors: vec![0.0; graph.as_ref().map_or(0, Graph::link_count)],
            vehicle_link_errors: vec![0.0; n],
            graph,
            potential,
            state,
            desired: vec![Vector2::zeros(); n],
            stats: vec![CompositionStats::default(); n],
            mission,
            levels: scenario
                .stack
                .levels
                .iter()
                .map(|l| l.sources.clone())
                .collect(),
            skin,
            motion: Motion::default(),
            planners: (0..if threads > 1 {
                threads * CHUNKS_PER_THREAD
            } else {
                1
            })
                .map(|_| Planner::new(scenario.stack.levels.iter().map(|l| l.sources.len()).sum()))
                .collect(),
            parallel: false,
            min_work,
            work: 0.0,
            vehicle_work: scenario
                .vehicles
                .iter()
                .map(|v| match v.model {
                    VehicleModel::Kinematic(_) => KINEMATIC_STEP_WORK,
                    VehicleModel::Marine { .. } => MARINE_STEP_WORK,
                })
                .sum(),
            last_tasks: n,
            parallel_steps: 0,
            grouped,
            feedback_fresh: false,
            pool,
            current: scenario.current,
            current_now: Vector2::zeros(),
            tow: match &scenario.tow {
                Some(spec) => {
                    let fish = scenario.vehicles[spec.towfish].initial.eta.xy();
                    Some(Tow::new(spec, fish, scenario.numerics.dt, records)?)
                }
                None => None,
            },
            time: 0.0,
            steps: 0,
            metrics,
            recording,
        };
        let world = world!(sim);
        for level in &mut sim.levels {
            for s in level {
                s.get_mut().init(&world)?;
            }
        }
        sim.record();
        sim.observe();
        Ok(sim)
    }

    /// The Verlet skin s of the candidate lists (m): the neighbour lists use s, the obstacle
    /// lists 2 s.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Sets the Verlet skin s (m; a negative or non-finite value is taken as 0); the candidate
    /// lists are rebuilt at the next step. The skin trades list rebuilds (neighbour lists every
    /// time two vehicles may have moved s relative to each other, obstacle lists every 2 s of a
    /// vehicle's travel) against candidates checked per step; it never changes the result,
    /// which is bit-identical whatever the skin (`tests/verlet.rs`). With 0 the lists are
    /// rebuilt at every step. The default is the distance a vehicle covers in 4 steps at twice
    /// its speed cap plus the current's bound.
    pub fn set_skin(&mut self, skin: f64) {
        self.skin = if skin.is_finite() { skin.max(0.0) } else { 0.0 };
    }

    /// How many times the sources rebuilt their candidate lists so far, summed over sources.
    pub fn list_builds(&self) -> u64 {
        self.levels
            .iter()
            .flatten()
            .map(|s| s.get().rebuilds())
            .sum()
    }

    /// Counts what the stacks are made of from the next step on ([`mix`](Self::mix)); off by
    /// default: a diagnostic for benchmarks, costing about 20 instructions per vehicle-step,
    /// which no result depends on (it changes no bit of a run).
    pub fn set_mix_tracking(&mut self, on: bool) {
        for p in &mut self.planners {
            p.track_mix = on;
        }
    }

    /// Whether the following steps update the summary's per-vehicle tracks: each vehicle's
    /// path length and stall clock, and the follower–leader distance (`max_comm_range_m`).
    /// On by default. Off, a step skips them and the per-vehicle link errors only they read
    /// (about 100 instructions per vehicle-step in the `large` benchmark, 98 of 1,462 when
    /// this was measured, and 52 more since session 19) and nothing else: the trajectory, the mission, the
    /// safety margins and separations ([`closest`](Self::closest)) and every other bit of the
    /// run are the same. For a caller that reads none of them, as `towfleet bench` (which
    /// reads `closest` and the final state) or a planner stepping the simulation itself. The
    /// summary of a run that skipped them in any step says so
    /// ([`Summary::tracks_skipped`](crate::Summary::tracks_skipped)) and reports them as not
    /// measured.
    pub fn set_track_metrics(&mut self, on: bool) {
        self.metrics.set_tracks(on);
    }

    /// What the stacks were made of over the steps taken with
    /// [`set_mix_tracking`](Self::set_mix_tracking) on: active barriers and separations, kept
    /// constraints, composition paths, tie-breaks, rank loss, list rebuilds (see [`Mix`]);
    /// `None` when it is off. Independent of the thread count. The tie-breaks, rank loss and
    /// list rebuilds are counted over the whole run (they are always tracked).
    pub fn mix(&self) -> Option<Mix> {
        if !self.planners.iter().any(|p| p.track_mix) {
            return None;
        }
        let mut c = MixCounters::default();
        for p in &self.planners {
            c.add(&p.mix);
        }
        let (ties, rank) = self.stats.iter().fold((0, 0), |(t, r), s| {
            (t + s.tie_break_steps, r + s.rank_loss_steps)
        });
        let sources: Vec<(String, usize)> = self
            .levels
            .iter()
            .enumerate()
            .flat_map(|(l, level)| level.iter().map(move |s| (s.get().name().to_string(), l)))
            .collect();
        Some(Mix::new(&c, ties, rank, self.list_builds(), &sources))
    }

    /// The smallest safety margin to any obstacle or shape so far (m; negative inside a
    /// safety distance; ∞ with no obstacle) and the smallest centre distance between two
    /// vehicles (m; ∞ with fewer than two, or none within the separation barriers' reach in a
    /// scene too large for the exact all-pairs check): the summary's `min_safety_margin_m`
    /// and `min_vehicle_separation_m` of the run so far.
    pub fn closest(&self) -> (f64, f64) {
        self.metrics.closest()
    }

    /// The stack's sources, level by level (for the crate's tests).
    #[cfg(test)]
    pub(crate) fn sources(&self) -> impl Iterator<Item = &SourceBox> {
        self.levels.iter().flatten()
    }

    /// Sets vehicle `vehicle`'s target (m) between steps, for a caller that drives its own
    /// loop: from the next step on the vehicle goes there (its arrival is cleared, see
    /// [`MissionState::set_target`]). The step itself is unchanged.
    ///
    /// # Errors
    ///
    /// [`SimError::InvalidValue`] for an index out of range or a non-finite target.
    pub fn set_target(&mut self, vehicle: usize, target: Vector2<f64>) -> Result<(), SimError> {
        if vehicle >= self.vehicles.len() {
            return Err(SimError::InvalidValue {
                field: "vehicles".into(),
                value: vehicle as f64,
                reason: "no vehicle has this index",
            });
        }
        if !(target.x.is_finite() && target.y.is_finite()) {
            return Err(SimError::InvalidValue {
                field: format!("vehicles[{vehicle}].target"),
                value: if target.x.is_finite() {
                    target.y
                } else {
                    target.x
                },
                reason: "a target must be finite",
            });
        }
        self.mission.set_target(vehicle, target);
        Ok(())
    }

    /// Moves disc obstacle `index` between steps, for a caller that drives its own loop: its
    /// centre now becomes `centre` (m) and, with `radius` (m), its radius too, the safety
    /// distance keeping its margin over the radius (safety distance − radius). A fixed obstacle
    /// stays there; a moving one goes on from there (its velocity or path shifted with it).
    /// From the next step on, its barriers and the clearance metrics (the summary's
    /// `min_safety_margin_m`, `finish`'s scene) use the new disc: every task source is
    /// initialised again ([`TaskSource::init`](crate::TaskSource::init), custom sources
    /// included), so the obstacle lists and grids are rebuilt from the new centres at the next
    /// step and no vehicle misses the obstacle, however little it moved since their last
    /// build. The step itself is unchanged, and setting an obstacle where it is changes
    /// nothing (bit for bit).
    ///
    /// # Errors
    ///
    /// [`SimError::InvalidValue`] for an index out of range, a non-finite centre or a radius
    /// that is negative or not finite, [`SimError::OutOfRange`] beyond the configuration's
    /// ranges (coordinates within ±10⁶ m, lengths up to 10⁵ m), and
    /// [`SimError::SetInsideObstacle`] when a vehicle would be inside the new safety distance
    /// (plus its radius). On an error nothing changes.
    pub fn set_obstacle(
        &mut self,
        index: usize,
        centre: Vector2<f64>,
        radius: Option<f64>,
    ) -> Result<(), SimError> {
        use crate::config::limits::{COORDINATE, LENGTH};
        use crate::scenario::ObstacleMotion;
        let Some(o) = self.scenario.obstacles.get(index) else {
            return Err(SimError::InvalidValue {
                field: "obstacles".into(),
                value: index as f64,
                reason: "no obstacle has this index",
            });
        };
        let field = |f: &str| format!("obstacles[{index}].{f}");
        for (j, x) in [centre.x, centre.y].into_iter().enumerate() {
            if !x.is_finite() {
                return Err(SimError::InvalidValue {
                    field: field(&format!("centre[{j}]")),
                    value: x,
                    reason: "a centre must be finite",
                });
            }
            COORDINATE.check(&field(&format!("centre[{j}]")), x)?;
        }
        let radius = radius.unwrap_or(o.radius);
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(SimError::InvalidValue {
                field: field("radius"),
                value: radius,
                reason: "a radius must be a finite number >= 0",
            });
        }
        LENGTH.check(&field("radius"), radius)?;
        let safety = radius + (o.safety_distance - o.radius);
        LENGTH.check(&field("safety_distance"), safety)?;
        for (i, (p, r)) in self
            .state
            .positions
            .iter()
            .zip(&self.state.radii)
            .enumerate()
        {
            let distance = (p - centre).norm();
            if distance < safety + r {
                return Err(SimError::SetInsideObstacle {
                    field: field("centre"),
                    vehicle: self.scenario.vehicles[i].name.clone(),
                    obstacle: index,
                    distance,
                    safety: safety + r,
                });
            }
        }
        let now = self.state.obstacle_centres[index];
        let time = self.time;
        let o = &mut self.scenario.obstacles[index];
        o.radius = radius;
        o.safety_distance = safety;
        match &mut o.motion {
            ObstacleMotion::Fixed => o.centre = centre,
            // P(t) = P(0) + t·v: the start moves so that P(now) is the new centre.
            ObstacleMotion::Velocity(v) => o.centre = centre - time * *v,
            ObstacleMotion::Path(path) => {
                path.translate(centre - now);
                o.centre += centre - now;
            }
        }
        let (c, v) = o.state_at(time);
        self.state.obstacle_centres[index] = if o.is_moving() { c } else { centre };
        self.state.obstacle_velocities[index] = v;
        let world = world!(self);
        for level in &mut self.levels {
            for s in level {
                s.get_mut().init(&world)?;
            }
        }
        Ok(())
    }

    /// Every disc obstacle's centre now (m), scenario order (moving ones where they are at
    /// [`Simulation::time`]).
    pub fn obstacle_centres(&self) -> &[Vector2<f64>] {
        &self.state.obstacle_centres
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

    /// Steps that ran on the worker pool (the others, whose estimated work was below
    /// [`PARALLEL_MIN_WORK`], ran on the calling thread); 0 without a pool.
    pub fn parallel_steps(&self) -> u64 {
        self.parallel_steps
    }

    /// Decides whether the next step runs on the pool, from its estimated work: from
    /// [`PARALLEL_MIN_WORK`] (the threshold set) on, and, once on it, while the work stays
    /// above [`PARALLEL_HYSTERESIS`] times that (so that a run near the threshold does not
    /// switch every step). The same decision however often it is made before the step.
    #[inline]
    fn choose_threads(&mut self) {
        if self.pool.is_none() {
            return;
        }
        self.work = self.vehicle_work + TASK_WORK * self.last_tasks as f64;
        let threshold = if self.parallel {
            PARALLEL_HYSTERESIS * self.min_work
        } else {
            self.min_work
        };
        self.parallel = self.work >= threshold;
    }

    /// Steps whose estimated work (instructions, see [`PARALLEL_MIN_WORK`]) is below `work`
    /// run on the calling thread from the next step on, the others on the worker pool (if the
    /// simulation has one): 0 runs every step on the pool (what
    /// [`Simulation::with_exact_threads`] starts with), ∞ none; [`Simulation::new`] starts
    /// with [`PARALLEL_MIN_WORK`]. For tuning to another machine and for tests; the result is
    /// the same bit for bit whichever thread each step runs on. NaN is taken as the default.
    pub fn set_parallel_min_work(&mut self, work: f64) {
        self.min_work = if work.is_nan() {
            PARALLEL_MIN_WORK
        } else {
            work
        };
    }

    /// The last step's estimated work (instructions; 0 before the first step or without a
    /// worker pool): [`KINEMATIC_STEP_WORK`] or [`MARINE_STEP_WORK`] per vehicle plus
    /// [`TASK_WORK`] per task of the step before.
    pub fn estimated_step_work(&self) -> f64 {
        self.work
    }

    /// The phase of the leader's team (of the first team without a leader).
    pub fn phase(&self) -> Phase {
        let t = self
            .scenario
            .leader()
            .map_or(0, |l| self.mission.team_of(l));
        self.mission
            .teams()
            .get(t)
            .map_or(Phase::Moving, |t| t.phase)
    }

    /// The mission: teams, phases, goals and arrivals.
    pub fn mission(&self) -> &MissionState {
        &self.mission
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The vehicles, in scenario order.
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// The desired velocities of the last step (m/s), in scenario order.
    pub fn desired_velocities(&self) -> &[Vector2<f64>] {
        &self.desired
    }

    /// Every vehicle's composition diagnostics so far.
    pub fn composition_stats(&self) -> &[CompositionStats] {
        &self.stats
    }

    /// True when the run should stop: duration reached, or (with `stop_at_target`) every
    /// vehicle with a target has reached it and every team with formation links has formed
    /// again.
    pub fn finished(&self) -> bool {
        let n = &self.scenario.numerics;
        self.time >= n.duration - 0.5 * n.dt
            || (self.scenario.mission.stop_at_target && self.mission.accomplished())
    }

    /// Advances one time step: [`feedback`](Self::feedback), prepare, plan, integrate,
    /// observe.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.choose_threads();
        self.run_stages()
    }

    /// The stages of one step, on the threads [`choose_threads`](Self::choose_threads) chose.
    #[inline(never)] // the whole step in profiles (`cargo xtask instructions`)
    fn run_stages(&mut self) -> Result<(), SimError> {
        self.parallel_steps += u64::from(self.parallel);
        // The current of this step, for the plan (a kinematic vehicle's speed disc, the marine
        // reaction margins' drift) and the integration alike.
        self.current_now = self.current.sample(self.scenario.numerics.dt);
        self.feedback()?;
        let clearance = self.prepare_and_plan();
        self.metrics.clearance(clearance);
        // A contact found in the step has a gap below the tolerance, and so has the least.
        if clearance.obstacle_gap < -crate::metrics::CONTACT_TOLERANCE_M {
            for p in &mut self.planners {
                self.metrics.source_contacts(
                    self.time,
                    &self.state.positions,
                    p.contacts.as_slice(),
                );
                // Read once: a planner the next step leaves idle holds none.
                p.contacts = Contacts::default();
            }
        }
        self.metrics.step_starts(&self.state.positions);
        self.integrate()?;
        self.tow()?;
        self.observe();
        if self
            .steps
            .is_multiple_of(self.scenario.numerics.record_every as u64)
            || self.finished()
        {
            self.record();
        }
        Ok(())
    }

    /// Stage 1: the graph feedback uᵢ (eq. 25-27): one pass over the links on one thread; on
    /// several, each chunk of vehicles gathers over its incident links (bit-identical, see
    /// `Graph::formation_feedback_nodes`).
    #[inline(never)] // a stage of its own in profiles (`cargo xtask instructions`)
    pub fn feedback(&mut self) -> Result<(), SimError> {
        let (Some(g), Some(p)) = (&self.graph, &self.potential) else {
            return Ok(());
        };
        // Computed by the last observe stage for these positions, bit for bit what this pass
        // gives (`Graph::formation_feedback_with_errors`).
        if std::mem::take(&mut self.feedback_fresh) {
            return Ok(());
        }
        let x = &self.state.positions;
        match pool_now!(self) {
            None => g.formation_feedback(p, x, &mut self.state.feedback)?,
            Some(pool) => {
                use rayon::prelude::*;
                let chunk = self
                    .state
                    .feedback
                    .len()
                    .div_ceil(self.planners.len())
                    .max(1);
                pool.install(|| {
                    self.state
                        .feedback
                        .par_chunks_mut(chunk)
                        .enumerate()
                        .try_for_each(|(c, u)| g.formation_feedback_nodes(p, x, c * chunk, u))
                })?
            }
        }
        Ok(())
    }

    /// Stages 2 and 3 with one view of the world (built once a step, not once a stage): the
    /// mission's goals of this step, every source's `prepare`, then the plan.
    #[inline]
    fn prepare_and_plan(&mut self) -> Clearance {
        self.mission.plan_goals(&self.state.velocities);
        for &i in &self.state.lagged {
            self.state.brake_turns[i] = self.vehicles[i].brake_turn_time(self.current_now);
        }
        let world = world!(self);
        Self::prepare(&mut self.levels, &world);
        let clearance = Self::plan(
            &mut self.planners,
            &self.levels,
            &world,
            &mut self.desired,
            &mut self.stats,
            pool_now!(self),
        );
        if self.pool.is_some() {
            self.last_tasks = self
                .planners
                .iter_mut()
                .map(|p| std::mem::take(&mut p.tasks))
                .sum();
        }
        clearance
    }

    /// Stage 2: every source's `prepare` (their candidate lists).
    #[inline(never)] // a stage of its own in profiles (`cargo xtask instructions`)
    fn prepare(levels: &mut [Vec<SourceBox>], world: &WorldView<'_>) {
        for level in levels {
            for s in level {
                s.get_mut().prepare(world);
            }
        }
    }

    /// Stage 3: every vehicle's stack, composed, in parallel over contiguous chunks of
    /// vehicles. Each vehicle's plan reads only the state at the start of the step, so the
    /// result does not depend on the number of threads.
    #[inline(never)] // a stage of its own in profiles (`cargo xtask instructions`)
    fn plan(
        planners: &mut [Planner],
        levels: &[Vec<SourceBox>],
        world: &WorldView<'_>,
        desired: &mut [Vector2<f64>],
        stats: &mut [CompositionStats],
        pool: Option<&rayon::ThreadPool>,
    ) -> Clearance {
        match pool {
            None => planners[0].plan(world, levels, 0, desired, stats),
            Some(pool) => {
                use rayon::prelude::*;
                // More chunks than threads (CHUNKS_PER_THREAD each), so that rayon can balance
                // vehicles with long stacks (near obstacles) across threads.
                let chunk = desired.len().div_ceil(planners.len()).max(1);
                pool.install(|| {
                    desired
                        .par_chunks_mut(chunk)
                        .zip(stats.par_chunks_mut(chunk))
                        .zip(planners.par_iter_mut())
                        .enumerate()
                        .map(|(t, ((out, st), pl))| pl.plan(world, levels, t * chunk, out, st))
                        .reduce(Clearance::default, Clearance::merge)
                })
            }
        }
    }

    /// Stage 4: every vehicle tracks its desired velocity for one step (eq. 1-2), and the
    /// compact state arrays are refreshed. Fails on the first (lowest-index) vehicle whose state
    /// became non-finite.
    #[inline(never)] // a stage of its own in profiles (`cargo xtask instructions`)
    fn integrate(&mut self) -> Result<(), SimError> {
        let dt = self.scenario.numerics.dt;
        let current = self.current_now;
        let integrator = self.scenario.numerics.integrator;
        let grouped = self.grouped;
        // Steps a chunk of vehicles and refreshes their state; returns the first vehicle whose
        // state became non-finite and how the chunk moved (largest displacement, displacement
        // bounding box).
        let step_chunk = |vehicles: &mut [Vehicle],
                          desired: &[Vector2<f64>],
                          positions: &mut [Vector2<f64>],
                          velocities: &mut [Vector2<f64>],
                          headings: &mut [f64]|
         -> (Option<usize>, Moved) {
            if grouped {
                return step_grouped(
                    vehicles, desired, positions, velocities, headings, current, dt, integrator,
                );
            }
            let mut bad = None;
            let mut moved = Moved::default();
            for (k, ((((v, d), p), w), h)) in vehicles
                .iter_mut()
                .zip(desired)
                .zip(positions.iter_mut())
                .zip(velocities.iter_mut())
                .zip(headings.iter_mut())
                .enumerate()
            {
                *w = v.step_over_ground(command(v, d, current), current, dt, integrator);
                after_step(k, v, p, h, &mut moved, &mut bad);
            }
            (bad, moved)
        };
        let pool = pool_now!(self);
        let s = &mut self.state;
        let (bad, moved) = match pool {
            None => step_chunk(
                &mut self.vehicles,
                &self.desired,
                &mut s.positions,
                &mut s.velocities,
                &mut s.headings,
            ),
            Some(pool) => {
                use rayon::prelude::*;
                let chunk = self.vehicles.len().div_ceil(self.planners.len()).max(1);
                let (vehicles, desired) = (&mut self.vehicles, &self.desired);
                pool.install(|| {
                    vehicles
                        .par_chunks_mut(chunk)
                        .zip(desired.par_chunks(chunk))
                        .zip(s.positions.par_chunks_mut(chunk))
                        .zip(s.velocities.par_chunks_mut(chunk))
                        .zip(s.headings.par_chunks_mut(chunk))
                        .enumerate()
                        .map(|(t, ((((vs, ds), ps), ws), hs))| {
                            let (bad, moved) = step_chunk(vs, ds, ps, ws, hs);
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
                })
            }
        };
        self.motion = moved.motion();
        if let Some(i) = bad {
            return Err(SimError::NonFiniteState {
                vehicle: self.scenario.vehicles[i].name.clone(),
                time: self.time + dt,
            });
        }
        self.steps += 1;
        self.time = self.steps as f64 * dt;
        Ok(())
    }

    /// Stage 4½, with a `[tow]`: the ship and the cables follow the step the vehicles took,
    /// and the secondary cable's pull becomes the towfish's external force for the next step
    /// (an inextensible cable instead holds the towfish within its length). See
    /// [`crate::tow`].
    #[inline(never)] // a stage of its own in profiles (`cargo xtask instructions`)
    fn tow(&mut self) -> Result<(), SimError> {
        let Some(tow) = &mut self.tow else {
            return Ok(());
        };
        let dt = self.scenario.numerics.dt;
        let i = tow.spec().towfish;
        let v = &mut self.vehicles[i];
        let (dx, dv) = tow.step(
            self.time,
            dt,
            v.position(),
            v.ground_velocity(),
            self.current_now,
        );
        if dx != Vector2::zeros() || dv != Vector2::zeros() {
            // Held by the cable: moved back within its length, the outward velocity removed
            // (ψ unchanged, so the cached trigonometry stays valid).
            v.state.eta.x += dx.x;
            v.state.eta.y += dx.y;
            let ground = v.ground_velocity() + dv;
            let (s, c) = v.heading_sin_cos();
            v.state.nu.x = c * ground.x + s * ground.y;
            v.state.nu.y = -s * ground.x + c * ground.y;
            self.state.positions[i] = v.position();
            self.state.velocities[i] = ground;
            let mass = match &v.model {
                VehicleModel::Marine { params, .. } => params.m11,
                VehicleModel::Kinematic(_) => 0.0,
            };
            tow.set_constraint_tension(mass * dv.norm() / dt);
        }
        v.set_external_force(tow.force());
        tow.track((self.desired[i] - self.state.velocities[i]).norm());
        if !tow.is_finite() {
            return Err(SimError::NonFiniteState {
                vehicle: "tow (a cable)".into(),
                time: self.time,
            });
        }
        Ok(())
    }

    /// Stage 5: link errors, the mission's update and the metrics of the current state.
    #[inline(never)] // a stage of its own in profiles (`cargo xtask instructions`)
    fn observe(&mut self) {
        self.state.move_obstacles(
            &self.scenario.obstacles,
            self.time,
            self.scenario.numerics.dt,
        );
        let formation_error = self.update_link_errors();
        self.mission
            .update(self.time, &self.state.positions, &self.link_errors);
        let exec = Exec {
            pool: pool_now!(self),
            chunks: self.planners.len(),
        };
        self.metrics.observe(
            self.time,
            &self.state.positions,
            &self.state.radii,
            &self.state.obstacle_centres,
            &self.scenario,
            &self.mission,
            formation_error,
            self.graph.is_some(),
            &self.vehicle_link_errors,
            &self.stats,
            &exec,
        );
    }

    /// Recomputes every link's squared error (m²) and each vehicle's largest incident error
    /// (m); returns the largest link error (m; 0 without a formation).
    fn update_link_errors(&mut self) -> f64 {
        let Some(p) = &self.potential else {
            return 0.0;
        };
        let pool = pool_now!(self);
        // On one thread, the next step's feedback in the same pass over the links (the
        // positions do not change before it); on the pool, the link errors alone, in parallel.
        let fused = match (&self.graph, pool) {
            (Some(g), None) => g
                .formation_feedback_with_errors(
                    p,
                    &self.state.positions,
                    &mut self.state.feedback,
                    &mut self.link_errors,
                )
                .ok(),
            _ => None,
        };
        self.feedback_fresh = fused.is_some();
        let worst = match fused {
            Some(worst) => worst,
            None => {
                let exec = Exec {
                    pool,
                    chunks: self.planners.len(),
                };
                link_error_pass(
                    p,
                    &self.state.positions,
                    &self.link_ends,
                    &exec,
                    &mut self.link_errors,
                )
            }
        };
        // Only the per-vehicle tracks read each vehicle's error (its goal error, for the stall
        // clock): without them the scatter is skipped (`large` at 1,000 vehicles, set-up
        // included: 325.6 → 309.8 M instructions under callgrind, 1,085 → 1,033 per
        // vehicle-step). It is recomputed whole at every step it runs, so turning the tracks on
        // again finds it current.
        if !self.metrics.tracks_on() {
            return worst.sqrt();
        }
        // Scatter to the vehicles: two loads and stores per link, cheaper than gathering over
        // each vehicle's incident links. The maxima are of squares; √ of a maximum is the
        // maximum of the √, bit for bit.
        let v = &mut self.vehicle_link_errors;
        v.fill(0.0);
        // `>` rather than `f64::max`: the same for these values (a NaN error is skipped either
        // way, the entries start at 0 and stay numbers) without max's NaN handling.
        for (&(t, h), &e) in self.link_ends.iter().zip(&self.link_errors) {
            if e > v[t] {
                v[t] = e;
            }
            if e > v[h] {
                v[h] = e;
            }
        }
        for x in v.iter_mut() {
            *x = x.sqrt();
        }
        worst.sqrt()
    }

    fn record(&mut self) {
        if let Some(tow) = &mut self.tow {
            tow.record(self.time);
            tow.record_towfish(self.state.positions[tow.spec().towfish]);
        }
        let rec = &mut self.recording;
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

    /// Advances up to `n` steps, stopping early when [`finished`](Self::finished). Each run
    /// of consecutive steps on the worker pool (see [`PARALLEL_MIN_WORK`]) goes inside it, so
    /// that their parallel loops are forked from a worker (a job injected from outside
    /// allocates in rayon's queue now and then); the steps on one thread run on the calling
    /// thread, outside the pool (on a worker they ran 5-7 % slower, measured).
    pub fn step_n(&mut self, n: u64) -> Result<(), SimError> {
        let mut left = n;
        while left > 0 && !self.finished() {
            self.choose_threads();
            match self.pool.clone() {
                Some(pool) if self.parallel => pool.install(|| -> Result<(), SimError> {
                    loop {
                        self.run_stages()?;
                        left -= 1;
                        if left == 0 || self.finished() {
                            return Ok(());
                        }
                        // The next step's choice; made again (the same) outside if it leaves.
                        self.choose_threads();
                        if !self.parallel {
                            return Ok(());
                        }
                    }
                })?,
                _ => {
                    self.run_stages()?;
                    left -= 1;
                }
            }
        }
        Ok(())
    }

    /// Runs to the end, calling `progress(step, total_steps, time)` after every batch of steps.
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

    /// As [`Simulation::run`], but `progress` can stop the run: when it returns
    /// [`ControlFlow::Break`] (after at most a batch of 16 steps), the run ends at once with
    /// `Ok(None)` and no output. The command line stops so on SIGINT and SIGTERM.
    pub fn run_interruptible(
        mut self,
        progress: &mut dyn FnMut(u64, u64, f64) -> ControlFlow<()>,
    ) -> Result<Option<RunOutput>, SimError> {
        let total = (self.scenario.numerics.duration / self.scenario.numerics.dt).round() as u64;
        let start = Instant::now();
        while !self.finished() {
            // Batches keep the callback (not `Send`) outside the worker pool.
            self.step_n(PROGRESS_BATCH)?;
            if progress(self.steps, total, self.time).is_break() {
                return Ok(None);
            }
        }
        let wall = start.elapsed().as_secs_f64();
        Ok(Some(self.finish(wall)))
    }

    /// Ends the run: the recording, scene and summary.
    pub fn finish(self, wall_time_s: f64) -> RunOutput {
        let sc = &self.scenario;
        let scene = SceneInfo {
            name: sc.name.clone(),
            vehicles: sc
                .vehicles
                .iter()
                .enumerate()
                .map(|(i, v)| VehicleInfo {
                    name: v.name.clone(),
                    role: v.role,
                    kind: match v.model {
                        VehicleModel::Kinematic(_) => "kinematic",
                        VehicleModel::Marine { .. } => "marine",
                    },
                    radius: v.radius,
                    target: self.mission.target(i).map(|t| [t.x, t.y]),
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
                    motion: o.motion.clone(),
                })
                .collect(),
            shapes: sc
                .shapes
                .iter()
                .map(|s| ShapeInfo {
                    kind: s.shape.kind(),
                    name: s.name.clone(),
                    points: s.shape.points().to_vec(),
                    margin: s.margin,
                })
                .collect(),
            target: sc.mission.target,
        };
        let final_error = self.link_errors.iter().copied().fold(0.0, f64::max).sqrt();
        let mut summary = self.metrics.summary(
            sc,
            &self.mission,
            &self.stats,
            self.steps,
            self.time,
            wall_time_s,
            final_error,
            sc.stack.describe(),
        );
        let tow = self.tow.map(|t| {
            let (recording, tow_summary) = t.finish();
            summary.tow = Some(tow_summary);
            recording
        });
        RunOutput {
            scene,
            recording: self.recording,
            summary,
            tow,
        }
    }
}

/// Every link's squared error (m²) into `out`, in parallel over chunks of links; returns the
/// largest.
fn link_error_pass(
    p: &TargetPotential<2>,
    positions: &[Vector2<f64>],
    ends: &[(usize, usize)],
    exec: &Exec<'_>,
    out: &mut [f64],
) -> f64 {
    exec.map_chunks_mut(
        out,
        || 0.0,
        |first, out| p.link_errors_squared(ends, positions, first, out),
        f64::max,
    )
}

/// Validates and runs `scenario` to the end, calling `progress(step, total_steps, time)` after
/// every batch of steps.
pub fn run(
    scenario: &Scenario,
    progress: &mut dyn FnMut(u64, u64, f64),
) -> Result<RunOutput, SimError> {
    Simulation::new(scenario)?.run(progress)
}

/// Validates and runs `scenario` until its end or until `progress` returns
/// [`ControlFlow::Break`] ([`Simulation::run_interruptible`]: `Ok(None)` then).
pub fn run_interruptible(
    scenario: &Scenario,
    progress: &mut dyn FnMut(u64, u64, f64) -> ControlFlow<()>,
) -> Result<Option<RunOutput>, SimError> {
    Simulation::new(scenario)?.run_interruptible(progress)
}

#[cfg(test)]
mod tests {
    use super::Simulation;

    /// Two vehicles in formation whose link error changes at every step (the follower starts
    /// 1 m out of its slot).
    const PAIR: &str = r#"
name = "pair"
[simulation]
dt = 0.05
duration = 5.0
[mission]
target = [10.0, 0.0]
[formation]
kind = "displacement"
anchoring = "shape"
gain = 1.0
positions = [[0.0, 0.0], [-2.0, 0.0]]
links = [["leader", "follower"]]
[[vehicles]]
name = "leader"
role = "leader"
model = "kinematic"
initial = [0.0, 0.0, 0.0]
[[vehicles]]
name = "follower"
model = "kinematic"
initial = [-2.0, 1.0, 0.0]
"#;

    /// The per-vehicle link errors are skipped while the tracks are off (nothing reads them),
    /// and are current again at the first step after the tracks are turned back on: the same,
    /// bit for bit, as a run that kept them on.
    #[test]
    fn vehicle_link_errors_are_current_when_the_tracks_come_back() {
        let sc = crate::config::load_str(PAIR, "pair").expect("valid");
        let mut on = Simulation::new(&sc).expect("valid");
        let mut toggled = Simulation::new(&sc).expect("valid");
        toggled.set_track_metrics(false);
        for _ in 0..10 {
            on.step().expect("steps");
            toggled.step().expect("steps");
        }
        toggled.set_track_metrics(true);
        on.step().expect("steps");
        toggled.step().expect("steps");
        let e = &on.vehicle_link_errors;
        assert!(e.iter().all(|x| *x > 0.1), "{e:?}");
        assert_eq!(
            e.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            toggled
                .vehicle_link_errors
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        );
    }
}
