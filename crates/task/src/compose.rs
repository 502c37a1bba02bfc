//! Composition of a priority stack of tasks into one desired planar velocity.
//!
//! A [`Stack`] holds levels, highest priority first; a level holds tasks of equal rank (see
//! [`crate::stack`]). With vₖ = Jₖ†(σ̇ₖ,d + Λₖσ̃ₖ) (eq. 33), capped at the task's speed limit, and
//! activations aₖ ∈ [0, 1]:
//!
//! - [`Method::Exact`] (default): v = a₁v₁ + N₁(a₂v₂) + N₁₂(a₃v₃) + …, level by level, where
//!   N₁..ₖ is the null-space projector of the *augmented* Jacobian of all levels above, built
//!   recursively as N₁..ₖ = N₁..ₖ₋₁ − aₖ (JₖN₁..ₖ₋₁)†(JₖN₁..ₖ₋₁). For fully active tasks this is
//!   exactly I − J₁..ₖ†J₁..ₖ, so Jᵢ N₁..ₖ = 0 for every i ≤ k: no lower level can change what a
//!   higher level achieves (strict priority in the singularity-robust form of Chiaverini 1997).
//!   An active set-based task enters as the minimal correction v ← v + aₖ(JₖN₁..ₖ₋₁)†(ρₖ − Jₖv)
//!   (the Nakamura form), so that active constraints hold exactly (Jₖv = ρₖ); for one
//!   constraint above everything else both forms coincide with eq. 48.
//! - [`Method::Nested`]: the paper's eq. 35-36, v = v₁ + N₁(v₂ + N₂(v₃ + …)) with each level's
//!   own Nₖ = I − aₖJₖ†Jₖ. Exact for two levels; with three it lets level 3 disturb level 2
//!   unless the projectors commute (kept for reproducing the paper; see the tests).
//! - [`Method::WeightedSum`]: motor schema, v = Σ wₖaₖvₖ over every task, a set-based task
//!   contributing its push-out Jₖ†max(ρₖ, 0) only (a repulsive schema).
//! - [`Method::Layered`]: subsumption, the highest active task suppresses the rest:
//!   v = aₖvₖ + (1 − aₖ)·(layered rest); an active set-based task circles its centre at the speed
//!   of the rest (wall following), so the vehicle keeps moving.
//!
//! ## Set-based levels (Moe et al. 2016), shared by every method
//! A set-based task's reference ρₖ = Λ(σ_d − σ) is the slowest allowed rate of σ: negative
//! outside the boundary (a bounded approach, σ̇ ≥ −Λ(σ − σ_d)), positive inside (push back), so
//! each of its rows is a half-plane Jₖv ≥ ρₖ on the velocity. The equality tasks are first
//! composed alone, giving v_free ("run the lower tasks alone"). Going down the levels, the
//! constraints of a level are solved together with those of the levels above: the velocity
//! closest to the candidate (v_free, with what the levels above removed) that satisfies every
//! one of them and the stack's speed bound ([`crate::planar::project`]). The constraints that
//! bind at that solution become active (effective activation aₖ, the others 0) and the lower
//! levels are composed in their null space. Where the gate flips, Jₖv = ρₖ, so the projection
//! equals the candidate: the composed velocity is a continuous function of the state and does
//! not chatter. If the recomposed velocity would leave the feasible set of the levels above
//! (lower tasks that do not fill the plane), it stops at the set's edge (a line search from the
//! level's solution). Constraints that cannot hold together are relaxed by the least uniform
//! violation; [`Composition::infeasible`] and [`Composition::relaxation`] say so.
//!
//! ## Tie-break: a goal straight behind the centre
//! When a set-based task binds and the candidate velocity points (almost) straight at its
//! centre, N v ≈ 0 and pure NSB stalls on the boundary (the paper's Case 3 has this geometry).
//! If the tangential part |t·v| of the candidate is below `tie_break_ratio·|v|`, it is raised to
//! that size, keeping its sign; an exactly zero (|t·v| ≤ 1e-9·|v|) tangential part takes the
//! sign of [`PassingSide`]. The tangent is t = (−n_y, n_x) for the normal n = Jₖᵀ, so
//! [`PassingSide::CounterClockwise`] circles the centre counter-clockwise (the obstacle on the
//! vehicle's left). Two vehicles meeting head-on each see the other as such a centre, so both
//! turn the same way round the pair: a passing-side rule.
//!
//! With a motion hint m ([`Stack::set_motion`], the vehicle's velocity) whose tangential part
//! |t·m| is above [`TIE_ZERO_RATIO`]·|v|, the raised part takes the sign of t·m instead: the
//! vehicle goes on round the centre the way it goes. The stateless rule is stable round a
//! convex centre (moving along t turns the candidate further along t) but not along a flat
//! or concave boundary with the goal straight behind it: there, moving along t turns the
//! candidate's tangential part against t, and the sign flips from step to step at the foot of
//! the goal's perpendicular. A kinematic vehicle follows that chatter in place on the
//! boundary; an underactuated one, told to turn one way and then the other, never turns, and
//! its surge and yaw oscillating in phase drove a sway (−m₁₁ u r) that slid it into a wall at
//! a few mm/s, without end (0.25 m in a minute). With the hint it patrols along the wall
//! instead, between the two edges of the tie-break's band.
//!
//! ## Blocked turn: crowds that would jam
//! Many vehicles converging on one point (an antipodal ring) meet their neighbours obliquely,
//! not head-on, and stop on a polygon: every velocity that makes progress would close on a
//! neighbour, and the tie-break never fires. With [`ComposeOptions::blocked_turn`] = θ > 0, a
//! level whose constraints bind and keep less than [`BLOCKED_PROGRESS`] = ½ of the progress of
//! its request c (v·c < ½|c|² for the level's solution v) turns c towards the passing side
//! (to the right for counter-clockwise passing) by θ·(1 − 2 v·c/|c|²), at most θ, and solves
//! again. A vehicle that cannot move at all is turned by the whole θ: with θ = π/2 its request
//! is tangential, and a jammed ring turns as a whole, a roundabout, until each vehicle's goal
//! opens up. The angle grows continuously from zero at the threshold, so the velocity does not
//! jump. The constraints still hold: only the request changes.

use nalgebra::{Matrix2, Vector2};

use crate::pinv::{Damping, PinvOptions, SmallSvd};
use crate::planar::{Bound, HalfPlane, Subspace};
use crate::stack::Stack;
use crate::task::{TaskEval, TaskKind};

/// A composed velocity counts as satisfying a constraint n·v ≥ b while n·v ≥ b − this·(1 + |b|)
/// (default 1e-9, relative): below, the line search of the set-based levels pulls it back to
/// the feasible set. Far above the rounding of a recomposed velocity (10⁻¹⁶), far below anything
/// a vehicle could follow.
pub const CONSTRAINT_TOLERANCE: f64 = 1e-9;

/// Tangential parts below this fraction of |v| count as exactly zero in the tie-break
/// (default 1e-9, dimensionless); they take the sign of [`PassingSide`].
pub const TIE_ZERO_RATIO: f64 = 1e-9;

/// A level's constraints block its request c when the solution v keeps less than this of its
/// progress, v·c < this·|c|² (default 0.5, dimensionless): the blocked turn then turns c by
/// `blocked_turn · (1 − (v·c/|c|²)/this)`, the whole angle once no progress is left. The
/// turn grows continuously from 0, so it does not chatter at the threshold.
pub const BLOCKED_PROGRESS: f64 = 0.5;

/// How a priority stack is turned into one velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Method {
    /// Null-space projection with augmented Jacobians: strict priority (default).
    #[default]
    Exact,
    /// The paper's nested form, eq. 35-36.
    Nested,
    /// Weighted sum (motor schema).
    WeightedSum,
    /// Layered / subsumption arbitration.
    Layered,
}

impl Method {
    /// All methods, in documentation order.
    pub const ALL: [Method; 4] = [
        Method::Exact,
        Method::Nested,
        Method::WeightedSum,
        Method::Layered,
    ];

    /// The configuration names, in the order of [`Method::ALL`].
    pub const NAMES: &'static [&'static str] = &["nsb", "nsb-nested", "weighted-sum", "layered"];

    /// The configuration name: `"nsb"`, `"nsb-nested"`, `"weighted-sum"`, `"layered"`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => Self::NAMES[0],
            Method::Nested => Self::NAMES[1],
            Method::WeightedSum => Self::NAMES[2],
            Method::Layered => Self::NAMES[3],
        }
    }

    /// Parses a configuration name (see [`Method::name`]).
    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Which way a vehicle passes a centre that lies straight ahead.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PassingSide {
    /// Circle the centre counter-clockwise (default).
    #[default]
    CounterClockwise,
    /// Circle the centre clockwise.
    Clockwise,
}

impl PassingSide {
    /// Both sides, in documentation order.
    pub const ALL: [PassingSide; 2] = [PassingSide::CounterClockwise, PassingSide::Clockwise];

    /// The configuration names, in the order of [`PassingSide::ALL`].
    pub const NAMES: &'static [&'static str] = &["counter-clockwise", "clockwise"];

    /// The configuration name: `"counter-clockwise"` or `"clockwise"`.
    pub fn name(self) -> &'static str {
        match self {
            PassingSide::CounterClockwise => Self::NAMES[0],
            PassingSide::Clockwise => Self::NAMES[1],
        }
    }

    /// Parses a configuration name (see [`PassingSide::name`]).
    pub fn from_name(name: &str) -> Option<PassingSide> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    fn sign(self) -> f64 {
        match self {
            PassingSide::CounterClockwise => 1.0,
            PassingSide::Clockwise => -1.0,
        }
    }
}

/// Options of [`compose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComposeOptions {
    /// Composition method (default [`Method::Exact`]).
    pub method: Method,
    /// Pseudoinverse tolerances and damping (default: exact, see [`PinvOptions`]).
    pub pinv: PinvOptions,
    /// Smallest tangential part, as a fraction of |v|, kept while a set-based task is active
    /// (default 0.1, dimensionless; 0 disables the tie-break).
    pub tie_break_ratio: f64,
    /// Passing side for an exact head-on approach (default counter-clockwise), and the way
    /// the blocked turn goes.
    pub passing_side: PassingSide,
    /// Blocked turn (rad, default 0 = off; exact method): when the constraints of a level hold
    /// the velocity to less than [`BLOCKED_PROGRESS`] of what the lower levels ask, the
    /// request is turned towards the passing side by up to this angle, in proportion to how
    /// blocked it is (see the module documentation). At most π/2 makes sense.
    pub blocked_turn: f64,
}

impl Default for ComposeOptions {
    fn default() -> Self {
        Self {
            method: Method::Exact,
            pinv: PinvOptions::default(),
            tie_break_ratio: 0.1,
            passing_side: PassingSide::CounterClockwise,
            blocked_turn: 0.0,
        }
    }
}

impl ComposeOptions {
    /// Default options with method `method`.
    pub fn with_method(method: Method) -> Self {
        Self {
            method,
            ..Self::default()
        }
    }
}

/// The composed velocity and what the composition found out about the stack.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Composition {
    /// Desired planar velocity (m/s).
    pub velocity: Vector2<f64>,
    /// Number of tasks with non-zero effective activation.
    pub active: usize,
    /// Number of set-based tasks kept by the gating.
    pub constraints_active: usize,
    /// Rank of the augmented Jacobian of the active tasks (exact method; for the others the
    /// same quantity, computed alongside).
    pub rank: usize,
    /// True when some active task lost rank against the tasks above it (its projected Jacobian
    /// JₖN₁..ₖ₋₁ has lower rank than Jₖ): that task is then only partly achieved.
    pub rank_loss: bool,
    /// Smallest singular value kept in any projected Jacobian JₖN₁..ₖ₋₁ (∞ when none); small
    /// values warn of an algorithmic singularity.
    pub sigma_min: f64,
    /// True when the tie-break added a tangential part.
    pub tie_break: bool,
    /// True when the blocked turn turned a level's request (see
    /// [`ComposeOptions::blocked_turn`]).
    pub turned: bool,
    /// True when the set-based tasks of some level could not all hold at once: they were
    /// relaxed by [`relaxation`](Self::relaxation) (least violation, see [`crate::planar`]).
    pub infeasible: bool,
    /// The largest uniform relaxation applied to a level's constraints (m/s; 0 when feasible).
    pub relaxation: f64,
    /// Active tasks skipped because their Jacobian, reference or activation was not finite (a
    /// composition error: the velocity is composed from the rest). A NaN activation counts;
    /// an inactive task (activation ≤ 0) contributes nothing and is not inspected.
    pub non_finite: usize,
    /// Which code path composed the stack (bit for bit the same result whichever: the fast
    /// paths are exact shortcuts of the general one). Reported by benchmarks, whose workloads
    /// must exercise the paths they claim to.
    pub path: ComposePath,
}

/// The code path that composed a stack ([`Composition::path`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ComposePath {
    /// An empty stack: zero velocity.
    #[default]
    Empty,
    /// One active equality task and no active set-based one: that task's own velocity.
    Single,
    /// The closed form of the exact method: every active constraint slack at the free
    /// velocity, or exactly one binding barrier row.
    ClosedForm,
    /// The general level-by-level composition (several constraints that may bind, several
    /// equality tasks in a level, the other methods, a non-finite task).
    General,
}

impl ComposePath {
    /// Every path, in the order of [`index`](Self::index).
    pub const ALL: [ComposePath; 4] = [
        ComposePath::Empty,
        ComposePath::Single,
        ComposePath::ClosedForm,
        ComposePath::General,
    ];

    /// The path's position in [`ALL`](Self::ALL) (for counters indexed by path).
    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }

    /// The path's name: `empty`, `single`, `closed_form`, `general`.
    pub fn name(self) -> &'static str {
        match self {
            ComposePath::Empty => "empty",
            ComposePath::Single => "single",
            ComposePath::ClosedForm => "closed_form",
            ComposePath::General => "general",
        }
    }
}

impl Composition {
    /// The composition of an empty stack: zero velocity, nothing active.
    #[inline]
    pub fn empty() -> Self {
        Self {
            velocity: Vector2::zeros(),
            active: 0,
            constraints_active: 0,
            rank: 0,
            rank_loss: false,
            sigma_min: f64::INFINITY,
            tie_break: false,
            turned: false,
            infeasible: false,
            relaxation: 0.0,
            non_finite: 0,
            path: ComposePath::Empty,
        }
    }
}

/// The velocity of one task, vₖ = Jₖ†·rate, capped at its speed limit.
pub fn task_velocity(eval: &TaskEval, pinv: &PinvOptions) -> Vector2<f64> {
    let v = if pinv.damping == Damping::None {
        match shape(&eval.jacobian) {
            Shape::Identity => eval.rate,
            Shape::Row(r) => {
                let s2 = r.norm_squared();
                let s = s2.sqrt();
                if s > pinv.threshold(s) && s > 0.0 {
                    r * (eval.rate.x / s2)
                } else {
                    Vector2::zeros()
                }
            }
            Shape::General => SmallSvd::new(&eval.jacobian).pinv(pinv).matrix * eval.rate,
        }
    } else {
        SmallSvd::new(&eval.jacobian).pinv(pinv).matrix * eval.rate
    };
    cap(v, eval.speed_limit)
}

/// The structure of a padded planar Jacobian, for closed-form fast paths.
#[derive(Clone, Copy, Debug)]
enum Shape {
    /// J = I (go-to-target, formation).
    Identity,
    /// One row r (obstacle, separation): the second row is zero.
    Row(Vector2<f64>),
    /// Anything else: through the SVD.
    General,
}

/// Whether `j` is the identity, entry by entry (`==` on nalgebra matrices folds an iterator,
/// which cost the fast paths several instructions more; the same result, −0 equal to 0).
#[inline(always)]
fn is_identity(j: &Matrix2<f64>) -> bool {
    j[(0, 0)] == 1.0 && j[(1, 1)] == 1.0 && j[(0, 1)] == 0.0 && j[(1, 0)] == 0.0
}

fn shape(j: &Matrix2<f64>) -> Shape {
    if j[(1, 0)] == 0.0 && j[(1, 1)] == 0.0 {
        Shape::Row(Vector2::new(j[(0, 0)], j[(0, 1)]))
    } else if is_identity(j) {
        Shape::Identity
    } else {
        Shape::General
    }
}

/// A set-based task's velocity in the arbitration methods (weighted sum, layered): the push-out
/// J†·max(ρ, 0), which is zero outside the boundary (a repulsive schema, never attractive).
fn repulsive_velocity(eval: &TaskEval, pinv: &PinvOptions) -> Vector2<f64> {
    let clipped = TaskEval {
        rate: eval.rate.map(|r| r.max(0.0)),
        ..*eval
    };
    task_velocity(&clipped, pinv)
}

#[inline]
fn cap(v: Vector2<f64>, limit: f64) -> Vector2<f64> {
    let n = v.norm();
    if !n.is_finite() {
        Vector2::zeros()
    } else if n > limit && limit >= 0.0 {
        if n > 0.0 { v * (limit / n) } else { v }
    } else {
        v
    }
}

fn symmetrize(p: &Matrix2<f64>) -> Matrix2<f64> {
    (p + p.transpose()) * 0.5
}

/// The null space N₁..ₖ of the stack so far. In the plane, with full activations and no
/// damping, it is always the whole plane, a line or nothing: those cases are closed-form.
#[derive(Clone, Copy, Debug)]
enum Null {
    /// N = I.
    Plane,
    /// N = t tᵀ for the unit vector t.
    Line(Vector2<f64>),
    /// N = 0.
    Nothing,
    /// Partial activations or damping: N is only known as a matrix.
    General,
}

/// Rank and truncation threshold τ = rtol·σ_max(J) of a task's own Jacobian.
fn own_rank(j: &Matrix2<f64>, opts: &PinvOptions) -> (usize, f64, Option<Vector2<f64>>) {
    match shape(j) {
        Shape::Identity => (2, opts.threshold(1.0), None),
        Shape::Row(r) => {
            let s = r.norm();
            let t = opts.threshold(s);
            (usize::from(s > t && s > 0.0), t, Some(r))
        }
        Shape::General => {
            let svd = SmallSvd::new(j);
            let t = opts.threshold(svd.sigma_max());
            (svd.rank(t), t, None)
        }
    }
}

/// Tracks the augmented null-space projector N₁..ₖ down a stack.
#[derive(Clone, Copy, Debug)]
struct Projector {
    /// N₁..ₖ with partial activations (what the composition uses).
    p: Matrix2<f64>,
    /// Structure of `p`.
    null: Null,
    /// N₁..ₖ with every active task taken as fully active (what the rank report uses); equal to
    /// `p` until a partial activation occurs.
    p_full: Matrix2<f64>,
    partial: bool,
    rank: usize,
    rank_loss: bool,
    sigma_min: f64,
}

impl Projector {
    fn new() -> Self {
        Self {
            p: Matrix2::identity(),
            null: Null::Plane,
            p_full: Matrix2::identity(),
            partial: false,
            rank: 0,
            rank_loss: false,
            sigma_min: f64::INFINITY,
        }
    }

    /// Where the velocity `v` (the composition so far) may still move: the affine set
    /// v + range(N) of the fully active tasks' projector (partial activations count as full
    /// here).
    fn subspace(&self, v: Vector2<f64>) -> crate::planar::Subspace {
        use crate::planar::Subspace;
        match self.null {
            Null::Plane => Subspace::Plane,
            Null::Line(t) => Subspace::Line { point: v, dir: t },
            Null::Nothing => Subspace::Point(v),
            Null::General => {
                // Rank of the binary projector: its trace (its eigenvalues are 0 or 1).
                let p = &self.p_full;
                let tr = p.trace();
                if tr > 1.5 {
                    Subspace::Plane
                } else if tr > 0.5 {
                    // The column of t tᵀ with the larger norm is a multiple of t.
                    let (c0, c1) = (p.column(0).into_owned(), p.column(1).into_owned());
                    let c = if c0.norm_squared() >= c1.norm_squared() {
                        c0
                    } else {
                        c1
                    };
                    let n = c.norm();
                    if n > 0.0 {
                        Subspace::Line {
                            point: v,
                            dir: c / n,
                        }
                    } else {
                        Subspace::Plane
                    }
                } else {
                    Subspace::Point(v)
                }
            }
        }
    }

    /// Applies a set-based task: the minimal correction v ← v + a (J N)†(ρ − J v), which makes
    /// J v = ρ exactly when a = 1 and J N has full row rank, then removes J's row space from N.
    fn constrain(
        &mut self,
        jacobian: &Matrix2<f64>,
        rate: &Vector2<f64>,
        a: f64,
        v: &mut Vector2<f64>,
        opts: &PinvOptions,
    ) {
        let residual = rate - jacobian * *v;
        let correction = match (self.null, shape(jacobian)) {
            (Null::Nothing, _) => Vector2::zeros(),
            (Null::Plane, Shape::Row(r)) if opts.damping == Damping::None => {
                let s2 = r.norm_squared();
                let s = s2.sqrt();
                if s > opts.threshold(s) && s > 0.0 {
                    r * (residual.x / s2)
                } else {
                    Vector2::zeros()
                }
            }
            (Null::Line(t), Shape::Row(r)) if opts.damping == Damping::None => {
                // J N = (r·t) tᵀ: (J N)† = t / (r·t).
                let s = r.dot(&t);
                if s.abs() > opts.threshold(r.norm()) {
                    t * (residual.x / s)
                } else {
                    Vector2::zeros()
                }
            }
            _ => {
                let threshold = own_rank(jacobian, opts).1;
                SmallSvd::new(&(jacobian * self.p))
                    .pinv_above(threshold, opts)
                    .matrix
                    * residual
            }
        };
        let correction = correction * a;
        if correction.iter().all(|x| x.is_finite()) {
            *v += correction;
        }
        self.push(jacobian, a, opts);
    }

    /// Adds the equality task `e` of activation `a` to the composition `v` (v ← v + N·vₑ·a,
    /// vₑ its own velocity) and removes its row space from N: what
    /// `*v += self.p * task_velocity(e, pinv) * a` then `self.push(&e.jacobian, a, pinv)` do,
    /// bit for bit. The commonest case, a fully active J = I task (go-to-target, formation) on
    /// the whole plane without damping, is closed-form: N = I before and N = 0 after, rank 2,
    /// σ = 1, and I·c·1 for c = cap(ρ) is (cₓ + 0·c_y, 0·cₓ + c_y), the product's own sums
    /// (signed zeros included), without the pseudoinverse and projector updates.
    #[inline]
    fn add_equality(&mut self, e: &TaskEval, a: f64, v: &mut Vector2<f64>, pinv: &PinvOptions) {
        if a == 1.0
            && matches!(self.null, Null::Plane)
            && pinv.damping == Damping::None
            && is_identity(&e.jacobian)
        {
            let c = cap(e.rate, e.speed_limit);
            *v += Vector2::new(c.x + 0.0 * c.y, 0.0 * c.x + c.y);
            self.null = Null::Nothing;
            self.p = Matrix2::zeros();
            self.p_full = self.p;
            self.sigma_min = self.sigma_min.min(1.0);
            self.rank += 2;
            return;
        }
        *v += self.p * task_velocity(e, pinv) * a;
        self.push(&e.jacobian, a, pinv);
    }

    /// Removes the row space of J·N (scaled by activation `a`) from N. Singular values of J·N
    /// are truncated relative to σ_max(J), not σ_max(J·N): a row of J that is (numerically)
    /// in the span of the rows above leaves a round-off residue in J·N that must not count as
    /// a new direction.
    fn push(&mut self, jacobian: &Matrix2<f64>, a: f64, opts: &PinvOptions) {
        let (own, threshold, row) = own_rank(jacobian, opts);
        if a == 1.0
            && !self.partial
            && opts.damping == Damping::None
            && let Some(added) = self.push_closed_form(jacobian, row, threshold)
        {
            if added < own {
                self.rank_loss = true;
            }
            self.rank += added;
            self.p_full = self.p;
            return;
        }
        self.null = Null::General;
        if a != 1.0 {
            self.partial = true;
        }
        let svd = SmallSvd::new(&(jacobian * self.p));
        // N ← N − a·N P N, P the projector onto the row space of J N. For a projector N (full
        // activations above) N P N = P and this is the exact N − a P; for a partial N it keeps
        // 0 ⪯ N ⪯ I (N − aNPN = N^½(I − a N^½PN^½)N^½), where N − aP could turn negative.
        let pr = svd.row_space_projector_above(threshold);
        self.p = symmetrize(&(self.p - self.p * pr * self.p * a));
        // Rank report on the binary stack.
        let full = SmallSvd::new(&(jacobian * self.p_full));
        let r = full.rank(threshold);
        if r < own {
            self.rank_loss = true;
        }
        for &s in &full.sigma {
            if s > threshold && s > 0.0 {
                self.sigma_min = self.sigma_min.min(s);
            }
        }
        self.rank += r;
        self.p_full = symmetrize(&(self.p_full - full.row_space_projector_above(threshold)));
        if self.rank >= 2 {
            // The null space is exhausted: N₁..ₖ is 0 in exact arithmetic, where the update
            // leaves a round-off residue (about 10⁻¹⁶). Through that residue an ill-conditioned
            // lower task (a velocity of 10⁷ m/s) would still move v by 10⁻⁹ and break an
            // active constraint beyond CONSTRAINT_TOLERANCE, and `keep_inside` would then
            // return the level's solution instead: what the closed forms' exact 0 never do.
            self.p_full = Matrix2::zeros();
            if !self.partial {
                self.null = Null::Nothing;
                self.p = Matrix2::zeros();
            }
        }
    }

    /// The closed-form update for a fully active task; returns the rank it added, or `None`
    /// when the general path is needed.
    fn push_closed_form(
        &mut self,
        j: &Matrix2<f64>,
        row: Option<Vector2<f64>>,
        threshold: f64,
    ) -> Option<usize> {
        match (self.null, row) {
            (Null::Nothing, _) => Some(0),
            (Null::Plane, Some(r)) => {
                let s = r.norm();
                if s > threshold && s > 0.0 {
                    let t = Vector2::new(-r.y, r.x) / s;
                    self.null = Null::Line(t);
                    self.p = t * t.transpose();
                    self.sigma_min = self.sigma_min.min(s);
                    Some(1)
                } else {
                    Some(0)
                }
            }
            (Null::Line(t), _) => {
                // J N = (J t) tᵀ has the single singular value |J t|.
                let s = (j * t).norm();
                if s > threshold {
                    self.null = Null::Nothing;
                    self.p = Matrix2::zeros();
                    self.sigma_min = self.sigma_min.min(s);
                    Some(1)
                } else {
                    Some(0)
                }
            }
            (Null::Plane, None) if is_identity(j) => {
                self.null = Null::Nothing;
                self.p = Matrix2::zeros();
                self.sigma_min = self.sigma_min.min(1.0);
                Some(2)
            }
            _ => None,
        }
    }
}

/// Reusable scratch of [`Composer::compose`]: per-task activations, the constraint planes of
/// the set-based levels and the equality parts of the levels. Keep one per thread; once it has
/// grown to the largest stack seen, composing allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct Composer {
    /// Effective activation of every task after the gating.
    effective: Vec<f64>,
    /// Per task: bit r set when row r is an active constraint.
    active_rows: Vec<u8>,
    /// Per task: the reference ρ with the level's relaxation applied (set-based tasks).
    relaxed: Vec<Vector2<f64>>,
    /// Constraint planes of the set-based levels seen so far (relaxed), and their owners.
    planes: Vec<HalfPlane>,
    owners: Vec<(u32, u8)>,
    /// Planes with activation 1 (the ones the line search keeps).
    strict: Vec<bool>,
    bisectors: Vec<HalfPlane>,
    /// The planes relative to the speed disc's centre, when it is not 0 ([`project_about`]).
    shifted: Vec<HalfPlane>,
    /// Per level: its equality part (one task, or the stacked least-squares task of several).
    equality: Vec<Option<(TaskEval, f64)>>,
}

/// The one active equality task of a stack whose other tasks are all inactive (activation
/// ≤ 0), if there is exactly one. An inactive task contributes nothing and is not inspected
/// (its Jacobian may be anything); a NaN activation disqualifies the stack, whose general
/// path counts it as a composition error. The task found may itself be non-finite: the
/// caller checks.
#[inline]
fn lone_equality(evals: &[TaskEval]) -> Option<&TaskEval> {
    let mut found = None;
    for e in evals {
        if e.activation > 0.0 || e.activation.is_nan() {
            // Active, or a NaN activation.
            if found.is_some() || e.kind != TaskKind::Equality {
                return None;
            }
            found = Some(e);
        }
    }
    found
}

/// Which rows of a padded Jacobian are used: 1 when the second row is zero, else 2.
fn rows_of(j: &Matrix2<f64>) -> usize {
    if j[(1, 0)] == 0.0 && j[(1, 1)] == 0.0 {
        1
    } else {
        2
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

#[inline]
fn finite_eval(e: &TaskEval) -> bool {
    let j = &e.jacobian;
    // One test for the common case: a sum of finite numbers is finite unless it overflows, and
    // a NaN or infinity anywhere makes it non-finite; only then look entry by entry.
    let sum = j[(0, 0)] + j[(0, 1)] + j[(1, 0)] + j[(1, 1)] + e.rate.x + e.rate.y + e.activation;
    // `sum − sum == 0` is `sum.is_finite()` in two instructions (∞ − ∞ and NaN − NaN are NaN),
    // where `is_finite` compiles to bit tests.
    finite(sum)
        || (j.iter().all(|x| x.is_finite())
            && e.rate.iter().all(|x| x.is_finite())
            && e.activation.is_finite())
}

/// The least-squares task of several equality tasks of one level: rows √aₖ·Jₖ, √aₖ·ρₖ stacked
/// and reduced by Givens rotations to a 2 × 2 upper-triangular R and its right-hand side, which
/// have the same least-squares solution and the same row space. The speed limit is the
/// smallest of the tasks'.
fn stacked(evals: &[TaskEval], effective: &[f64]) -> TaskEval {
    let mut r: Matrix2<f64> = Matrix2::zeros();
    let mut y: Vector2<f64> = Vector2::zeros();
    let mut limit = f64::INFINITY;
    for (e, &a) in evals.iter().zip(effective) {
        if a <= 0.0 || e.kind != TaskKind::Equality {
            continue;
        }
        limit = limit.min(e.speed_limit);
        let w = a.sqrt();
        for row in 0..rows_of(&e.jacobian) {
            let mut new = [
                e.jacobian[(row, 0)] * w,
                e.jacobian[(row, 1)] * w,
                e.rate[row] * w,
            ];
            for k in 0..2 {
                let (rk, nk): (f64, f64) = (r[(k, k)], new[k]);
                let rho = rk.hypot(nk);
                if rho == 0.0 {
                    continue;
                }
                let (c, s) = (rk / rho, nk / rho);
                for col in k..2 {
                    let (a0, b0) = (r[(k, col)], new[col]);
                    r[(k, col)] = c * a0 + s * b0;
                    new[col] = -s * a0 + c * b0;
                }
                let (a0, b0) = (y[k], new[2]);
                y[k] = c * a0 + s * b0;
                new[2] = -s * a0 + c * b0;
            }
        }
    }
    TaskEval {
        jacobian: r,
        rate: y,
        activation: 1.0,
        kind: TaskKind::Equality,
        speed_limit: limit,
        weight: 1.0,
    }
}

/// The tie-break's tangential addition for set-based task `e` (one row) against `candidate`,
/// or `None` when the candidate's tangential part is already large enough; its sign from the
/// motion hint `motion` where that has a tangential part, else from the candidate's, else the
/// passing side (the module docs, "Tie-break").
fn tie_break(
    e: &TaskEval,
    candidate: &Vector2<f64>,
    motion: Vector2<f64>,
    opts: &ComposeOptions,
) -> Option<Vector2<f64>> {
    let row = Vector2::new(e.jacobian[(0, 0)], e.jacobian[(0, 1)]);
    let speed = candidate.norm();
    let rn = row.norm();
    if rows_of(&e.jacobian) != 1 || rn <= 0.0 || speed <= 0.0 || opts.tie_break_ratio <= 0.0 {
        return None;
    }
    let t = Vector2::new(-row.y, row.x) / rn;
    let ct = t.dot(candidate);
    let floor = opts.tie_break_ratio * speed;
    if ct.abs() >= floor {
        return None;
    }
    let cm = t.dot(&motion);
    let sign = if cm.abs() > TIE_ZERO_RATIO * speed {
        cm.signum()
    } else if ct.abs() <= TIE_ZERO_RATIO * speed {
        opts.passing_side.sign()
    } else {
        ct.signum()
    };
    Some(t * ((sign * floor - ct) * e.activation))
}

/// The blocked turn's change of `candidate`, given the level's solution `solved` for it, or
/// `None` when it is not blocked (or the turn is off).
fn blocked_turn(
    solved: &Vector2<f64>,
    candidate: &Vector2<f64>,
    opts: &ComposeOptions,
) -> Option<Vector2<f64>> {
    let c2 = candidate.norm_squared();
    if opts.blocked_turn <= 0.0 || c2 <= 0.0 || !c2.is_finite() {
        return None;
    }
    let progress = solved.dot(candidate) / c2;
    if progress >= BLOCKED_PROGRESS || progress.is_nan() {
        return None;
    }
    let share = ((BLOCKED_PROGRESS - progress) / BLOCKED_PROGRESS).min(1.0);
    // Keeping the other on the left (counter-clockwise round it) is a turn to the right.
    let angle = -opts.passing_side.sign() * opts.blocked_turn * share;
    let (sin, cos) = angle.sin_cos();
    let turned = Vector2::new(
        cos * candidate.x - sin * candidate.y,
        sin * candidate.x + cos * candidate.y,
    );
    Some(turned - candidate)
}

/// The task's Jacobian and reference restricted to its active rows `mask` (rows not in the
/// mask zeroed), or the task itself when every row is active.
fn restricted(e: &TaskEval, mask: u8, rate: Vector2<f64>) -> (Matrix2<f64>, Vector2<f64>) {
    let mut j = e.jacobian;
    let mut r = rate;
    for row in 0..2 {
        if mask & (1 << row) == 0 {
            j.row_mut(row).fill(0.0);
            r[row] = 0.0;
        }
    }
    (j, r)
}

/// The point of the segment from `anchor` (feasible) to `v` farthest towards `v` that keeps
/// every strict plane (within [`CONSTRAINT_TOLERANCE`]) and |· − `centre`| ≤ `radius`; `v`
/// itself when it is feasible.
///
/// The point is `anchor + (v − anchor)·s`. When the anchor is far larger than `v` (a level's
/// solution for an ill-conditioned lower task's candidate of 10⁸ m/s, whose components the
/// null-space projection then removed), that sum rounds at the anchor's scale and can land
/// outside a plane by more than the tolerance; the same point is then taken from the other
/// end, `v + (anchor − v)·t`, t = 1 − s found directly, whose rounding is at the scale of `v`
/// ([`keep_inside_from_v`]).
fn keep_inside(
    planes: &[HalfPlane],
    strict: &[bool],
    anchor: Vector2<f64>,
    v: Vector2<f64>,
    radius: f64,
    centre: Vector2<f64>,
) -> (Vector2<f64>, bool) {
    let mut s = 1.0f64;
    for (p, _) in planes.iter().zip(strict).filter(|(_, s)| **s) {
        if let Some((at_anchor, denom, _)) = violation(p, &anchor, &v) {
            s = s.min(at_anchor / denom);
        }
    }
    if radius.is_finite() && (v - centre).norm() > radius * (1.0 + CONSTRAINT_TOLERANCE) {
        // |a + s d| = R for the largest s ∈ [0, 1], a the anchor about the centre.
        let d = v - anchor;
        let a = anchor - centre;
        let (a2, ad, d2) = (a.norm_squared(), a.dot(&d), d.norm_squared());
        if d2 > 0.0 {
            let disc = (ad * ad - d2 * (a2 - radius * radius)).max(0.0);
            let root = (-ad + disc.sqrt()) / d2;
            if root.is_finite() {
                s = s.min(root.max(0.0));
            }
        }
    }
    if s < 1.0 {
        let point = anchor + (v - anchor) * s.max(0.0);
        if outside(planes, strict, &point) {
            return (
                keep_inside_from_v(planes, strict, anchor, v, radius, centre),
                true,
            );
        }
        (point, true)
    } else {
        (v, false)
    }
}

/// `v` within the speed bound's disc about `centre`: the disc's closest point (`cap` about
/// the centre; `cap` itself, bit for bit, about 0).
#[inline(always)]
fn cap_about(v: Vector2<f64>, centre: Vector2<f64>, bound: f64) -> Vector2<f64> {
    if centre.x == 0.0 && centre.y == 0.0 {
        cap(v, bound)
    } else {
        centre + cap(v - centre, bound)
    }
}

/// The level problem ([`crate::planar::project_in`]) with the speed disc |v − `centre`| ≤
/// `radius`: solved for w = v − centre against the planes about the centre (in `shifted`),
/// then moved back. About 0, or without a disc, the problem itself, bit for bit.
#[allow(
    clippy::too_many_arguments,
    reason = "the level problem's inputs and the composer's two scratch buffers"
)]
fn project_about(
    planes: &[HalfPlane],
    hard: usize,
    preferred: Vector2<f64>,
    radius: f64,
    centre: Vector2<f64>,
    subspace: Subspace,
    bisectors: &mut Vec<HalfPlane>,
    shifted: &mut Vec<HalfPlane>,
) -> crate::planar::Projection {
    if radius == f64::INFINITY || (centre.x == 0.0 && centre.y == 0.0) {
        return crate::planar::project_in(planes, hard, preferred, radius, subspace, bisectors);
    }
    shifted.clear();
    shifted.extend(planes.iter().map(|p| p.about(&centre)));
    let mut sol = crate::planar::project_in(
        shifted,
        hard,
        preferred - centre,
        radius,
        subspace.about(&centre),
        bisectors,
    );
    sol.velocity += centre;
    sol
}

/// How far `v` is outside the plane `p`, when by more than [`CONSTRAINT_TOLERANCE`]: (n·anchor
/// − b clamped at 0, that less n·v − b, n·v − b), where the difference is positive. The
/// fraction of the segment from the anchor to `v` that keeps the plane is the first over the
/// second.
#[inline(always)]
fn violation(p: &HalfPlane, anchor: &Vector2<f64>, v: &Vector2<f64>) -> Option<(f64, f64, f64)> {
    let tol = CONSTRAINT_TOLERANCE * (1.0 + p.bound.abs());
    let at_v = p.normal.dot(v) - p.bound;
    if at_v < -tol {
        let at_anchor = (p.normal.dot(anchor) - p.bound).max(0.0);
        let denom = at_anchor - at_v;
        if denom > 0.0 {
            return Some((at_anchor, denom, at_v));
        }
    }
    None
}

/// Whether `point` is outside a strict plane by more than [`CONSTRAINT_TOLERANCE`].
fn outside(planes: &[HalfPlane], strict: &[bool], point: &Vector2<f64>) -> bool {
    planes.iter().zip(strict).any(|(p, &s)| {
        s && p.normal.dot(point) - p.bound < -CONSTRAINT_TOLERANCE * (1.0 + p.bound.abs())
    })
}

/// [`keep_inside`]'s point, as `v + (anchor − v)·t` with the least t ∈ [0, 1] that keeps every
/// strict plane and the radius: per plane t = −(n·v − b)/(n·anchor − n·v) (the same fraction
/// as `1 − s`), for the radius the smaller root of |w + t e|² = R², w = v − `centre`,
/// e = anchor − v, in the form without cancellation, (|w|² − R²)/(−w·e + √((w·e)² −
/// |e|²(|w|² − R²))).
fn keep_inside_from_v(
    planes: &[HalfPlane],
    strict: &[bool],
    anchor: Vector2<f64>,
    v: Vector2<f64>,
    radius: f64,
    centre: Vector2<f64>,
) -> Vector2<f64> {
    let mut t = 0.0f64;
    for (p, _) in planes.iter().zip(strict).filter(|(_, s)| **s) {
        if let Some((_, denom, at_v)) = violation(p, &anchor, &v) {
            t = t.max(-at_v / denom);
        }
    }
    let e = anchor - v;
    let w = v - centre;
    if radius.is_finite() && w.norm() > radius * (1.0 + CONSTRAINT_TOLERANCE) {
        let (c, b, a) = (
            w.norm_squared() - radius * radius,
            w.dot(&e),
            e.norm_squared(),
        );
        let q = -b + (b * b - a * c).max(0.0).sqrt();
        if q > 0.0 && (c / q).is_finite() {
            t = t.max(c / q);
        }
    }
    v + e * t.min(1.0)
}

/// What the gating of the set-based levels decided.
struct Gate {
    /// The tie-break's addition to the candidate.
    delta: Vector2<f64>,
    /// Index of the last active set-based task (the tie-break is added after it).
    last_set: Option<usize>,
    kept: usize,
    tie: bool,
    infeasible: bool,
    relaxation: f64,
    /// The solution of the last set-based level (feasible for every level's constraints).
    anchor: Option<Vector2<f64>>,
}

impl Composer {
    /// An empty composer; it grows to the stacks it composes.
    pub fn new() -> Self {
        Self::default()
    }

    /// A composer with room for stacks of `tasks` tasks (two constraint rows each) in `levels`
    /// levels: composing such stacks never allocates.
    pub fn with_capacity(tasks: usize, levels: usize) -> Self {
        Self {
            effective: Vec::with_capacity(tasks),
            active_rows: Vec::with_capacity(tasks),
            relaxed: Vec::with_capacity(tasks),
            planes: Vec::with_capacity(2 * tasks),
            owners: Vec::with_capacity(2 * tasks),
            strict: Vec::with_capacity(2 * tasks),
            bisectors: Vec::with_capacity(2 * tasks),
            shifted: Vec::with_capacity(2 * tasks),
            equality: Vec::with_capacity(levels),
        }
    }

    /// Composes `stack` (highest level first) into one velocity; see the module docs. Never
    /// fails: a non-finite task is skipped and counted in [`Composition::non_finite`], and the
    /// velocity is always finite.
    ///
    /// # Example: eq. 48 for a vehicle inside the safety distance
    /// ```
    /// use nalgebra::Vector2;
    /// use towfleet_task::{BarrierParams, Composer, ComposeOptions, ObstacleTask, Stack, TargetTask, Task, TaskContext};
    /// let ctx = TaskContext::at(Vector2::new(0.0, 0.3)); // 0.3 m from the centre, d = 0.5
    /// let obstacle = ObstacleTask { centre: Vector2::zeros(), params: BarrierParams::default() };
    /// let target = TargetTask { target: Vector2::new(2.0, 0.3), gain: 1.0, speed_max: 10.0 };
    /// let stack = Stack::from_levels(&[&[obstacle.evaluate(&ctx)], &[target.evaluate(&ctx)]]);
    /// let c = Composer::new().compose(&stack, &ComposeOptions::default());
    /// // v₁ = r̂Λ(d − σ) = (0, 0.2); N₁v₂ = (I − r̂r̂ᵀ)(2, 0) = (2, 0).
    /// assert!((c.velocity - Vector2::new(2.0, 0.2)).norm() < 1e-12);
    /// ```
    #[inline]
    pub fn compose(&mut self, stack: &Stack, opts: &ComposeOptions) -> Composition {
        let evals = stack.evals();
        if evals.is_empty() {
            return Composition::empty();
        }
        // Fast path: one active equality task and no active set-based one (the common case of
        // a vehicle with nothing near, or only barriers outside their band) composes to that
        // task's own velocity under every method (times its weight in the weighted sum).
        if let Some(e) = lone_equality(evals)
            && let Some(mut c) = single(e, opts)
        {
            // The closest velocity within the speed bound is the capped one.
            let bound = stack.speed_bound();
            if bound < f64::INFINITY {
                c.velocity = cap_about(c.velocity, stack.speed_centre(), bound);
            }
            c.path = ComposePath::Single;
            return c;
        }
        // The all-slack stack without the general set-up, for stacks of at most
        // SLACK_PATH_TASKS tasks: a longer one (a vehicle in a crowd) seldom has every barrier
        // slack, and the attempt would only add to the general path's work.
        if opts.method == Method::Exact
            && opts.pinv.damping == Damping::None
            && evals.len() <= SLACK_PATH_TASKS
            && let Some(c) = slack_closed_form(stack)
        {
            return c;
        }
        // The other methods' results are built from `Composition::empty()`: path General.
        self.compose_beyond_closed_forms(stack, opts)
    }

    /// [`compose`](Self::compose) without trying its closed forms first: for a stack that
    /// neither answers (one whose [`SlackCheck::over`] returned `None`), `compose`'s result
    /// bit for bit, without the closed forms' tests made again; for any other stack, the
    /// general path's composition (the closed forms' up to rounding).
    #[inline(never)]
    pub fn compose_beyond_closed_forms(
        &mut self,
        stack: &Stack,
        opts: &ComposeOptions,
    ) -> Composition {
        if stack.is_empty() {
            return Composition::empty();
        }
        let mut c = self.compose_stack(stack, opts);
        if c.path == ComposePath::Empty {
            c.path = ComposePath::General;
        }
        c
    }

    /// The general path alone: [`compose`](Self::compose)'s result, bit for bit, for a stack
    /// none of whose closed forms applies (one for which [`SlackCheck::compose_over`] returned
    /// [`SlackOutcome::General`]); for any other stack, the general path's composition (the
    /// closed forms' up to rounding).
    #[inline(never)]
    pub fn compose_general(&mut self, stack: &Stack, opts: &ComposeOptions) -> Composition {
        if stack.is_empty() {
            return Composition::empty();
        }
        let mut c = self.general(stack, opts);
        if c.path == ComposePath::Empty {
            c.path = ComposePath::General;
        }
        c
    }

    /// Activates binding set-based task `k` (`e`) of a level solved as `sol`: its effective
    /// activation, its reference relaxed by the level's relaxation if the level was
    /// infeasible, and its Jacobian and reference restricted to its binding rows.
    fn activate(
        &mut self,
        k: usize,
        e: &TaskEval,
        sol: &crate::planar::Projection,
    ) -> (Matrix2<f64>, Vector2<f64>) {
        self.effective[k] = e.activation.clamp(0.0, 1.0);
        if !sol.feasible() {
            for row in 0..2 {
                let rn = e.jacobian.row(row).norm();
                self.relaxed[k][row] = e.rate[row] - sol.relaxation * rn;
            }
        }
        restricted(e, self.active_rows[k], self.relaxed[k])
    }

    /// [`compose`](Self::compose) beyond its one-task fast path.
    fn compose_stack(&mut self, stack: &Stack, opts: &ComposeOptions) -> Composition {
        // The exact method with no constraint binding at v_free (barriers in their band but
        // slack: the commonest stack near obstacles) composes to v_free, which the equality
        // parts give by themselves.
        if opts.method == Method::Exact
            && let Some(mut c) = fast_exact(stack, opts)
        {
            c.path = ComposePath::ClosedForm;
            return c;
        }
        self.general(stack, opts)
    }

    /// [`compose_stack`](Self::compose_stack) without its closed forms: the general path.
    fn general(&mut self, stack: &Stack, opts: &ComposeOptions) -> Composition {
        if opts.method == Method::Exact
            && let Some(c) = self.exact_barriers(stack, opts)
        {
            return c;
        }
        self.general_levels(stack, opts)
    }

    /// The exact method's general path for a planner's stack: one level of set-based tasks
    /// over one fully active J = I equality task with a finite reference. What
    /// [`general_levels`](Self::general_levels) does for it (its `exact_levels`, the levels
    /// written out for these two), the same operations in the same order, without its
    /// per-task and per-level bookkeeping (activations, references, equality parts);
    /// `None` for any other stack. `exact_barriers_is_the_general_path_bit_for_bit` checks
    /// it against `general_levels`.
    fn exact_barriers(&mut self, stack: &Stack, opts: &ComposeOptions) -> Option<Composition> {
        if stack.level_count() != 2 {
            return None;
        }
        let evals = stack.evals();
        let own_range = stack.level_range(1);
        if own_range.len() != 1 {
            return None;
        }
        let nb = own_range.start;
        let own = &evals[nb];
        if own.kind != TaskKind::Equality
            || own.activation != 1.0
            || !is_identity(&own.jacobian)
            || !finite_eval(own)
        {
            return None;
        }
        let barriers = &evals[..nb];
        if barriers.iter().any(|e| e.kind != TaskKind::SetBased) {
            return None;
        }
        let radius = stack.speed_bound();
        let centre = stack.speed_centre();
        let mut proj = Projector::new();
        let mut velocity = Vector2::zeros();
        let (mut kept, mut tie, mut turned, mut infeasible) = (0, false, false, false);
        let mut relaxation = 0.0f64;
        let mut anchor: Option<Vector2<f64>> = None;
        let mut non_finite = 0;
        self.planes.clear();
        self.owners.clear();
        self.strict.clear();
        // The level's planes: every active finite barrier's rows (a non-finite one counted).
        for (k, e) in barriers.iter().enumerate() {
            if e.activation <= 0.0 {
                continue;
            }
            if !finite_eval(e) {
                non_finite += 1;
                continue;
            }
            let strict = e.activation.clamp(0.0, 1.0) >= 1.0;
            for row in 0..rows_of(&e.jacobian) {
                let r = Vector2::new(e.jacobian[(row, 0)], e.jacobian[(row, 1)]);
                if let Some(hp) = HalfPlane::from_row(r, e.rate[row]) {
                    self.planes.push(hp);
                    self.owners.push((k as u32, row as u8));
                    self.strict.push(strict);
                }
            }
        }
        if !self.planes.is_empty() {
            // The velocity task alone: the candidate.
            let mut candidate = Vector2::zeros();
            candidate += Matrix2::identity() * task_velocity(own, &opts.pinv) * 1.0;
            let subspace = proj.subspace(velocity);
            // The binding rows of each barrier, then the barriers in level order.
            self.active_rows.clear();
            self.active_rows.resize(nb, 0);
            let level = self.solve_level(stack, 0, candidate, subspace, opts);
            let (sol, delta) = (level.sol, level.delta);
            turned = level.turned;
            tie = level.tie;
            if !sol.feasible() {
                infeasible = true;
                relaxation = relaxation.max(sol.relaxation);
            }
            let mut last = None;
            for (k, e) in barriers.iter().enumerate() {
                let mask = self.active_rows[k];
                if mask == 0 {
                    continue;
                }
                let a = e.activation.clamp(0.0, 1.0);
                let mut rate = e.rate;
                if !sol.feasible() {
                    for row in 0..2 {
                        let rn = e.jacobian.row(row).norm();
                        rate[row] = e.rate[row] - sol.relaxation * rn;
                    }
                }
                let (j, r) = restricted(e, mask, rate);
                proj.constrain(&j, &r, a, &mut velocity, &opts.pinv);
                kept += 1;
                last = Some(k);
            }
            if last.is_some() {
                velocity += proj.p * delta;
            }
            anchor = Some(sol.velocity);
        }
        proj.add_equality(own, 1.0, &mut velocity, &opts.pinv);
        if !velocity.iter().all(|x| x.is_finite()) {
            velocity = anchor.unwrap_or_else(Vector2::zeros);
        }
        if let Some(anchor) = anchor {
            velocity = keep_inside(&self.planes, &self.strict, anchor, velocity, radius, centre).0;
        }
        Some(Composition {
            velocity,
            active: kept + 1,
            constraints_active: kept,
            rank: proj.rank,
            rank_loss: proj.rank_loss,
            sigma_min: proj.sigma_min,
            tie_break: tie,
            turned,
            infeasible,
            relaxation,
            non_finite,
            path: ComposePath::General,
        })
    }

    /// The general path, level by level, for any stack and method.
    fn general_levels(&mut self, stack: &Stack, opts: &ComposeOptions) -> Composition {
        let evals = stack.evals();
        let n = evals.len();
        self.effective.clear();
        self.effective.resize(n, 0.0);
        self.active_rows.clear();
        self.active_rows.resize(n, 0);
        self.relaxed.clear();
        self.relaxed.extend(evals.iter().map(|e| e.rate));
        let mut non_finite = 0;
        for (k, e) in evals.iter().enumerate() {
            if e.activation <= 0.0 {
                // Inactive: contributes nothing, whatever its Jacobian.
            } else if finite_eval(e) {
                self.effective[k] = e.activation.clamp(0.0, 1.0);
            } else {
                non_finite += 1;
            }
        }
        // The equality part of every level.
        self.equality.clear();
        for l in 0..stack.level_count() {
            let range = stack.level_range(l);
            let eq = count_equality(&evals[range.clone()], &self.effective[range.clone()]);
            self.equality.push(match eq {
                EqualityCount::None => None,
                EqualityCount::One(i) => {
                    let k = range.start + i;
                    Some((evals[k], self.effective[k]))
                }
                EqualityCount::Many => {
                    Some((stacked(&evals[range.clone()], &self.effective[range]), 1.0))
                }
            });
        }
        if opts.method == Method::Exact {
            return self.exact_levels(stack, opts, non_finite);
        }
        let gate = self.gate(stack, opts);
        let effective = &self.effective;
        let mut proj = Projector::new();
        let mut velocity = Vector2::zeros();
        let mut active = 0;
        match opts.method {
            Method::Exact => {
                for l in 0..stack.level_count() {
                    for k in stack.level_range(l) {
                        let e = &evals[k];
                        let a = effective[k];
                        if a > 0.0 && e.kind == TaskKind::SetBased {
                            active += 1;
                            let (j, r) = restricted(e, self.active_rows[k], self.relaxed[k]);
                            proj.constrain(&j, &r, a, &mut velocity, &opts.pinv);
                        }
                        if Some(k) == gate.last_set {
                            velocity += proj.p * gate.delta;
                        }
                    }
                    if let Some((e, a)) = &self.equality[l]
                        && *a > 0.0
                    {
                        active += eq_tasks(evals, effective, stack.level_range(l));
                        proj.add_equality(e, *a, &mut velocity, &opts.pinv);
                    }
                }
            }
            Method::Nested => {
                let mut acc = Vector2::zeros();
                for l in (0..stack.level_count()).rev() {
                    if let Some((e, a)) = &self.equality[l]
                        && *a > 0.0
                    {
                        acc = nested_step(e, &e.jacobian, &e.rate, *a, acc, &opts.pinv);
                    }
                    for k in stack.level_range(l).rev() {
                        if Some(k) == gate.last_set {
                            acc += gate.delta;
                        }
                        let e = &evals[k];
                        let a = effective[k];
                        if a > 0.0 && e.kind == TaskKind::SetBased {
                            let (j, r) = restricted(e, self.active_rows[k], self.relaxed[k]);
                            acc = nested_step(e, &j, &r, a, acc, &opts.pinv);
                        }
                    }
                }
                velocity = acc;
                active = self.rank_report(stack, &mut proj, &opts.pinv);
            }
            Method::WeightedSum => {
                for (k, e) in evals.iter().enumerate() {
                    let a = effective[k];
                    if a > 0.0 {
                        let own = if e.kind == TaskKind::SetBased {
                            repulsive_velocity(e, &opts.pinv)
                        } else {
                            task_velocity(e, &opts.pinv)
                        };
                        velocity += own * (a * e.weight);
                    }
                }
                if gate.last_set.is_some() {
                    velocity += gate.delta;
                }
                active = self.rank_report(stack, &mut proj, &opts.pinv);
            }
            Method::Layered => {
                velocity = layered(evals, effective, opts);
                active = self.rank_report(stack, &mut proj, &opts.pinv);
            }
        }
        if !velocity.iter().all(|x| x.is_finite()) {
            velocity = gate.anchor.unwrap_or_else(Vector2::zeros);
        }
        // The null-space methods keep the set-based levels' constraints: a recomposition that
        // left their feasible set stops at its edge.
        if matches!(opts.method, Method::Exact | Method::Nested)
            && let Some(anchor) = gate.anchor
        {
            velocity = keep_inside(
                &self.planes,
                &self.strict,
                anchor,
                velocity,
                stack.speed_bound(),
                stack.speed_centre(),
            )
            .0;
        }
        Composition {
            velocity,
            active,
            constraints_active: gate.kept,
            rank: proj.rank,
            rank_loss: proj.rank_loss,
            sigma_min: proj.sigma_min,
            tie_break: gate.tie,
            turned: false,
            infeasible: gate.infeasible,
            relaxation: gate.relaxation,
            non_finite,
            path: ComposePath::General,
        }
    }

    /// One set-based level of the exact method: the planes from index `hard` on (this level's,
    /// the levels' above before them) solved for the velocity closest to `candidate` in
    /// `subspace` within the stack's speed disc; then, when a plane binds, the blocked turn
    /// and the tie-break of the binding single-row barriers (in their order), each changing the
    /// request and the level solved again; an infeasible level's planes relaxed by its
    /// relaxation; the binding rows marked in `active_rows`.
    #[inline(always)]
    fn solve_level(
        &mut self,
        stack: &Stack,
        hard: usize,
        candidate: Vector2<f64>,
        subspace: Subspace,
        opts: &ComposeOptions,
    ) -> LevelSolution {
        let evals = stack.evals();
        let (radius, centre) = (stack.speed_bound(), stack.speed_centre());
        let (planes, bisectors, shifted) = (&self.planes, &mut self.bisectors, &mut self.shifted);
        let mut solve = |c: Vector2<f64>| {
            project_about(
                planes, hard, c, radius, centre, subspace, bisectors, shifted,
            )
        };
        let mut candidate = candidate;
        let mut sol = solve(candidate);
        let mut delta = Vector2::zeros();
        let (mut turned, mut tie) = (false, false);
        if tight_planes(&sol, hard).next().is_some()
            && let Some(d) = blocked_turn(&sol.velocity, &candidate, opts)
        {
            delta += d;
            candidate += d;
            turned = true;
            sol = solve(candidate);
        }
        let mut changed = false;
        for i in tight_planes(&sol, hard) {
            let (k, _) = self.owners[i];
            if let Some(d) = tie_break(&evals[k as usize], &candidate, stack.motion(), opts) {
                delta += d;
                candidate += d;
                tie = true;
                changed = true;
            }
        }
        if changed {
            sol = solve(candidate);
        }
        if !sol.feasible() {
            for p in &mut self.planes[hard..] {
                *p = p.relaxed(sol.relaxation);
            }
        }
        for i in tight_planes(&sol, hard) {
            let (k, row) = self.owners[i];
            self.active_rows[k as usize] |= 1 << row;
        }
        LevelSolution {
            sol,
            delta,
            turned,
            tie,
        }
    }

    /// The exact method, level by level (see the module docs): each set-based level's problem
    /// is solved for the velocity closest to what the levels below it give (composed alone in
    /// the null space left by the levels above), on the affine set those levels leave free and
    /// with the constraints of the set-based levels above kept; its binding constraints become
    /// minimal corrections within that null space, and the levels below act in what remains.
    fn exact_levels(
        &mut self,
        stack: &Stack,
        opts: &ComposeOptions,
        non_finite: usize,
    ) -> Composition {
        let evals = stack.evals();
        let radius = stack.speed_bound();
        let centre = stack.speed_centre();
        let levels = stack.level_count();
        let mut proj = Projector::new();
        let mut velocity = Vector2::zeros();
        let mut active = 0;
        let mut kept = 0;
        let mut tie = false;
        let mut turned = false;
        let mut infeasible = false;
        let mut relaxation = 0.0f64;
        let mut anchor: Option<Vector2<f64>> = None;
        self.planes.clear();
        self.owners.clear();
        self.strict.clear();
        for l in 0..levels {
            let range = stack.level_range(l);
            let hard = self.planes.len();
            for k in range.clone() {
                let e = &evals[k];
                if e.kind != TaskKind::SetBased || self.effective[k] <= 0.0 {
                    continue;
                }
                let strict = self.effective[k] >= 1.0;
                self.effective[k] = 0.0;
                self.active_rows[k] = 0;
                for row in 0..rows_of(&e.jacobian) {
                    let r = Vector2::new(e.jacobian[(row, 0)], e.jacobian[(row, 1)]);
                    if let Some(hp) = HalfPlane::from_row(r, e.rate[row]) {
                        self.planes.push(hp);
                        self.owners.push((k as u32, row as u8));
                        self.strict.push(strict);
                    }
                }
            }
            if self.planes.len() > hard {
                // The lower levels alone, in the null space left so far: the candidate.
                let mut below = proj;
                let mut candidate = velocity;
                for eq in self.equality[l..].iter().flatten() {
                    let (e, a) = eq;
                    if *a > 0.0 {
                        candidate += below.p * task_velocity(e, &opts.pinv) * *a;
                        below.push(&e.jacobian, *a, &opts.pinv);
                    }
                }
                let subspace = proj.subspace(velocity);
                let level = self.solve_level(stack, hard, candidate, subspace, opts);
                let (sol, delta) = (level.sol, level.delta);
                turned |= level.turned;
                tie |= level.tie;
                if !sol.feasible() {
                    infeasible = true;
                    relaxation = relaxation.max(sol.relaxation);
                }
                let mut last = None;
                for k in range.clone() {
                    let e = &evals[k];
                    if self.active_rows[k] == 0 || e.kind != TaskKind::SetBased {
                        continue;
                    }
                    let (j, r) = self.activate(k, e, &sol);
                    proj.constrain(&j, &r, self.effective[k], &mut velocity, &opts.pinv);
                    active += 1;
                    kept += 1;
                    last = Some(k);
                }
                if last.is_some() {
                    velocity += proj.p * delta;
                }
                anchor = Some(sol.velocity);
            }
            if let Some((e, a)) = &self.equality[l]
                && *a > 0.0
            {
                active += eq_tasks(evals, &self.effective, range);
                proj.add_equality(e, *a, &mut velocity, &opts.pinv);
            }
        }
        if !velocity.iter().all(|x| x.is_finite()) {
            velocity = anchor.unwrap_or_else(Vector2::zeros);
        }
        if let Some(anchor) = anchor {
            velocity = keep_inside(&self.planes, &self.strict, anchor, velocity, radius, centre).0;
        }
        Composition {
            velocity,
            active,
            constraints_active: kept,
            rank: proj.rank,
            rank_loss: proj.rank_loss,
            sigma_min: proj.sigma_min,
            tie_break: tie,
            turned,
            infeasible,
            relaxation,
            non_finite,
            path: ComposePath::General,
        }
    }

    /// The augmented projector down the active stack, for the rank report of the methods that
    /// do not build it themselves; returns the number of active tasks.
    fn rank_report(&self, stack: &Stack, proj: &mut Projector, pinv: &PinvOptions) -> usize {
        let evals = stack.evals();
        let mut active = 0;
        for l in 0..stack.level_count() {
            for k in stack.level_range(l) {
                let e = &evals[k];
                if self.effective[k] > 0.0 && e.kind == TaskKind::SetBased {
                    active += 1;
                    let (j, _) = restricted(e, self.active_rows[k], self.relaxed[k]);
                    proj.push(&j, self.effective[k], pinv);
                }
            }
            if let Some((e, a)) = &self.equality[l]
                && *a > 0.0
            {
                active += eq_tasks(evals, &self.effective, stack.level_range(l));
                proj.push(&e.jacobian, *a, pinv);
            }
        }
        active
    }

    /// The set-based levels, top-down: each level's constraints solved together with the
    /// levels above (see the module docs). Writes the effective activations and active rows.
    fn gate(&mut self, stack: &Stack, opts: &ComposeOptions) -> Gate {
        let evals = stack.evals();
        let radius = stack.speed_bound();
        let centre = stack.speed_centre();
        // v_free: the equality parts alone, exact composition.
        let mut proj = Projector::new();
        let mut v_free = Vector2::zeros();
        for (e, a) in self.equality.iter().flatten() {
            if *a > 0.0 {
                v_free += proj.p * task_velocity(e, &opts.pinv) * *a;
                proj.push(&e.jacobian, *a, &opts.pinv);
            }
        }
        let mut gate = Gate {
            delta: Vector2::zeros(),
            last_set: None,
            kept: 0,
            tie: false,
            infeasible: false,
            relaxation: 0.0,
            anchor: None,
        };
        let mut candidate = v_free;
        let mut set_proj = Projector::new();
        let mut set_velocity = Vector2::zeros();
        self.planes.clear();
        self.owners.clear();
        self.strict.clear();
        for l in 0..stack.level_count() {
            let hard = self.planes.len();
            for k in stack.level_range(l) {
                let e = &evals[k];
                if e.kind != TaskKind::SetBased || self.effective[k] <= 0.0 {
                    continue;
                }
                let strict = self.effective[k] >= 1.0;
                // Gated off unless a row binds below.
                self.effective[k] = 0.0;
                for row in 0..rows_of(&e.jacobian) {
                    let r = Vector2::new(e.jacobian[(row, 0)], e.jacobian[(row, 1)]);
                    if let Some(hp) = HalfPlane::from_row(r, e.rate[row]) {
                        self.planes.push(hp);
                        self.owners.push((k as u32, row as u8));
                        self.strict.push(strict);
                    }
                }
                self.relaxed[k] = e.rate;
                self.active_rows[k] = 0;
            }
            if self.planes.len() == hard {
                continue;
            }
            let (planes, bisectors, shifted) =
                (&self.planes, &mut self.bisectors, &mut self.shifted);
            let mut solve = |c: Vector2<f64>| {
                project_about(
                    planes,
                    hard,
                    c,
                    radius,
                    centre,
                    Subspace::Plane,
                    bisectors,
                    shifted,
                )
            };
            let mut sol = solve(candidate);
            // Tie-break on the binding single-row constraints, in their order in the level.
            let mut changed = false;
            for i in tight_planes(&sol, hard) {
                let (k, _) = self.owners[i];
                if let Some(d) = tie_break(&evals[k as usize], &candidate, stack.motion(), opts) {
                    gate.delta += d;
                    candidate += d;
                    gate.tie = true;
                    changed = true;
                }
            }
            if changed {
                sol = solve(candidate);
            }
            if !sol.feasible() {
                gate.infeasible = true;
                gate.relaxation = gate.relaxation.max(sol.relaxation);
                for p in &mut self.planes[hard..] {
                    *p = p.relaxed(sol.relaxation);
                }
            }
            for i in tight_planes(&sol, hard) {
                let (k, row) = self.owners[i];
                self.active_rows[k as usize] |= 1 << row;
            }
            // Activate the binding tasks (in level order) and move the candidate into their
            // null space.
            for k in stack.level_range(l) {
                let e = &evals[k];
                if self.active_rows[k] == 0 || e.kind != TaskKind::SetBased {
                    continue;
                }
                let (j, r) = self.activate(k, e, &sol);
                set_proj.constrain(&j, &r, self.effective[k], &mut set_velocity, &opts.pinv);
                gate.kept += 1;
                gate.last_set = Some(k);
            }
            candidate = set_velocity + set_proj.p * (v_free + gate.delta);
            candidate = keep_inside(
                &self.planes,
                &self.strict,
                sol.velocity,
                candidate,
                radius,
                centre,
            )
            .0;
            gate.anchor = Some(sol.velocity);
        }
        gate
    }
}

/// The exact composition of the two commonest stacks near obstacles, without the general
/// path's bookkeeping and bit for bit what it gives (the same operations in the same order):
///
/// - every active set-based row holds at v_free with room to spare (barriers in their band
///   but slack, so the level problems would find none binding): the result is v_free;
/// - one level of set-based tasks of which exactly one, of one row, is not slack at v_free
///   (a vehicle at one obstacle, others in their band but clear): the level problem binds
///   that plane iff v_free violates it; then the tie-break, the minimal correction and the
///   lower levels in its null space, as in the general path. With other barriers in the level,
///   only while they stay [`CLEAR_MARGIN`] clear of the level's solution (before and after
///   the tie-break) and of the composed velocity.
///
/// `None` for any other stack (several barriers that may bind, barriers in several levels, a
/// level with several equality tasks, a non-finite task), which the general path handles.
fn fast_exact(stack: &Stack, opts: &ComposeOptions) -> Option<Composition> {
    let evals = stack.evals();
    let mut barrier_level: Option<usize> = None;
    let mut barrier_levels = 0;
    let mut barrier_below_equality = false;
    let mut proj = Projector::new();
    let mut v_free = Vector2::zeros();
    let mut eqs_total = 0;
    for l in 0..stack.level_count() {
        let mut eq: Option<&TaskEval> = None;
        for k in stack.level_range(l) {
            let e = &evals[k];
            if e.activation <= 0.0 {
                continue;
            }
            if !finite_eval(e) {
                return None;
            }
            match e.kind {
                TaskKind::Equality => {
                    if eq.is_some() {
                        return None;
                    }
                    eq = Some(e);
                }
                TaskKind::SetBased => {
                    if barrier_level != Some(l) {
                        barrier_levels += 1;
                        barrier_level = Some(l);
                    }
                    // An equality task above the barrier: its level problem lives in that
                    // task's null space (the general path).
                    barrier_below_equality |= eqs_total > 0;
                }
            }
        }
        if let Some(e) = eq {
            let a = e.activation.clamp(0.0, 1.0);
            eqs_total += 1;
            proj.add_equality(e, a, &mut v_free, &opts.pinv);
        }
    }
    // Beyond the speed bound the level problems must bring the velocity into its disc.
    let bound = stack.speed_bound();
    let centre = stack.speed_centre();
    if (v_free - centre).norm_squared() > bound * bound {
        return None;
    }
    let free = |v: Vector2<f64>, p: &Projector| {
        v.iter().all(|x| x.is_finite()).then_some(Composition {
            velocity: v,
            active: eqs_total,
            rank: p.rank,
            rank_loss: p.rank_loss,
            sigma_min: p.sigma_min,
            ..Composition::empty()
        })
    };
    // The barriers not slack at v_free: none (v_free), or exactly one, in the only level of
    // barriers.
    let mut binding = None;
    for (k, e) in evals.iter().enumerate() {
        if e.kind == TaskKind::SetBased && e.activation > 0.0 && !slack_at(e, &v_free) {
            if binding.is_some() {
                return None;
            }
            binding = Some(k);
        }
    }
    let Some(kb) = binding else {
        return free(v_free, &proj);
    };
    if barrier_levels != 1 || barrier_below_equality {
        return None;
    }
    let Some(bind) = OneBinding::plan(evals, kb, v_free, bound, centre, stack.motion(), opts)?
    else {
        return free(v_free, &proj);
    };
    let (a_b, delta) = (bind.a_b, bind.delta);
    // Exact loop over the levels, as in the general path.
    let mut proj = Projector::new();
    let mut velocity = Vector2::zeros();
    let mut active = 0;
    for l in 0..stack.level_count() {
        let mut eq: Option<&TaskEval> = None;
        for k in stack.level_range(l) {
            let e = &evals[k];
            if k == kb {
                active += 1;
                proj.constrain(&e.jacobian, &e.rate, a_b, &mut velocity, &opts.pinv);
                velocity += proj.p * delta;
            } else if e.kind == TaskKind::Equality && e.activation > 0.0 {
                eq = Some(e);
            }
        }
        if let Some(e) = eq {
            let a = e.activation.clamp(0.0, 1.0);
            active += 1;
            proj.add_equality(e, a, &mut velocity, &opts.pinv);
        }
    }
    if !bind.holds(evals, velocity, bound, centre) {
        return None;
    }
    Some(Composition {
        velocity,
        active,
        constraints_active: 1,
        rank: proj.rank,
        rank_loss: proj.rank_loss,
        sigma_min: proj.sigma_min,
        tie_break: bind.tie,
        ..Composition::empty()
    })
}

/// What [`Composer::solve_level`] found for a set-based level: the level's solution, and the
/// change the blocked turn and the tie-break made to the request (and whether each acted).
struct LevelSolution {
    sol: crate::planar::Projection,
    delta: Vector2<f64>,
    turned: bool,
    tie: bool,
}

/// `fast_exact`'s one binding barrier (of the stack's only level of barriers), once it is
/// known: its plane, activation and row, the tie-break's change of the request, and whether
/// other barriers are active. Shared with [`SlackCheck::compose_over`], which reaches the same
/// barrier without a `Stack`.
struct OneBinding {
    kb: usize,
    plane: HalfPlane,
    row: Vector2<f64>,
    a_b: f64,
    delta: Vector2<f64>,
    tie: bool,
    others: bool,
}

impl OneBinding {
    /// For task `kb` of `evals` (set-based, active, finite), the only one not slack at
    /// `v_free` (itself within the speed bound `bound` about `centre`), the others of the
    /// level slack there: `Some(None)` when its plane holds at v_free after all (the result is
    /// v_free), `Some(Some(..))` when the closed form goes on, `None` when the general path
    /// must decide (two rows, a zero row, the level's solution outside the disc or close to
    /// another barrier, a blocked request, a tie-break that leaves the plane).
    #[inline(always)]
    fn plan(
        evals: &[TaskEval],
        kb: usize,
        v_free: Vector2<f64>,
        bound: f64,
        centre: Vector2<f64>,
        motion: Vector2<f64>,
        opts: &ComposeOptions,
    ) -> Option<Option<OneBinding>> {
        let b = &evals[kb];
        // The level's solution, the projection onto the binding plane, must lie inside the
        // speed bound's disc (else the level solver relaxes the plane), and the other barriers
        // of the level (slack at v_free) must stay clear of it by more than any rounding of
        // the level solver, so that it finds the one plane tight.
        let inside = |at: Vector2<f64>| {
            bound == f64::INFINITY
                || (at - centre).norm_squared() < bound * bound * (1.0 - CLEAR_MARGIN)
        };
        if rows_of(&b.jacobian) != 1 {
            return None;
        }
        let row = Vector2::new(b.jacobian[(0, 0)], b.jacobian[(0, 1)]);
        let plane = HalfPlane::from_row(row, b.rate.x)?;
        let a_b = b.activation.clamp(0.0, 1.0);
        // The level's problem with one plane: it binds iff the candidate violates it (the
        // test of `planar::project`).
        if plane.normal.dot(&v_free) >= plane.bound {
            return Some(None);
        }
        let others = evals
            .iter()
            .enumerate()
            .any(|(k, e)| k != kb && e.kind == TaskKind::SetBased && e.activation > 0.0);
        let mut bind = OneBinding {
            kb,
            plane,
            row,
            a_b,
            delta: Vector2::zeros(),
            tie: false,
            others,
        };
        let onto_plane = |c: Vector2<f64>| c + plane.normal * (plane.bound - plane.normal.dot(&c));
        let solution = onto_plane(v_free);
        if !inside(solution) || (others && !bind.others_clear(evals, solution)) {
            return None;
        }
        // Blocked (the projection onto the plane keeps too little of v_free): the general path
        // turns the request.
        if opts.blocked_turn > 0.0 {
            let solved = v_free + plane.normal * (plane.bound - plane.normal.dot(&v_free));
            if blocked_turn(&solved, &v_free, opts).is_some() {
                return None;
            }
        }
        let mut candidate = v_free;
        if let Some(d) = tie_break(b, &candidate, motion, opts) {
            bind.delta += d;
            candidate += d;
            bind.tie = true;
        }
        // The tie-break is tangential: the plane still binds at the new candidate (and the
        // level's new solution keeps clear of the other barriers).
        if plane.normal.dot(&candidate) >= plane.bound || plane.normal.dot(&candidate).is_nan() {
            return None;
        }
        if bind.tie {
            let solution = onto_plane(candidate);
            if !inside(solution) || (others && !bind.others_clear(evals, solution)) {
                return None;
            }
        }
        Some(Some(bind))
    }

    /// Whether every active barrier of `evals` but this one stays [`CLEAR_MARGIN`] clear of
    /// its plane at `at`.
    fn others_clear(&self, evals: &[TaskEval], at: Vector2<f64>) -> bool {
        evals.iter().enumerate().all(|(k, e)| {
            k == self.kb
                || e.kind != TaskKind::SetBased
                || e.activation <= 0.0
                || (0..rows_of(&e.jacobian)).all(|row| {
                    let r = Vector2::new(e.jacobian[(row, 0)], e.jacobian[(row, 1)]);
                    HalfPlane::from_row(r, e.rate[row]).is_none_or(|p| {
                        p.normal.dot(&at) - p.bound > CLEAR_MARGIN * (1.0 + p.bound.abs())
                    })
                })
        })
    }

    /// Whether the recomposed `velocity` is the composition: finite, and nothing for the
    /// general path's line search to do (inside the speed disc, on or inside the plane when
    /// the barrier is fully active, the other barriers' planes clear).
    #[inline(always)]
    fn holds(
        &self,
        evals: &[TaskEval],
        velocity: Vector2<f64>,
        bound: f64,
        centre: Vector2<f64>,
    ) -> bool {
        if !velocity.iter().all(|x| x.is_finite()) {
            return false;
        }
        if (velocity - centre).norm_squared() > bound * bound {
            return false;
        }
        let plane = &self.plane;
        if self.a_b >= 1.0
            && plane.normal.dot(&velocity) - plane.bound
                < -CONSTRAINT_TOLERANCE * (1.0 + plane.bound.abs())
        {
            return false;
        }
        // Nor the other barriers' planes (the line search would act on a strict one).
        !self.others || self.others_clear(evals, velocity)
    }
}

/// Whether every row of set-based task `e` holds at `v` with room to spare: Jᵢv − ρᵢ beyond
/// any rounding of the normalised comparison the level solver makes (n·v ≥ b with
/// n = r/|r|), [`SLACK_TOLERANCE`] of the terms' size.
#[inline]
fn slack_at(e: &TaskEval, v: &Vector2<f64>) -> bool {
    (0..rows_of(&e.jacobian)).all(|row| {
        let r = Vector2::new(e.jacobian[(row, 0)], e.jacobian[(row, 1)]);
        let slack = r.dot(v) - e.rate[row];
        let scale = e.rate[row].abs() + (r.x.abs() + r.y.abs()) * (v.x.abs() + v.y.abs());
        slack > SLACK_TOLERANCE * scale + f64::MIN_POSITIVE
    })
}

/// How far beyond rounding a set-based row must hold for the closed forms to call it slack
/// (relative to the size of its terms, default 10⁻¹²): a row closer than that goes to the
/// level solver, which decides whether it binds.
pub const SLACK_TOLERANCE: f64 = 1e-12;

/// The longest stack (tasks, default 6) for which [`Composer::compose`] tries the all-slack
/// closed form before the general set-up. Measured on the bench workloads (instructions under
/// callgrind): trying it on every stack cost `crowd` (long stacks of separation barriers,
/// mostly binding) 2.7 % more than this limit does; on the short stacks of `large` the path
/// saves 3 %.
pub const SLACK_PATH_TASKS: usize = 6;

/// How clear of its plane (relative to 1 + |b|, default 10⁻⁹) a barrier that does not bind
/// must stay at the level's solution and at the composed velocity for the exact method's
/// closed form (`fast_exact`, private) to compose a level of several barriers with one binding:
/// far beyond the rounding of the level solver's comparisons, so that it too finds the one
/// plane tight and its line search has nothing to do. Closer, the general path decides.
pub const CLEAR_MARGIN: f64 = 1e-9;

/// The commonest stack near obstacles in closed form, ahead of [`fast_exact`]: one active
/// equality task, fully active with J = I (go-to-target, formation), and active set-based
/// tasks that are all slack at its velocity, so that v = v_free (the exact method without
/// damping). The same composition as `fast_exact`'s first case, bit for bit (v_free as
/// [`Projector::add_equality`] forms it, rank 2, σ = 1), without the general set-up. `None`
/// for anything else: no active set-based task (the one-task path), another equality task, a
/// non-finite task, a row that may bind, or v_free beyond the speed bound.
#[inline]
fn slack_closed_form(stack: &Stack) -> Option<Composition> {
    let evals = stack.evals();
    // The equality task: the last active one (any other active task must be set-based).
    let e = evals
        .iter()
        .rev()
        .find(|e| e.activation > 0.0 && e.kind == TaskKind::Equality)?;
    let v_free = slack_free_velocity(e)?;
    let bound = stack.speed_bound();
    if (v_free - stack.speed_centre()).norm_squared() > bound * bound {
        return None;
    }
    // Every other active task: a finite barrier slack at v_free (one pass, left at the first
    // that is not).
    let mut barriers = false;
    for t in evals {
        if t.activation <= 0.0 || core::ptr::eq(t, e) {
            continue;
        }
        if !slack_barrier(t, &v_free) {
            return None;
        }
        barriers = true;
    }
    if !barriers {
        return None;
    }
    Some(slack_composition(v_free))
}

/// [`slack_closed_form`]'s v_free for its equality task `e`: `None` unless `e` is fully
/// active, J = I and finite.
#[inline]
fn slack_free_velocity(e: &TaskEval) -> Option<Vector2<f64>> {
    if e.activation != 1.0 || !is_identity(&e.jacobian) || !finite_eval(e) {
        return None;
    }
    Some(free_velocity(cap(e.rate, e.speed_limit)))
}

/// J†ρ for J = I as [`Projector::add_equality`] forms it from the capped reference `c`: its
/// products by 0 turn a −0 into +0.
#[inline(always)]
fn free_velocity(c: Vector2<f64>) -> Vector2<f64> {
    Vector2::zeros() + Vector2::new(c.x + 0.0 * c.y, 0.0 * c.x + c.y)
}

/// Whether active task `t` leaves [`slack_closed_form`] its answer: a finite set-based task
/// slack at `v_free`.
#[inline]
fn slack_barrier(t: &TaskEval, v_free: &Vector2<f64>) -> bool {
    t.kind == TaskKind::SetBased && finite_eval(t) && slack_at(t, v_free)
}

/// [`slack_closed_form`]'s composition: v_free, one active task, rank 2, σ = 1.
#[inline]
fn slack_composition(v_free: Vector2<f64>) -> Composition {
    Composition {
        velocity: v_free,
        active: 1,
        rank: 2,
        sigma_min: 1.0,
        path: ComposePath::ClosedForm,
        ..Composition::empty()
    }
}

/// [`Composer::compose`]'s two commonest answers for a vehicle's stack of barriers (one
/// level, any number) under its own velocity task (the next level: one equality task, fully
/// active, J = I, as go-to-target and formation give), without the stack being built for the
/// composer: the composition when no barrier is active (the one-task path), or when every
/// active one is a finite barrier slack at the velocity task's capped reference v_free (the
/// all-slack closed form), bit for bit what `compose` returns for that stack. A planner
/// evaluates the velocity task first ([`SlackCheck::new`]), then the barriers, and asks
/// [`SlackCheck::over`] for the composition; `None` means "compose the stack" (a barrier may
/// bind, a task is not finite, the stack is longer than [`SLACK_PATH_TASKS`], or v_free is
/// beyond the speed bound), and [`Composer::compose_beyond_closed_forms`] then skips the tests
/// already made.
#[derive(Clone, Copy, Debug)]
pub struct SlackCheck {
    /// The velocity task's capped reference (m/s): the one-task path's velocity, and v_free
    /// up to the sign of a zero.
    capped: Vector2<f64>,
    /// |ρ| is finite: the one-task path has an answer.
    single: bool,
    /// ρ is finite: the all-slack closed form may have one.
    slack: bool,
}

impl SlackCheck {
    /// The check for a stack whose lowest level is the velocity task `e` alone, composed with
    /// `opts`; `None` when neither closed form can apply (another method than
    /// [`Method::Exact`], damping, or `e` not a fully active J = I equality task).
    #[inline]
    pub fn new(e: &TaskEval, opts: &ComposeOptions) -> Option<Self> {
        if opts.method != Method::Exact
            || opts.pinv.damping != Damping::None
            || e.kind != TaskKind::Equality
            || e.activation != 1.0
            || !is_identity(&e.jacobian)
        {
            return None;
        }
        // `single`'s and `cap`'s capping in one: the same velocity whenever |ρ| is finite, and
        // `cap`'s zero when it is not (ρ finite, its norm overflowing).
        let n = e.rate.norm();
        let single = n.is_finite();
        let limit = e.speed_limit;
        let capped = if !single {
            Vector2::zeros()
        } else if n > limit && limit >= 0.0 && n > 0.0 {
            e.rate * (limit / n)
        } else {
            e.rate
        };
        Some(Self {
            capped,
            single,
            // `finite_eval(e)`: with J = I and a = 1, whether ρ is finite, which a finite |ρ|
            // already says.
            slack: single || (e.rate.x.is_finite() && e.rate.y.is_finite()),
        })
    }

    /// The composition of the stack `barriers` (one level) over the velocity task (the next)
    /// under speed bound `bound` (m/s; as [`Stack::set_speed_bound`] takes it: NaN, a negative
    /// value or ∞ for none), as [`Composer::compose`] returns it, if one of its two closed
    /// forms gives it.
    #[inline]
    pub fn over(&self, barriers: &[TaskEval], bound: f64) -> Option<Composition> {
        self.over_about(barriers, None, crate::stack::speed_bound(bound))
    }

    /// As [`over`](Self::over), under the speed bound `bound` about `centre` (m/s; as
    /// [`Stack::set_speed_disc`] takes them).
    #[inline]
    pub fn over_disc(
        &self,
        barriers: &[TaskEval],
        centre: Vector2<f64>,
        bound: f64,
    ) -> Option<Composition> {
        let bound = crate::stack::speed_bound(bound);
        let centre = (bound < f64::INFINITY && centre.x.is_finite() && centre.y.is_finite())
            .then_some(centre);
        self.over_about(barriers, centre, bound)
    }

    /// [`over_disc`](Self::over_disc) about `centre` (`None`: 0, as [`over`](Self::over)
    /// takes it, without the centre's arithmetic), `bound` already as a stack keeps it.
    #[inline(always)]
    fn over_about(
        &self,
        barriers: &[TaskEval],
        centre: Option<Vector2<f64>>,
        bound: f64,
    ) -> Option<Composition> {
        // Active or NaN: `compose`'s one-task path is off, and the closed form must accept it.
        let Some(first) = barriers
            .iter()
            .position(|t| t.activation > 0.0 || t.activation.is_nan())
        else {
            if !self.single {
                return None;
            }
            let velocity = if bound < f64::INFINITY {
                match centre {
                    Some(c) => cap_about(self.capped, c, bound),
                    None => cap(self.capped, bound),
                }
            } else {
                self.capped
            };
            return Some(Composition {
                path: ComposePath::Single,
                ..slack_composition(velocity)
            });
        };
        if !self.slack || barriers.len() >= SLACK_PATH_TASKS {
            return None;
        }
        let v_free = free_velocity(self.capped);
        let off = match centre {
            Some(c) => v_free - c,
            None => v_free,
        };
        if off.norm_squared() > bound * bound {
            return None;
        }
        // A loop, not `Iterator::all`: with two callers of this function the compiler took
        // `all` out of line (`large` +1.4 % instructions under callgrind).
        for t in &barriers[first..] {
            if t.activation <= 0.0 {
                continue;
            }
            if !slack_barrier(t, &v_free) {
                return None;
            }
        }
        Some(slack_composition(v_free))
    }

    /// [`Composer::compose`]'s answer for the stack `barriers` (one level) over the velocity
    /// task (the next) as far as its closed forms give it, and where they do not, which path
    /// does: the stack composed with `opts` (the options `new` was given, up to the tie-break's
    /// and the blocked turn's), under the speed bound `bound` about `centre` and with the
    /// motion hint `motion` (m/s; as [`Stack::set_speed_disc`] and [`Stack::set_motion`] take
    /// them). Beyond [`over_disc`](Self::over_disc)'s two closed forms, the exact method's
    /// third (one barrier binding, the others clear, `fast_exact` in the module), for stacks of
    /// any length; `General` when none applies, so that the planner skips their tests when it
    /// composes the stack ([`Composer::compose_general`]).
    ///
    /// ```
    /// use nalgebra::{Matrix2, Vector2};
    /// use towfleet_task::{ComposeOptions, ComposePath, Composer, SlackCheck, SlackOutcome, Stack, TaskEval, TaskKind};
    /// // A request of 1 m/s along x, 0.5 m/s along y, against a barrier that lets the velocity
    /// // along x be at most 0.2 m/s: J = (−1, 0), J v ≥ −0.2.
    /// let own = TaskEval::velocity(Vector2::new(1.0, 0.5));
    /// let barrier = TaskEval {
    ///     jacobian: Matrix2::new(-1.0, 0.0, 0.0, 0.0),
    ///     rate: Vector2::new(-0.2, 0.0),
    ///     activation: 1.0,
    ///     kind: TaskKind::SetBased,
    ///     speed_limit: f64::INFINITY,
    ///     weight: 1.0,
    /// };
    /// let opts = ComposeOptions::default();
    /// let check = SlackCheck::new(&own, &opts).expect("a J = I task");
    /// let SlackOutcome::Composed(c) =
    ///     check.compose_over(&[barrier], Vector2::zeros(), f64::INFINITY, Vector2::zeros(), &opts)
    /// else {
    ///     panic!("one binding barrier has a closed form");
    /// };
    /// let stack = Stack::from_levels(&[&[barrier], &[own]]);
    /// assert_eq!(c, Composer::new().compose(&stack, &opts));
    /// assert_eq!(c.path, ComposePath::ClosedForm);
    /// // The minimal correction: x brought back to 0.2, y kept (no tie-break: the request
    /// // slides along the plane by more than the tie-break's share of its speed).
    /// assert!((c.velocity - Vector2::new(0.2, 0.5)).norm() < 1e-15);
    /// assert_eq!((c.constraints_active, c.tie_break), (1, false));
    /// ```
    #[inline(never)]
    pub fn compose_over(
        &self,
        barriers: &[TaskEval],
        centre: Vector2<f64>,
        bound: f64,
        motion: Vector2<f64>,
        opts: &ComposeOptions,
    ) -> SlackOutcome {
        if opts.method != Method::Exact || opts.pinv.damping != Damping::None {
            return SlackOutcome::Stack;
        }
        // The bound, its centre and the hint as the stack keeps them.
        let bound = crate::stack::speed_bound(bound);
        let centre = if bound < f64::INFINITY && centre.x.is_finite() && centre.y.is_finite() {
            centre
        } else {
            Vector2::zeros()
        };
        let motion = if motion.x.is_finite() && motion.y.is_finite() {
            motion
        } else {
            Vector2::zeros()
        };
        let Some(first) = barriers
            .iter()
            .position(|t| t.activation > 0.0 || t.activation.is_nan())
        else {
            // No barrier active: the one-task path (or, ρ's norm overflowing, whatever
            // `compose` makes of it).
            return match self.over_about(barriers, Some(centre), bound) {
                Some(c) => SlackOutcome::Composed(c),
                None => SlackOutcome::Stack,
            };
        };
        // The velocity task not finite: every closed form declines.
        if !self.slack {
            return SlackOutcome::General;
        }
        // v_free beyond the bound: so do they (`slack_closed_form` and `fast_exact` make the
        // same test), unless an equality task among the barriers makes v_free another.
        let v_free = free_velocity(self.capped);
        let beyond = (v_free - centre).norm_squared() > bound * bound;
        // The barriers not slack at v_free: none (the all-slack closed form, which is also
        // `fast_exact`'s answer for a longer stack), one (`fast_exact`'s tail), or more (no
        // closed form). A non-finite active barrier: none applies.
        let mut binding = None;
        for (k, t) in barriers.iter().enumerate().skip(first) {
            if t.activation <= 0.0 {
                continue;
            }
            if t.kind != TaskKind::SetBased {
                // An equality task among the barriers: not a stack this check reads.
                return SlackOutcome::Stack;
            }
            if beyond {
                continue;
            }
            if !finite_eval(t) {
                return SlackOutcome::General;
            }
            if !slack_at(t, &v_free) {
                if binding.is_some() {
                    // Two may bind: no closed form, unless an equality task further on
                    // makes this another stack (its v_free is not this one).
                    let rest = &barriers[k + 1..];
                    return if rest
                        .iter()
                        .any(|t| t.activation > 0.0 && t.kind != TaskKind::SetBased)
                    {
                        SlackOutcome::Stack
                    } else {
                        SlackOutcome::General
                    };
                }
                binding = Some(k);
            }
        }
        if beyond {
            return SlackOutcome::General;
        }
        let Some(kb) = binding else {
            return SlackOutcome::Composed(slack_composition(v_free));
        };
        match self.one_binding(barriers, kb, v_free, centre, bound, motion, opts) {
            Some(c) => SlackOutcome::Composed(c),
            None => SlackOutcome::General,
        }
    }

    /// `fast_exact`'s tail for the stack `barriers` / the velocity task, barrier `kb` the only
    /// one not slack at v_free, every active barrier finite and set-based and v_free within the
    /// bound: its shared part ([`OneBinding`]), then its last loop over the levels written out
    /// for these two, so the same composition or `None`.
    #[allow(
        clippy::too_many_arguments,
        reason = "the stack's parts, as `fast_exact` reads them from a `Stack`"
    )]
    fn one_binding(
        &self,
        barriers: &[TaskEval],
        kb: usize,
        v_free: Vector2<f64>,
        centre: Vector2<f64>,
        bound: f64,
        motion: Vector2<f64>,
        opts: &ComposeOptions,
    ) -> Option<Composition> {
        let Some(bind) = OneBinding::plan(barriers, kb, v_free, bound, centre, motion, opts)?
        else {
            return Some(slack_composition(v_free));
        };
        let b = &barriers[kb];
        // The levels: the binding barrier, then the velocity task (its capped reference as a
        // J = I task of its own: `cap` leaves it as it is, and J = I reads nothing else).
        let (velocity, rank, rank_loss, sigma_min) = if bind.a_b == 1.0 {
            one_binding_levels(b, bind.row, bind.delta, self.capped, &opts.pinv)
        } else {
            let mut proj = Projector::new();
            let mut velocity = Vector2::zeros();
            proj.constrain(&b.jacobian, &b.rate, bind.a_b, &mut velocity, &opts.pinv);
            velocity += proj.p * bind.delta;
            proj.add_equality(
                &TaskEval::velocity(self.capped),
                1.0,
                &mut velocity,
                &opts.pinv,
            );
            (velocity, proj.rank, proj.rank_loss, proj.sigma_min)
        };
        if !bind.holds(barriers, velocity, bound, centre) {
            return None;
        }
        Some(Composition {
            velocity,
            active: 2,
            constraints_active: 1,
            rank,
            rank_loss,
            sigma_min,
            tie_break: bind.tie,
            path: ComposePath::ClosedForm,
            ..Composition::empty()
        })
    }
}

/// [`SlackCheck`]'s one-binding closed form, its levels for a fully active barrier `b` (one
/// row, `row`) over the velocity task of capped reference `capped`, without damping: what
/// `Projector::constrain(b, 1)`, `+= N·delta` and `Projector::add_equality(capped, 1)` do from
/// v = 0 and N = I, written out (their Plane–row and Line–identity closed forms, the same
/// operations in the same order). Returns the velocity, rank, rank loss and σ_min.
#[inline]
fn one_binding_levels(
    b: &TaskEval,
    row: Vector2<f64>,
    delta: Vector2<f64>,
    capped: Vector2<f64>,
    pinv: &PinvOptions,
) -> (Vector2<f64>, usize, bool, f64) {
    // The barrier: the minimal correction from v = 0 (`constrain`, N = I and J = a row).
    let mut velocity = Vector2::zeros();
    let residual = b.rate - b.jacobian * velocity;
    let s2 = row.norm_squared();
    let s = s2.sqrt();
    let correction = if s > pinv.threshold(s) && s > 0.0 {
        row * (residual.x / s2)
    } else {
        Vector2::zeros()
    };
    let correction = correction * 1.0;
    if correction.iter().all(|x| x.is_finite()) {
        velocity += correction;
    }
    // Its row space taken from N (`push`: rank 1 and N = t tᵀ, or nothing for a row below
    // the threshold; a rank equal to its own, so no loss).
    let n = row.norm();
    let line = (n > pinv.threshold(n) && n > 0.0).then(|| Vector2::new(-row.y, row.x) / n);
    let (p, mut rank, mut sigma_min) = match line {
        Some(t) => (t * t.transpose(), 1, f64::INFINITY.min(n)),
        None => (Matrix2::identity(), 0, f64::INFINITY),
    };
    velocity += p * delta;
    // The velocity task (`add_equality`, a = 1, J = I).
    let mut rank_loss = false;
    match line {
        None => {
            // N = I: its closed form, the capped reference itself.
            let c = cap(capped, f64::INFINITY);
            velocity += Vector2::new(c.x + 0.0 * c.y, 0.0 * c.x + c.y);
            sigma_min = sigma_min.min(1.0);
            rank += 2;
        }
        Some(t) => {
            // N = t tᵀ: N·v_e, then J N = tᵀ of norm |t| against τ(1), rank 1 of its own 2.
            let ve = cap(capped, f64::INFINITY);
            velocity += p * ve * 1.0;
            let sn = (Matrix2::identity() * t).norm();
            if sn > pinv.threshold(1.0) {
                sigma_min = sigma_min.min(sn);
                rank += 1;
            }
            rank_loss = true;
        }
    }
    (velocity, rank, rank_loss, sigma_min)
}

/// What [`SlackCheck::compose_over`] found for a stack.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SlackOutcome {
    /// The composition, bit for bit what [`Composer::compose`] returns for the stack.
    Composed(Composition),
    /// None of `compose`'s closed forms applies: [`Composer::compose_general`] gives its result
    /// without trying them again.
    General,
    /// Not a stack the check reads (an equality task among the barriers, another method or
    /// damping): compose it with [`Composer::compose`].
    Stack,
}

/// The planes of `sol.tight` at index `hard` or beyond (this level's), in order.
fn tight_planes(sol: &crate::planar::Projection, hard: usize) -> impl Iterator<Item = usize> + '_ {
    sol.tight.iter().filter_map(move |b| match b {
        Some(Bound::Plane(i)) if *i >= hard => Some(*i),
        _ => None,
    })
}

/// How many equality tasks a level has (with activation > 0).
enum EqualityCount {
    None,
    One(usize),
    Many,
}

fn count_equality(evals: &[TaskEval], effective: &[f64]) -> EqualityCount {
    let mut found = EqualityCount::None;
    for (i, (e, a)) in evals.iter().zip(effective).enumerate() {
        if e.kind == TaskKind::Equality && *a > 0.0 {
            found = match found {
                EqualityCount::None => EqualityCount::One(i),
                _ => return EqualityCount::Many,
            };
        }
    }
    found
}

/// Number of active equality tasks in `range`.
fn eq_tasks(evals: &[TaskEval], effective: &[f64], range: core::ops::Range<usize>) -> usize {
    range
        .filter(|&k| evals[k].kind == TaskKind::Equality && effective[k] > 0.0)
        .count()
}

/// One step of the nested form: a·vₖ + (I − a Jₖ†Jₖ)·acc.
fn nested_step(
    e: &TaskEval,
    j: &Matrix2<f64>,
    rate: &Vector2<f64>,
    a: f64,
    acc: Vector2<f64>,
    pinv: &PinvOptions,
) -> Vector2<f64> {
    let task = TaskEval {
        jacobian: *j,
        rate: *rate,
        ..*e
    };
    let n = crate::pinv::null_space_projector(j, pinv);
    let nk = Matrix2::identity() - (Matrix2::identity() - n) * a;
    task_velocity(&task, pinv) * a + nk * acc
}

/// The layered (subsumption) arbitration over every task in order.
fn layered(evals: &[TaskEval], effective: &[f64], opts: &ComposeOptions) -> Vector2<f64> {
    // Bottom-up: rest = velocity of the tasks below k.
    let mut rest = Vector2::zeros();
    for (k, e) in evals.iter().enumerate().rev() {
        let a = effective[k];
        if a <= 0.0 {
            continue;
        }
        let own = if e.kind == TaskKind::SetBased {
            repulsive_velocity(e, &opts.pinv)
        } else {
            task_velocity(e, &opts.pinv)
        };
        let row = Vector2::new(e.jacobian[(0, 0)], e.jacobian[(0, 1)]);
        let behaviour =
            if e.kind == TaskKind::SetBased && rows_of(&e.jacobian) == 1 && row.norm() > 0.0 {
                // Wall following: circle the centre at the speed of the rest.
                let t = Vector2::new(-row.y, row.x) / row.norm();
                let ct = t.dot(&rest);
                let sign = if ct.abs() <= TIE_ZERO_RATIO * rest.norm() {
                    opts.passing_side.sign()
                } else {
                    ct.signum()
                };
                own + t * (sign * rest.norm())
            } else {
                own
            };
        rest = behaviour * a + rest * (1.0 - a);
    }
    rest
}

/// The composition of a stack whose only active task is `e`, an equality task; `None` when
/// `e` is not finite (the general path then counts the error and composes the rest).
#[inline]
fn single(e: &TaskEval, opts: &ComposeOptions) -> Option<Composition> {
    // The commonest stack of all, a fully active J = I task without damping, in closed form:
    // v = cap(ρ), rank 2, σ_min = 1 (what the general lines below give). J = I and a = 1 are
    // finite; |ρ| is finite exactly when ρ is (or its norm overflows, left to the general path).
    if e.activation == 1.0
        && opts.pinv.damping == Damping::None
        && opts.method != Method::WeightedSum
        && is_identity(&e.jacobian)
    {
        let n = e.rate.norm();
        if !n.is_finite() {
            return None;
        }
        let limit = e.speed_limit;
        let velocity = if n > limit && limit >= 0.0 && n > 0.0 {
            e.rate * (limit / n)
        } else {
            e.rate
        };
        return Some(Composition {
            velocity,
            active: 1,
            rank: 2,
            sigma_min: 1.0,
            ..Composition::empty()
        });
    }
    if !finite_eval(e) {
        return None;
    }
    let mut proj = Projector::new();
    let mut velocity = Vector2::zeros();
    let a = e.activation.clamp(0.0, 1.0);
    if a > 0.0 {
        let w = if opts.method == Method::WeightedSum {
            e.weight
        } else {
            1.0
        };
        velocity = task_velocity(e, &opts.pinv) * (a * w);
        proj.push(&e.jacobian, a, &opts.pinv);
    }
    if !velocity.iter().all(|x| x.is_finite()) {
        velocity = Vector2::zeros();
    }
    Some(Composition {
        velocity,
        active: usize::from(a > 0.0),
        rank: proj.rank,
        rank_loss: proj.rank_loss,
        sigma_min: proj.sigma_min,
        ..Composition::empty()
    })
}

/// Composes `evals` with each task in a level of its own (strict priority in the given
/// order). Allocates a [`Composer`] and a [`Stack`]: for one-off use; a loop keeps both.
///
/// # Example
/// ```
/// use nalgebra::Vector2;
/// use towfleet_task::{compose, BarrierParams, ComposeOptions, ObstacleTask, TargetTask, Task, TaskContext};
/// let ctx = TaskContext::at(Vector2::new(5.5, 0.0));
/// let obstacle = ObstacleTask { centre: Vector2::new(6.0, 0.0), params: BarrierParams::default() };
/// let target = TargetTask::new(Vector2::new(15.0, 0.0));
/// let c = compose(&[obstacle.evaluate(&ctx), target.evaluate(&ctx)], &ComposeOptions::default());
/// assert!(c.tie_break && c.velocity.x.abs() < 1e-12); // head-on: slides round, does not push in
/// ```
pub fn compose(evals: &[TaskEval], opts: &ComposeOptions) -> Composition {
    Composer::new().compose(&Stack::one_per_level(evals), opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::{BarrierParams, FormationTask, ObstacleTask, TargetTask};
    use crate::{Task, TaskContext};

    fn run(evals: &[TaskEval], method: Method) -> Composition {
        compose(evals, &ComposeOptions::with_method(method))
    }

    #[test]
    fn eq48_inside_safety_distance_hand_value() {
        // Vehicle at (0.3, 0.4): σ₁ = 0.5·... choose d = 1: σ₁ = 0.5, r̂ = (0.6, 0.8).
        let ctx = TaskContext::at(Vector2::new(0.3, 0.4));
        let obstacle = ObstacleTask {
            centre: Vector2::zeros(),
            params: BarrierParams {
                safety_distance: 1.0,
                activation_band: 0.0,
                gain: 2.0,
            },
        };
        // Target behind the obstacle, so task 2 alone would not leave fast enough (J₁v₂ < ρ₁).
        let target = TargetTask {
            target: Vector2::new(-1.7, 0.4),
            gain: 1.0,
            speed_max: 100.0,
        };
        let evals = [obstacle.evaluate(&ctx), target.evaluate(&ctx)];
        // v₁ = r̂·Λ₁(d − σ₁) = (0.6, 0.8)·2·0.5 = (0.6, 0.8)            (eq. 41)
        // N₁ = I − r̂r̂ᵀ = [[0.64, −0.48], [−0.48, 0.36]]                 (eq. 42)
        // v₂ = Λ₂(p − η) = (−2, 0)                                         (eq. 46)
        // v_d = v₁ + N₁v₂ = (0.6 − 1.28, 0.8 + 0.96) = (−0.68, 1.76)      (eq. 48)
        let n1 = crate::pinv::null_space_projector(&evals[0].jacobian, &PinvOptions::default());
        assert!((n1 - Matrix2::new(0.64, -0.48, -0.48, 0.36)).amax() < 1e-15);
        for m in [Method::Exact, Method::Nested] {
            let c = run(&evals, m);
            assert!(
                (c.velocity - Vector2::new(-0.68, 1.76)).norm() < 1e-14,
                "{m:?}: {}",
                c.velocity
            );
            assert_eq!(c.constraints_active, 1);
            assert!(!c.tie_break);
        }
    }

    #[test]
    fn eq48_gated_off_when_leaving_fast_enough() {
        // Same vehicle, target ahead and outward: J₁v₂ = 1.2 m/s ≥ ρ₁ = 1 m/s, so the set-based
        // task stays off and v_d = v₂ (the paper's always-on form would give (1.88, −0.16)).
        let ctx = TaskContext::at(Vector2::new(0.3, 0.4));
        let obstacle = ObstacleTask {
            centre: Vector2::zeros(),
            params: BarrierParams {
                safety_distance: 1.0,
                activation_band: 0.0,
                gain: 2.0,
            },
        };
        let target = TargetTask {
            target: Vector2::new(2.3, 0.4),
            gain: 1.0,
            speed_max: 100.0,
        };
        let c = run(
            &[obstacle.evaluate(&ctx), target.evaluate(&ctx)],
            Method::Exact,
        );
        assert_eq!(c.constraints_active, 0);
        assert!((c.velocity - Vector2::new(2.0, 0.0)).norm() < 1e-14);
    }

    #[test]
    fn obstacle_inactive_when_moving_away() {
        let ctx = TaskContext::at(Vector2::new(0.6, 0.0));
        let obstacle = ObstacleTask {
            centre: Vector2::zeros(),
            params: BarrierParams::default(),
        };
        // Target away from the obstacle: the constraint is gated off.
        let target = TargetTask::new(Vector2::new(5.0, 0.0));
        let c = run(
            &[obstacle.evaluate(&ctx), target.evaluate(&ctx)],
            Method::Exact,
        );
        assert_eq!(c.constraints_active, 0);
        assert!((c.velocity - Vector2::new(1.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn head_on_tie_break_keeps_moving_counter_clockwise() {
        // Leader at (5.5, 0) heading for (15, 0) through the centre (6, 0): Case 3's geometry.
        let ctx = TaskContext::at(Vector2::new(5.5, 0.0));
        let obstacle = ObstacleTask {
            centre: Vector2::new(6.0, 0.0),
            params: BarrierParams::default(),
        };
        let target = TargetTask::new(Vector2::new(15.0, 0.0));
        let evals = [obstacle.evaluate(&ctx), target.evaluate(&ctx)];
        let no_tie = compose(
            &evals,
            &ComposeOptions {
                tie_break_ratio: 0.0,
                ..ComposeOptions::default()
            },
        );
        assert!(
            no_tie.velocity.norm() < 1e-15,
            "pure NSB stalls: {}",
            no_tie.velocity
        );
        let c = run(&evals, Method::Exact);
        assert!(c.tie_break);
        // r̂ = (−1, 0), t = (0, −1): counter-clockwise about the centre passes below it.
        assert!(
            (c.velocity - Vector2::new(0.0, -0.1)).norm() < 1e-15,
            "{}",
            c.velocity
        );
    }

    #[test]
    fn nested_breaks_strict_priority_exact_keeps_it() {
        // Three tasks where N₁ and N₂ do not commute: the concrete counter-example.
        // Task 1: σ = x (J₁ = [1, 0]). Task 2: σ = (x + y)/√2. Task 3: velocity (0, 1).
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let t1 = TaskEval::equality(Matrix2::new(1.0, 0.0, 0.0, 0.0), Vector2::new(0.0, 0.0));
        let t2 = TaskEval::equality(Matrix2::new(s, s, 0.0, 0.0), Vector2::new(0.0, 0.0));
        let t3 = TaskEval::velocity(Vector2::new(0.0, 1.0));
        // With task 3 the nested form moves task 2 (J₂v ≠ 0); the exact form does not.
        let nested = run(&[t1, t2, t3], Method::Nested);
        let exact = run(&[t1, t2, t3], Method::Exact);
        let j2 = Vector2::new(s, s);
        // N₁N₂(0, 1) = [[0,0],[−½,½]](0,1) = (0, ½): J₂v = ½·√½ ≈ 0.354.
        assert!((j2.dot(&nested.velocity) - 0.5 * s).abs() < 1e-15);
        assert!(j2.dot(&exact.velocity).abs() < 1e-15);
        assert!(exact.velocity.norm() < 1e-15, "N₁₂ = 0 in the plane");
        assert_eq!(exact.rank, 2);
    }

    #[test]
    fn weighted_and_layered_differ_from_nsb() {
        let ctx = TaskContext::at(Vector2::new(0.0, 0.4));
        let obstacle = ObstacleTask {
            centre: Vector2::zeros(),
            params: BarrierParams::default(),
        };
        let formation = FormationTask::new(Vector2::new(1.0, -1.0));
        let evals = [obstacle.evaluate(&ctx), formation.evaluate(&ctx)];
        // v₁ = (0, 0.1), v₂ = (1, −1).
        let ws = run(&evals, Method::WeightedSum);
        assert!((ws.velocity - Vector2::new(1.0, -0.9)).norm() < 1e-14);
        // Layered: the obstacle wins, circles at |rest| = √2 with the rest's tangential sign.
        let l = run(&evals, Method::Layered);
        assert!(
            (l.velocity - Vector2::new(2f64.sqrt(), 0.1)).norm() < 1e-14,
            "{}",
            l.velocity
        );
        let e = run(&evals, Method::Exact);
        assert!((e.velocity - Vector2::new(1.0, 0.1)).norm() < 1e-14);
    }

    /// A barrier straight ahead, n·v ≥ 0 with n = (−1, 0), and a request (1, 0) into it.
    fn blocked_head_on(turn: f64, request: Vector2<f64>) -> Composition {
        let mut wall = TaskEval::equality(Matrix2::new(-1.0, 0.0, 0.0, 0.0), Vector2::zeros());
        wall.kind = TaskKind::SetBased;
        let stack = Stack::from_levels(&[&[wall], &[TaskEval::velocity(request)]]);
        let opts = ComposeOptions {
            blocked_turn: turn,
            tie_break_ratio: 0.0,
            ..ComposeOptions::default()
        };
        Composer::new().compose(&stack, &opts)
    }

    #[test]
    fn blocked_turn_turns_a_stopped_request_to_the_right() {
        // Without the turn (and the tie-break) the vehicle stops at the wall.
        let stopped = blocked_head_on(0.0, Vector2::new(1.0, 0.0));
        assert!(stopped.velocity.norm() < 1e-15 && !stopped.turned);
        // Progress 0 ⇒ the whole angle: (1, 0) turned by −π/2 is (0, −1), which the wall
        // allows (n·v = 0): it slides along the wall keeping it on its left.
        let c = blocked_head_on(std::f64::consts::FRAC_PI_2, Vector2::new(1.0, 0.0));
        assert!(c.turned);
        assert!(
            (c.velocity - Vector2::new(0.0, -1.0)).norm() < 1e-12,
            "{}",
            c.velocity
        );
        // Clockwise passing turns the other way.
        let mut stack = Stack::new();
        let mut wall = TaskEval::equality(Matrix2::new(-1.0, 0.0, 0.0, 0.0), Vector2::zeros());
        wall.kind = TaskKind::SetBased;
        stack.push(wall);
        stack.end_level();
        stack.push(TaskEval::velocity(Vector2::new(1.0, 0.0)));
        stack.end_level();
        let cw = Composer::new().compose(
            &stack,
            &ComposeOptions {
                blocked_turn: std::f64::consts::FRAC_PI_2,
                tie_break_ratio: 0.0,
                passing_side: PassingSide::Clockwise,
                ..ComposeOptions::default()
            },
        );
        assert!(
            (cw.velocity - Vector2::new(0.0, 1.0)).norm() < 1e-12,
            "{}",
            cw.velocity
        );
    }

    #[test]
    fn blocked_turn_starts_from_zero_at_the_threshold() {
        // A request at 45° into the wall keeps exactly half its progress: v = (0, 1/√2) for
        // c = (1, 1)/√2, v·c/|c|² = 0.5 = BLOCKED_PROGRESS: no turn, the plain projection.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let c = blocked_head_on(std::f64::consts::FRAC_PI_2, Vector2::new(h, h));
        assert!(!c.turned);
        assert!((c.velocity - Vector2::new(0.0, h)).norm() < 1e-12);
        // Just inside the threshold the turn is small: the velocity moves continuously.
        let a = std::f64::consts::FRAC_PI_4 - 1e-6;
        let c2 = blocked_head_on(std::f64::consts::FRAC_PI_2, Vector2::new(a.cos(), a.sin()));
        assert!(c2.turned);
        assert!((c2.velocity - c.velocity).norm() < 1e-5, "{}", c2.velocity);
        // A request 60° off the way into the wall keeps sin²60° = 3/4 of its progress: no turn.
        let b = std::f64::consts::FRAC_PI_3;
        assert!(!blocked_head_on(1.0, Vector2::new(b.cos(), b.sin())).turned);
    }

    #[test]
    fn non_finite_task_is_skipped_and_counted() {
        let good = TaskEval::velocity(Vector2::new(1.0, 0.0));
        let bad = TaskEval::equality(Matrix2::new(f64::NAN, 0.0, 0.0, 0.0), Vector2::zeros());
        let c = compose(&[bad, good], &ComposeOptions::default());
        assert_eq!(c.non_finite, 1);
        assert_eq!(c.velocity, Vector2::new(1.0, 0.0));
    }

    #[test]
    fn two_barriers_of_one_level_hold_together() {
        // Two neighbours at ±45° ahead, both approaching too fast for the goal straight ahead:
        // one level keeps both, the strict order of two levels keeps them too.
        let ctx = TaskContext::at(Vector2::zeros());
        let params = BarrierParams {
            safety_distance: 1.0,
            activation_band: 1.0,
            gain: 1.0,
        };
        let a = ObstacleTask {
            centre: Vector2::new(1.0, 1.0),
            params,
        };
        let b = ObstacleTask {
            centre: Vector2::new(1.0, -1.0),
            params,
        };
        let goal = FormationTask::new(Vector2::new(1.0, 0.0));
        let (ea, eb) = (a.evaluate(&ctx), b.evaluate(&ctx));
        let stack = Stack::from_levels(&[&[ea, eb], &[goal.evaluate(&ctx)]]);
        let c = Composer::new().compose(&stack, &ComposeOptions::default());
        for e in [ea, eb] {
            let approach = e.jacobian.row(0).transpose().dot(&c.velocity);
            assert!(approach >= e.rate.x - 1e-12, "{approach} < {}", e.rate.x);
        }
        assert_eq!(c.constraints_active, 2);
        assert!(!c.infeasible);
    }

    #[test]
    fn stacked_level_is_the_least_squares_solution() {
        // x = 1 and x = 3 at equal rank: x = 2 (y free, minimum norm 0).
        let t1 = TaskEval::equality(Matrix2::new(1.0, 0.0, 0.0, 0.0), Vector2::new(1.0, 0.0));
        let t2 = TaskEval::equality(Matrix2::new(1.0, 0.0, 0.0, 0.0), Vector2::new(3.0, 0.0));
        let stack = Stack::from_levels(&[&[t1, t2]]);
        let c = Composer::new().compose(&stack, &ComposeOptions::default());
        assert!(
            (c.velocity - Vector2::new(2.0, 0.0)).norm() < 1e-14,
            "{}",
            c.velocity
        );
        assert_eq!(c.rank, 1);
    }

    #[test]
    fn method_names_round_trip() {
        for m in Method::ALL {
            assert_eq!(Method::from_name(m.name()), Some(m));
        }
        assert_eq!(Method::from_name("nope"), None);
        for s in PassingSide::ALL {
            assert_eq!(PassingSide::from_name(s.name()), Some(s));
        }
    }

    /// `Projector::add_equality`'s closed form for a fully active J = I task is the general
    /// lines (`v += N·v_task·a`, then `push`) bit for bit: the composition (signed zeros and
    /// all, from any starting v) and every field of the projector, for rates and speed limits
    /// that cap or do not, zeros of both signs, and with a rank-0 task pushed before (N = I
    /// still).
    #[test]
    fn add_equality_closed_form_is_the_general_update_bit_for_bit() {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            match x % 8 {
                0 => 0.0,
                1 => -0.0,
                _ => (x >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0,
            }
        };
        let opts = PinvOptions::default();
        let bits = |v: Vector2<f64>| [v.x.to_bits(), v.y.to_bits()];
        for k in 0..20_000 {
            let mut e = TaskEval::velocity(Vector2::new(next(), next()));
            e.speed_limit = if k % 3 == 0 {
                f64::INFINITY
            } else {
                next().abs()
            };
            let v0 = Vector2::new(next(), next());
            let mut fast = Projector::new();
            if k % 5 == 0 {
                // A rank-0 task first: N stays the plane.
                fast.push(&Matrix2::zeros(), 1.0, &opts);
            }
            let mut general = fast;
            let (mut v_fast, mut v_general) = (v0, v0);
            fast.add_equality(&e, 1.0, &mut v_fast, &opts);
            v_general += general.p * task_velocity(&e, &opts) * 1.0;
            general.push(&e.jacobian, 1.0, &opts);
            assert_eq!(bits(v_fast), bits(v_general), "task {e:?} from {v0}");
            assert_eq!(fast.p, general.p);
            assert_eq!(fast.p_full, general.p_full);
            assert!(matches!(fast.null, Null::Nothing) && matches!(general.null, Null::Nothing));
            assert_eq!(
                (
                    fast.rank,
                    fast.rank_loss,
                    fast.partial,
                    fast.sigma_min.to_bits()
                ),
                (
                    general.rank,
                    general.rank_loss,
                    general.partial,
                    general.sigma_min.to_bits()
                )
            );
        }
    }

    /// The lean slack path ahead of `compose_stack` gives what `compose_stack` gives, bit for
    /// bit, whenever it answers: random stacks of barriers (in band or not, partly active,
    /// slack or binding, some at the tolerance's edge) above a J = I task that caps or not.
    #[test]
    fn slack_closed_form_is_compose_stack_bit_for_bit() {
        let mut rng = towfleet_testkit::Rng(0x9e37_79b9_7f4a_7c15);
        let mut next = || rng.uniform(0.0, 1.0);
        let opts = ComposeOptions::default();
        let (mut answered, mut declined) = (0, 0);
        for k in 0..20_000 {
            let mut barriers = Vec::new();
            for _ in 0..1 + k % 4 {
                let a = next() * std::f64::consts::TAU;
                let mut b = TaskEval {
                    jacobian: Matrix2::new(a.cos(), a.sin(), 0.0, 0.0),
                    rate: Vector2::new(next() * 4.0 - 3.0, 0.0),
                    activation: [0.0, 0.5, 1.0, 1.0][(next() * 4.0) as usize],
                    kind: TaskKind::SetBased,
                    speed_limit: f64::INFINITY,
                    weight: 1.0,
                };
                if k % 7 == 0 {
                    // Right at the slack test's edge.
                    b.rate.x = 0.0;
                }
                barriers.push(b);
            }
            let mut e = TaskEval::velocity(Vector2::new(next() * 4.0 - 2.0, next() * 4.0 - 2.0));
            if k % 2 == 0 {
                e.speed_limit = next() * 2.0;
            }
            if k % 11 == 0 {
                e.rate.y = -0.0;
            }
            let mut stack = Stack::from_levels(&[&barriers, &[e]]);
            if k % 5 == 0 {
                // Every third bound about a centre (a current), drawn from k: the random
                // sequence stays that of the bound alone.
                stack.set_speed_disc(test_centre(k, 3), next() * 2.0);
            }
            let Some(lean) = slack_closed_form(&stack) else {
                declined += 1;
                continue;
            };
            answered += 1;
            let full = Composer::new().compose_stack(&stack, &opts);
            assert_eq!(lean, full, "stack {stack:?}");
            let bits = |v: Vector2<f64>| [v.x.to_bits(), v.y.to_bits()];
            assert_eq!(bits(lean.velocity), bits(full.velocity));
        }
        assert!(
            answered > 2_000 && declined > 2_000,
            "{answered} answered, {declined} declined"
        );
    }

    /// `SlackCheck` answers as `Composer::compose` does, bit for bit, and when it declines,
    /// `compose_beyond_closed_forms` does: random barrier levels of zero to seven tasks
    /// (inactive, partly or fully active, slack, binding, right at the slack test's edge, now
    /// and then non-finite or of the equality kind) under a velocity task that caps or not, is
    /// now and then partly active, not J = I, of a norm that overflows or non-finite, with and
    /// without a speed bound. Every field is compared through its `Debug` text, so that a −0
    /// for a +0 or a NaN shows.
    #[test]
    fn keep_inside_keeps_the_planes_from_an_anchor_far_larger_than_v() {
        // A level's solution of about 10⁸ m/s (for an ill-conditioned lower task's candidate,
        // whose components the null-space projection then removed) and a composed velocity of
        // 2 m/s outside the second plane: the point anchor + (v − anchor)·s rounds at 10⁻⁸ and
        // lands 1.6·10⁻⁸ outside it (a proptest case of
        // `top_level_barriers_hold_when_jointly_feasible`).
        let planes = [
            HalfPlane {
                normal: Vector2::new(-0.7448692354825514, 0.6672104780589402),
                bound: -1.5734573326860042,
            },
            HalfPlane {
                normal: Vector2::new(-0.9999146116007351, 0.013067880752100495),
                bound: -0.002928556125355369,
            },
        ];
        let anchor = Vector2::new(-71391644.71196404, -79701148.49605572);
        let v = Vector2::new(1.3084572990323604, -0.8975095032025356);
        for radius in [f64::INFINITY, 2.5] {
            let (k, moved) =
                keep_inside(&planes, &[true, true], anchor, v, radius, Vector2::zeros());
            assert!(moved);
            for p in &planes {
                let tol = CONSTRAINT_TOLERANCE * (1.0 + p.bound.abs());
                assert!(p.normal.dot(&k) - p.bound >= -tol, "{k:?} outside {p:?}");
            }
            assert!(
                k.norm() <= radius * (1.0 + CONSTRAINT_TOLERANCE),
                "{k:?} beyond {radius}"
            );
            // Near v (the anchor is 10⁸ away), not pulled towards the anchor.
            assert!((k - v).norm() < 3.0, "{k:?}");
        }
        // An anchor of the same scale as v: the common formula, unchanged.
        let near = Vector2::new(-1.0, -1.0);
        let (k, _) = keep_inside(
            &planes,
            &[true, true],
            near,
            v,
            f64::INFINITY,
            Vector2::zeros(),
        );
        let s = {
            let p = &planes[1];
            let at_v = p.normal.dot(&v) - p.bound;
            let at_a = (p.normal.dot(&near) - p.bound).max(0.0);
            at_a / (at_a - at_v)
        };
        assert_eq!(k, near + (v - near) * s);
    }

    /// A barrier kept above two equality tasks that exhaust its null space, the lowest one
    /// ill-conditioned (σ = 6.7·10⁻⁸, a velocity of 1.5·10⁷ m/s): strict priority gives v = 0
    /// (the barrier and v_y = 0 leave no freedom), on every path. The general projector's
    /// update left a round-off residue of 2·10⁻¹⁶ in N after rank 2, through which the lowest
    /// task moved v 1.6·10⁻⁹ out of the barrier, and `keep_inside` then returned the level's
    /// solution (−1.017, 0.0077), which breaks v_y = 0 (a proptest case of
    /// `fast_paths_match_the_svd_path` at 20,000 cases).
    #[test]
    fn an_exhausted_null_space_is_exactly_zero() {
        let mut barrier = TaskEval::equality(
            Matrix2::new(0.007571043715450008, 1.0, 0.0, 0.0),
            Vector2::zeros(),
        );
        barrier.kind = TaskKind::SetBased;
        let still = TaskEval::equality(Matrix2::new(0.0, 0.0, 0.0, -1.0), Vector2::zeros());
        let lowest = TaskEval::equality(
            Matrix2::new(0.0, -6.748796728708064e-8, -1.0, 0.0),
            Vector2::new(0.4397340128951768, 1.01732009367298),
        );
        let stack = [barrier, still, lowest];
        for damping in [
            Damping::None,
            Damping::Constant { lambda: 0.0 },
            Damping::Variable {
                epsilon: 1e-12,
                lambda_max: 0.0,
            },
        ] {
            let opts = ComposeOptions {
                pinv: PinvOptions::damped(damping),
                ..ComposeOptions::default()
            };
            let c = compose(&stack, &opts);
            assert!(c.velocity.norm() < 1e-12, "{damping:?}: {:?}", c.velocity);
            assert_eq!((c.rank, c.constraints_active), (2, 1), "{damping:?}");
        }
        // The projector itself: two independent rows through the general update leave exactly
        // nothing.
        let mut proj = Projector::new();
        let pinv = PinvOptions::damped(Damping::Constant { lambda: 0.0 });
        proj.push(
            &Matrix2::new(0.007571043715450008, 1.0, 0.0, 0.0),
            1.0,
            &pinv,
        );
        proj.push(&Matrix2::new(0.0, 0.0, 0.0, -1.0), 1.0, &pinv);
        assert_eq!(proj.rank, 2);
        assert_eq!(proj.p, Matrix2::zeros());
        assert_eq!(proj.p_full, Matrix2::zeros());
    }

    /// A level solved on the line a barrier above leaves, its point 10⁴ m/s away (a tie-break
    /// scaled to an ill-conditioned lower task's velocity): the barrier above, parallel to the
    /// line, holds on all of it to the rounding of that point, and the level's own barrier
    /// binds where the line crosses it. Regression (a proptest case of
    /// `fast_paths_match_the_svd_path`): the parallel barrier's test took the rounding, 4·10⁻¹²,
    /// for a violation, relaxed the level by 2.4·10⁻⁵ and returned v_x = −2.4·10⁻⁵ against
    /// v_x ≥ 0.
    #[test]
    fn a_level_on_a_far_line_keeps_its_barrier() {
        let mut above = TaskEval::equality(
            Matrix2::new(-0.6610310713809441, -1.0, 0.0, 0.0),
            Vector2::new(0.41586522156880795, 0.0),
        );
        above.kind = TaskKind::SetBased;
        let mut level = TaskEval::equality(Matrix2::new(1.0, 0.0, 0.0, 0.0), Vector2::zeros());
        level.kind = TaskKind::SetBased;
        let lowest = TaskEval::equality(
            Matrix2::new(
                -0.8440764648680646,
                0.5205751868928366,
                -1.0,
                0.6167403093107549,
            ),
            Vector2::new(0.0, 0.19412449028296494),
        );
        let c = compose(&[above, level, lowest], &ComposeOptions::default());
        assert!(!c.infeasible && c.relaxation == 0.0, "{c:?}");
        assert_eq!(c.constraints_active, 2);
        assert!(c.velocity.x >= -1e-9, "{:?}", c.velocity);
        // The vertex of the two barriers.
        assert!((c.velocity - Vector2::new(0.0, -0.41586522156880795)).norm() < 1e-6);
    }

    /// A speed disc's centre for test case `k`: 0 but for one case in `every`, then a current
    /// of up to 0.5 m/s in a direction drawn from k (m/s).
    fn test_centre(k: usize, every: usize) -> Vector2<f64> {
        if k % every == 1 {
            let a = k as f64 * 0.618;
            Vector2::new(a.cos(), a.sin()) * (0.5 * ((k / every) % 7) as f64 / 6.0)
        } else {
            Vector2::zeros()
        }
    }

    /// A random barrier's unit normal and rate for a request `v`: the normal spread round
    /// the circle, or against `v` (`head_on`, within 0.05 rad); the rate about n·v, binding
    /// (above), slack (below), right at it, or any in [−3, 1), and with `demanding` also a
    /// positive one in [0, 2).
    fn random_barrier(
        next: &mut impl FnMut() -> f64,
        v: Vector2<f64>,
        head_on: bool,
        demanding: bool,
    ) -> (Vector2<f64>, f64) {
        let a = if head_on {
            v.y.atan2(v.x) + std::f64::consts::PI + (next() - 0.5) * 0.1
        } else {
            next() * std::f64::consts::TAU
        };
        let n = Vector2::new(a.cos(), a.sin());
        let kinds = if demanding { 5.0 } else { 4.0 };
        let rate = match (next() * kinds) as usize {
            0 => n.dot(&v) + next(),
            1 => n.dot(&v) - next() * 3.0,
            2 => n.dot(&v) * (1.0 - 1e-10),
            3 if demanding => next() * 2.0,
            _ => next() * 4.0 - 3.0,
        };
        (n, rate)
    }

    /// Asserts that every case `key` of a random test was met at least `least` times.
    fn assert_reached(counts: &std::collections::BTreeMap<String, usize>, least: &[(&str, usize)]) {
        for &(key, least) in least {
            let n = counts.get(key).copied().unwrap_or(0);
            assert!(n >= least, "{key}: {n} < {least} ({counts:?})");
        }
    }

    /// What [`SlackCheck::compose_over`] made of a stack, for the tests' counts.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    enum Over {
        Single,
        Slack,
        OneBinding,
        General,
        Stack,
        Refused,
    }

    /// Checks [`SlackCheck::compose_over`] on the stack `barriers` / `e` under the speed disc
    /// (`centre`, `bound`) and the hint `motion`, composed with `opts`: a composition is
    /// `compose`'s, bit for bit (`Debug` of the whole `Composition`, signed zeros and NaN
    /// included), and so is `compose_general`'s when it says `General`.
    fn check_compose_over(
        barriers: &[TaskEval],
        e: &TaskEval,
        centre: Vector2<f64>,
        bound: f64,
        motion: Vector2<f64>,
        opts: &ComposeOptions,
    ) -> Over {
        let mut stack = Stack::from_levels(&[barriers, &[*e]]);
        stack.set_speed_disc(centre, bound);
        stack.set_motion(motion);
        let want = format!("{:?}", Composer::new().compose(&stack, opts));
        let Some(check) = SlackCheck::new(e, opts) else {
            return Over::Refused;
        };
        match check.compose_over(barriers, centre, bound, motion, opts) {
            SlackOutcome::Composed(c) => {
                assert_eq!(format!("{c:?}"), want, "stack {stack:?}");
                match (c.path, c.constraints_active) {
                    (ComposePath::Single, _) => Over::Single,
                    (_, 0) => Over::Slack,
                    _ => Over::OneBinding,
                }
            }
            SlackOutcome::General => {
                let got = Composer::new().compose_general(&stack, opts);
                assert_eq!(format!("{got:?}"), want, "stack {stack:?}");
                Over::General
            }
            SlackOutcome::Stack => Over::Stack,
        }
    }

    #[test]
    fn slack_check_is_compose_bit_for_bit() {
        let mut rng = towfleet_testkit::Rng(0x2545_f491_4f6c_dd1d);
        let mut next = || rng.uniform(0.0, 1.0);
        let opts = ComposeOptions::default();
        let (mut single, mut closed, mut declined, mut refused) = (0, 0, 0, 0);
        let mut outcomes = std::collections::BTreeMap::new();
        for k in 0..40_000 {
            let mut barriers = Vec::new();
            for _ in 0..k % 8 {
                let a = next() * std::f64::consts::TAU;
                let mut b = TaskEval {
                    jacobian: Matrix2::new(a.cos(), a.sin(), 0.0, 0.0),
                    rate: Vector2::new(next() * 4.0 - 3.0, 0.0),
                    activation: [0.0, -0.0, 0.5, 1.0, 1.0][(next() * 5.0) as usize],
                    kind: TaskKind::SetBased,
                    speed_limit: f64::INFINITY,
                    weight: 1.0,
                };
                match (next() * 40.0) as usize {
                    0 => b.rate.x = f64::NAN,
                    1 => b.activation = f64::NAN,
                    2 => b.kind = TaskKind::Equality,
                    3 => b.rate.x = 0.0,
                    _ => {}
                }
                barriers.push(b);
            }
            let mut e = TaskEval::velocity(Vector2::new(next() * 4.0 - 2.0, next() * 4.0 - 2.0));
            if k % 2 == 0 {
                e.speed_limit = next() * 2.0;
            }
            match k % 29 {
                0 => e.activation = 0.5,
                1 => e.jacobian[(0, 1)] = 0.25,
                2 => e.rate = Vector2::new(1e200, -1e200),
                3 => e.rate.y = f64::NAN,
                4 => e.rate = Vector2::new(-0.0, 0.0),
                _ => {}
            }
            let mut stack = Stack::from_levels(&[&barriers, &[e]]);
            // The bound as a planner hands it over: a speed, none, or a NaN or negative one
            // (none too).
            let bound = match k % 7 {
                0..=2 => next() * 2.5,
                3 => f64::NAN,
                4 => -1.0,
                _ => f64::INFINITY,
            };
            let centre = test_centre(k, 3);
            stack.set_speed_disc(centre, bound);
            // `compose_over` on the same stack, with a motion hint (sometimes not finite) and
            // the tie-break's and the blocked turn's options varied.
            let motion = match k % 5 {
                0 => Vector2::new(next() - 0.5, next() - 0.5),
                1 => Vector2::new(f64::NAN, 1.0),
                _ => Vector2::zeros(),
            };
            let mut with = opts;
            if k % 3 == 0 {
                with.blocked_turn = 0.5;
            }
            if k % 11 == 0 {
                with.tie_break_ratio = 0.0;
            }
            let over = check_compose_over(&barriers, &e, centre, bound, motion, &with);
            *outcomes.entry(format!("{over:?}")).or_insert(0) += 1;
            let want = format!("{:?}", Composer::new().compose(&stack, &opts));
            let Some(check) = SlackCheck::new(&e, &opts) else {
                refused += 1;
                continue;
            };
            let got = match check.over_disc(&barriers, centre, bound) {
                Some(c) => {
                    match c.path {
                        ComposePath::Single => single += 1,
                        _ => closed += 1,
                    }
                    c
                }
                None => {
                    declined += 1;
                    Composer::new().compose_beyond_closed_forms(&stack, &opts)
                }
            };
            assert_eq!(format!("{got:?}"), want, "stack {stack:?}");
        }
        assert!(
            single > 2_000 && closed > 2_000 && declined > 2_000 && refused > 2_000,
            "{single} one-task, {closed} all-slack, {declined} declined, {refused} refused"
        );
        // Every answer of `compose_over` was reached, each many times (the equality task
        // among the barriers, 1 in 40 of them, is the rare one).
        assert_reached(
            &outcomes,
            &[
                ("Single", 2_000),
                ("Slack", 2_000),
                ("OneBinding", 1_000),
                ("General", 2_000),
                ("Stack", 200),
                ("Refused", 2_000),
            ],
        );
    }

    /// `compose_over` for one binding barrier whose row lies about the pseudoinverse's
    /// absolute threshold (10⁻¹² by default; its plane is a plane all the same): at or above
    /// it, the one-binding closed form; below it, the correction is dropped (the projector
    /// keeps the whole plane), the velocity leaves the plane and the general path decides, as
    /// `compose` has it; bit for bit either way.
    #[test]
    fn one_binding_with_a_row_about_the_threshold_is_compose() {
        let opts = ComposeOptions::default();
        let (mut one_binding, mut general) = (0, 0);
        for (k, scale) in [1e-13, 5e-13, 1e-12, 2e-12, 1e-11, 1.0]
            .into_iter()
            .enumerate()
        {
            for side in [-1.0, 1.0] {
                let n = Vector2::new(-1.0, 0.1 * side).normalize() * scale;
                let barrier = TaskEval {
                    jacobian: Matrix2::new(n.x, n.y, 0.0, 0.0),
                    rate: Vector2::new(-0.2 * scale, 0.0),
                    activation: 1.0,
                    kind: TaskKind::SetBased,
                    speed_limit: f64::INFINITY,
                    weight: 1.0,
                };
                let own = TaskEval::velocity(Vector2::new(1.0, 0.05 * k as f64));
                let over = check_compose_over(
                    &[barrier],
                    &own,
                    Vector2::zeros(),
                    f64::INFINITY,
                    Vector2::zeros(),
                    &opts,
                );
                one_binding += usize::from(over == Over::OneBinding);
                general += usize::from(over == Over::General);
            }
        }
        assert_eq!((one_binding, general), (8, 4));
    }

    /// The general path written out for a planner's stack (`exact_barriers`) gives what the
    /// general path level by level gives, bit for bit (`Debug` of the whole composition):
    /// random levels of up to nine barriers (one or two rows, partly active, inactive, NaN or
    /// non-finite now and then, conflicting so that the level is infeasible, head-on for the
    /// tie-break) over a velocity task that caps or not, with and without a speed disc, a
    /// motion hint, the blocked turn and the tie-break; and `None` for the stacks it does not
    /// read (an equality task among the barriers, a velocity task partly active or not J = I).
    #[test]
    fn exact_barriers_is_the_general_path_bit_for_bit() {
        let mut rng = towfleet_testkit::Rng(0x9e37_79b9_7f4a_7c15);
        let mut next = || rng.uniform(0.0, 1.0);
        let mut counts = std::collections::BTreeMap::new();
        let mut count = |key: &str| *counts.entry(key.to_string()).or_insert(0) += 1;
        for k in 0..40_000 {
            let mut opts = ComposeOptions::default();
            if k % 3 == 0 {
                opts.blocked_turn = 0.5;
            }
            if k % 13 == 0 {
                opts.tie_break_ratio = 0.0;
            }
            let v = Vector2::new(next() * 4.0 - 2.0, next() * 4.0 - 2.0);
            let mut barriers = Vec::new();
            for b in 0..k % 10 {
                // Demanding rates too (ρ > 0, which several barriers of opposed normals cannot
                // all meet).
                let (n, rate) = random_barrier(&mut next, v, b == 0 && k % 4 == 0, true);
                let mut e = TaskEval {
                    jacobian: Matrix2::new(n.x, n.y, 0.0, 0.0),
                    rate: Vector2::new(rate, 0.0),
                    activation: [0.0, -0.0, 0.5, 1.0, 1.0, 1.0][(next() * 6.0) as usize],
                    kind: TaskKind::SetBased,
                    speed_limit: f64::INFINITY,
                    weight: 1.0,
                };
                match (next() * 60.0) as usize {
                    0 => e.rate.x = f64::NAN,
                    1 => e.activation = f64::NAN,
                    2 => e.kind = TaskKind::Equality,
                    3 | 4 => {
                        // Two rows: a box-like barrier.
                        e.jacobian = Matrix2::new(n.x, n.y, -n.y, n.x);
                        e.rate = Vector2::new(rate, next() * 2.0 - 1.5);
                    }
                    _ => {}
                }
                barriers.push(e);
            }
            let mut e = TaskEval::velocity(v);
            if k % 2 == 0 {
                e.speed_limit = next() * 2.0;
            }
            match k % 31 {
                0 => e.activation = 0.5,
                1 => e.jacobian[(0, 1)] = 0.25,
                2 => e.rate.y = f64::NAN,
                _ => {}
            }
            let mut stack = Stack::from_levels(&[&barriers, &[e]]);
            if k % 4 == 1 {
                stack.set_speed_disc(test_centre(k, 3), 0.3 + next() * 2.0);
            }
            if k % 5 == 0 {
                stack.set_motion(Vector2::new(next() - 0.5, next() - 0.5));
            }
            let Some(fast) = Composer::new().exact_barriers(&stack, &opts) else {
                count("declined");
                continue;
            };
            let general = Composer::new().general_levels(&stack, &opts);
            assert_eq!(
                format!("{fast:?}"),
                format!("{general:?}"),
                "stack {stack:?}"
            );
            count("answered");
            for (on, key) in [
                (fast.infeasible, "infeasible"),
                (fast.tie_break, "tie-break"),
                (fast.turned, "turned"),
                (fast.non_finite > 0, "non-finite"),
                (fast.constraints_active >= 2, "two kept"),
                (fast.constraints_active == 0, "none kept"),
            ] {
                if on {
                    count(key);
                }
            }
        }
        assert_reached(
            &counts,
            &[
                ("answered", 20_000),
                ("declined", 2_000),
                ("infeasible", 500),
                ("tie-break", 1_000),
                ("turned", 1_000),
                ("non-finite", 200),
                ("two kept", 2_000),
                ("none kept", 2_000),
            ],
        );
    }

    /// The exact method's closed form (`fast_exact`) gives what the general path gives, bit
    /// for bit, whenever it answers: random levels of one to five barriers (in band or not,
    /// partly active, slack, binding, clear of the projection or close to it, head-on for the
    /// tie-break) above a J = I task that caps or not, with and without a speed bound and the
    /// blocked turn.
    #[test]
    fn fast_exact_is_the_general_path_bit_for_bit() {
        let mut rng = towfleet_testkit::Rng(0x853c_49e6_748f_ea9b);
        let mut next = || rng.uniform(0.0, 1.0);
        let (mut answered, mut declined, mut several) = (0, 0, 0);
        let mut outcomes = std::collections::BTreeMap::new();
        for k in 0..60_000 {
            let mut opts = ComposeOptions::default();
            if k % 3 == 0 {
                opts.blocked_turn = 0.5;
            }
            let v = Vector2::new(next() * 4.0 - 2.0, next() * 4.0 - 2.0);
            let mut barriers = Vec::new();
            for b in 0..1 + k % 5 {
                // Every 4th stack's first barrier against the request: the head-on case of
                // the tie-break.
                let (n, rate) = random_barrier(&mut next, v, b == 0 && k % 4 == 0, false);
                barriers.push(TaskEval {
                    jacobian: Matrix2::new(n.x, n.y, 0.0, 0.0),
                    rate: Vector2::new(rate, 0.0),
                    activation: [0.0, 0.5, 1.0, 1.0][(next() * 4.0) as usize],
                    kind: TaskKind::SetBased,
                    speed_limit: f64::INFINITY,
                    weight: 1.0,
                });
            }
            let mut e = TaskEval::velocity(v);
            if k % 2 == 0 {
                e.speed_limit = next() * 2.0;
            }
            let mut stack = Stack::from_levels(&[&barriers, &[e]]);
            let (centre, bound) = if k % 5 == 0 {
                (test_centre(k, 3), 0.5 + next() * 2.0)
            } else {
                (Vector2::zeros(), f64::INFINITY)
            };
            stack.set_speed_disc(centre, bound);
            // `compose_over` on these stacks of one barrier binding among several, with the
            // vehicle's motion as the hint now and then.
            let motion = if k % 7 == 0 {
                Vector2::new(next() - 0.5, next() - 0.5)
            } else {
                Vector2::zeros()
            };
            let over = check_compose_over(&barriers, &e, centre, bound, motion, &opts);
            *outcomes.entry(format!("{over:?}")).or_insert(0) += 1;
            let Some(fast) = fast_exact(&stack, &opts) else {
                declined += 1;
                continue;
            };
            answered += 1;
            if barriers.iter().filter(|b| b.activation > 0.0).count() > 1
                && fast.constraints_active == 1
            {
                several += 1;
            }
            let general = Composer::new().general(&stack, &opts);
            let bits = |v: Vector2<f64>| [v.x.to_bits(), v.y.to_bits()];
            assert_eq!(
                bits(fast.velocity),
                bits(general.velocity),
                "stack {stack:?}, {fast:?}, {general:?}"
            );
            assert_eq!(
                Composition {
                    path: general.path,
                    ..fast
                },
                general,
                "stack {stack:?}"
            );
        }
        assert!(
            answered > 10_000 && declined > 5_000 && several > 2_000,
            "{answered} answered, {declined} declined, {several} with one of several binding"
        );
        assert_reached(
            &outcomes,
            &[
                ("Single", 2_000),
                ("Slack", 2_000),
                ("OneBinding", 2_000),
                ("General", 2_000),
            ],
        );
    }

    proptest::proptest! {
        /// The augmented projector with partial activations stays an orthogonal-projector-like
        /// operator: symmetric, with every eigenvalue in [0, 1], whatever the tasks, their
        /// activations and the damping.
        #[test]
        fn partially_active_projector_is_symmetric_with_eigenvalues_in_0_1(
            tasks in proptest::collection::vec(
                ((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 0.0f64..=1.0,
                 proptest::bool::ANY),
                1..5),
            damped in proptest::bool::ANY,
        ) {
            let opts = if damped {
                PinvOptions::damped(Damping::Constant { lambda: 0.1 })
            } else {
                PinvOptions::default()
            };
            let mut proj = Projector::new();
            for ((a, b, c, d), act, one_row) in tasks {
                let j = if one_row { Matrix2::new(a, b, 0.0, 0.0) } else { Matrix2::new(a, b, c, d) };
                proj.push(&j, act, &opts);
                let p = proj.p;
                proptest::prop_assert!((p - p.transpose()).amax() <= 1e-14);
                let eig = p.symmetric_eigenvalues();
                for e in eig.iter() {
                    proptest::prop_assert!(*e >= -1e-12 && *e <= 1.0 + 1e-12, "eigenvalue {} of {}", e, p);
                }
            }
        }
    }
}
