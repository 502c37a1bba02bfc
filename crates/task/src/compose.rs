//! Composition of a priority stack of tasks into one desired planar velocity.
//!
//! Tasks come highest priority first. With vₖ = Jₖ†(σ̇ₖ,d + Λₖσ̃ₖ) (eq. 33), capped at the task's
//! speed limit, and activations aₖ ∈ [0, 1]:
//!
//! - [`Method::Exact`] (default): v = a₁v₁ + N₁(a₂v₂) + N₁₂(a₃v₃) + …, where N₁..ₖ is the
//!   null-space projector of the *augmented* Jacobian of all tasks above, built recursively as
//!   N₁..ₖ = N₁..ₖ₋₁ − aₖ (JₖN₁..ₖ₋₁)†(JₖN₁..ₖ₋₁). For fully active tasks this is exactly
//!   I − J₁..ₖ†J₁..ₖ, so Jᵢ N₁..ₖ = 0 for every i ≤ k: no lower task can change what a higher task
//!   achieves (strict priority in the singularity-robust form of Chiaverini 1997). A set-based
//!   task enters as the minimal correction v ← v + aₖ(JₖN₁..ₖ₋₁)†(ρₖ − Jₖv) (the Nakamura form),
//!   so that several active constraints each hold exactly (Jₖv = ρₖ) where they are compatible;
//!   for one constraint above everything else both forms coincide with eq. 48.
//! - [`Method::Nested`]: the paper's eq. 35-36, v = v₁ + N₁(v₂ + N₂(v₃ + …)) with each task's own
//!   Nₖ = I − aₖJₖ†Jₖ. Exact for two tasks; with three it lets task 3 disturb task 2 unless the
//!   projectors commute (kept for reproducing the paper; see the tests).
//! - [`Method::WeightedSum`]: motor schema, v = Σ wₖaₖvₖ, a set-based task contributing its
//!   push-out Jₖ†max(ρₖ, 0) only (a repulsive schema).
//! - [`Method::Layered`]: subsumption, the highest active task suppresses the rest:
//!   v = aₖvₖ + (1 − aₖ)·(layered rest); an active set-based task circles its centre at the speed
//!   of the rest (wall following), so the vehicle keeps moving.
//!
//! ## Set-based gating (Moe et al. 2016), shared by every method
//! A set-based task's reference ρₖ = Λ(σ_d − σ) is the slowest allowed rate of σ: negative
//! outside the boundary (a bounded approach, σ̇ ≥ −Λ(σ − σ_d)), positive inside (push back).
//! The lower (equality) tasks are first composed alone, giving v_free. Going down the set-based
//! tasks, each is kept only if the candidate velocity (v_free with what the set-based tasks
//! above removed) would change σ more slowly than allowed, Jₖv < ρₖ; a gated-off task gets
//! effective activation 0. Where the gate flips, Jₖv = ρₖ, so the projection v₁ + N₁v equals v:
//! the composed velocity is a continuous function of the state and does not chatter.
//!
//! ## Tie-break: a goal straight behind the centre
//! When a set-based task is active and the candidate velocity points (almost) straight at its
//! centre, N v ≈ 0 and pure NSB stalls on the boundary (the paper's Case 3 has this geometry).
//! If the tangential part |t·v| of the candidate is below `tie_break_ratio·|v|`, it is raised to
//! that size, keeping its sign; an exactly zero (|t·v| ≤ 1e-9·|v|) tangential part takes the
//! sign of [`PassingSide`]. The tangent is t = (−n_y, n_x) for the normal n = Jₖᵀ, so
//! [`PassingSide::CounterClockwise`] circles the centre counter-clockwise (the obstacle on the
//! vehicle's left).

use nalgebra::{Matrix2, Vector2};

use crate::pinv::{Damping, PinvOptions, SmallSvd};
use crate::task::{TaskEval, TaskKind};

/// Tangential parts below this fraction of |v| count as exactly zero in the tie-break
/// (default 1e-9, dimensionless); they take the sign of [`PassingSide`].
pub const TIE_ZERO_RATIO: f64 = 1e-9;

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

    /// The configuration name: `"nsb"`, `"nsb-nested"`, `"weighted-sum"`, `"layered"`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => "nsb",
            Method::Nested => "nsb-nested",
            Method::WeightedSum => "weighted-sum",
            Method::Layered => "layered",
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
    /// Passing side for an exact head-on approach (default counter-clockwise).
    pub passing_side: PassingSide,
}

impl Default for ComposeOptions {
    fn default() -> Self {
        Self {
            method: Method::Exact,
            pinv: PinvOptions::default(),
            tie_break_ratio: 0.1,
            passing_side: PassingSide::CounterClockwise,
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

fn shape(j: &Matrix2<f64>) -> Shape {
    if j[(1, 0)] == 0.0 && j[(1, 1)] == 0.0 {
        Shape::Row(Vector2::new(j[(0, 0)], j[(0, 1)]))
    } else if *j == Matrix2::identity() {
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
        self.p = symmetrize(&(self.p - svd.row_space_projector_above(threshold) * a));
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
            (Null::Plane, None) if *j == Matrix2::identity() => {
                self.null = Null::Nothing;
                self.p = Matrix2::zeros();
                self.sigma_min = self.sigma_min.min(1.0);
                Some(2)
            }
            _ => None,
        }
    }
}

/// Applies the set-based gating and tie-break; writes effective activations into
/// `effective` (same length as `evals`) and returns (tie-break velocity Δ, index of the last
/// kept set-based task, number kept, tie-break used).
fn gate(
    evals: &[TaskEval],
    effective: &mut [f64],
    opts: &ComposeOptions,
) -> (Vector2<f64>, Option<usize>, usize, bool) {
    // v_free: the equality tasks alone, exact composition.
    let mut proj = Projector::new();
    let mut v_free = Vector2::zeros();
    for e in evals
        .iter()
        .filter(|e| e.kind == TaskKind::Equality && e.activation > 0.0)
    {
        v_free += proj.p * task_velocity(e, &opts.pinv) * e.activation;
        proj.push(&e.jacobian, e.activation, &opts.pinv);
    }
    let mut candidate = v_free;
    let mut delta = Vector2::zeros();
    let mut last = None;
    let mut kept = 0;
    let mut tie = false;
    let mut set_proj = Projector::new();
    let mut set_velocity = Vector2::zeros();
    for (k, e) in evals.iter().enumerate() {
        effective[k] = e.activation;
        if e.kind != TaskKind::SetBased || e.activation <= 0.0 {
            continue;
        }
        let approach = e.jacobian * candidate;
        let rows = if e.jacobian.row(1).iter().all(|&x| x == 0.0) {
            1
        } else {
            2
        };
        let inward = (0..rows).any(|r| approach[r] < e.rate[r]);
        if !inward {
            effective[k] = 0.0;
            continue;
        }
        kept += 1;
        last = Some(k);
        let row = Vector2::new(e.jacobian[(0, 0)], e.jacobian[(0, 1)]);
        let one_row = e.jacobian.row(1).iter().all(|&x| x == 0.0);
        let speed = candidate.norm();
        let rn = row.norm();
        if inward && one_row && rn > 0.0 && speed > 0.0 && opts.tie_break_ratio > 0.0 {
            let t = Vector2::new(-row.y, row.x) / rn;
            let ct = t.dot(&candidate);
            let floor = opts.tie_break_ratio * speed;
            if ct.abs() < floor {
                let sign = if ct.abs() <= TIE_ZERO_RATIO * speed {
                    opts.passing_side.sign()
                } else {
                    ct.signum()
                };
                let d = t * ((sign * floor - ct) * e.activation);
                delta += d;
                candidate += d;
                tie = true;
            }
        }
        // The candidate becomes what the exact composition gives so far: the set-based
        // corrections, plus N₁..ₖ (v_free + Δ).
        set_proj.constrain(
            &e.jacobian,
            &e.rate,
            e.activation,
            &mut set_velocity,
            &opts.pinv,
        );
        candidate = set_velocity + set_proj.p * (v_free + delta);
    }
    (delta, last, kept, tie)
}

/// Composes a priority stack (highest priority first) into one velocity.
///
/// `evals` is read; `scratch` must be at least as long as `evals` and receives the effective
/// activations (after gating). No heap allocation.
///
/// # Example: eq. 48 for a vehicle inside the safety distance
/// ```
/// use nalgebra::Vector2;
/// use towfleet_task::{compose, ComposeOptions, ObstacleTask, BarrierParams, TargetTask, Task, TaskContext};
/// let ctx = TaskContext::at(Vector2::new(0.0, 0.3)); // 0.3 m from the centre, d = 0.5
/// let obstacle = ObstacleTask { centre: Vector2::zeros(), params: BarrierParams::default() };
/// let target = TargetTask { target: Vector2::new(2.0, 0.3), gain: 1.0, speed_max: 10.0 };
/// let evals = [obstacle.evaluate(&ctx), target.evaluate(&ctx)];
/// let mut scratch = [0.0; 2];
/// let c = compose(&evals, &mut scratch, &ComposeOptions::default()).unwrap();
/// // v₁ = r̂Λ(d − σ) = (0, 0.2); N₁v₂ = (I − r̂r̂ᵀ)(2, 0) = (2, 0).
/// assert!((c.velocity - Vector2::new(2.0, 0.2)).norm() < 1e-12);
/// ```
pub fn compose(
    evals: &[TaskEval],
    scratch: &mut [f64],
    opts: &ComposeOptions,
) -> Result<Composition, crate::TaskError> {
    if scratch.len() < evals.len() {
        return Err(crate::TaskError::ScratchTooSmall {
            needed: evals.len(),
            got: scratch.len(),
        });
    }
    // Fast path: one equality task (the common case of a vehicle with nothing nearby) composes
    // to its own velocity under every method (times its weight in the weighted sum).
    if let [e] = evals
        && e.kind == TaskKind::Equality
    {
        scratch[0] = e.activation;
        // The commonest stack of all, a fully active J = I task without damping, in closed
        // form: v = cap(ρ), rank 2, σ_min = 1 (what the general lines below give).
        if e.activation == 1.0
            && opts.pinv.damping == Damping::None
            && opts.method != Method::WeightedSum
            && e.jacobian == Matrix2::identity()
        {
            let v = cap(e.rate, e.speed_limit);
            return Ok(Composition {
                velocity: if v.x.is_finite() && v.y.is_finite() {
                    v
                } else {
                    Vector2::zeros()
                },
                active: 1,
                constraints_active: 0,
                rank: 2,
                rank_loss: false,
                sigma_min: 1.0,
                tie_break: false,
            });
        }
        let mut proj = Projector::new();
        let mut velocity = Vector2::zeros();
        if e.activation > 0.0 {
            let w = if opts.method == Method::WeightedSum {
                e.weight
            } else {
                1.0
            };
            velocity = task_velocity(e, &opts.pinv) * (e.activation * w);
            proj.push(&e.jacobian, e.activation, &opts.pinv);
        }
        if !velocity.iter().all(|x| x.is_finite()) {
            velocity = Vector2::zeros();
        }
        return Ok(Composition {
            velocity,
            active: usize::from(e.activation > 0.0),
            constraints_active: 0,
            rank: proj.rank,
            rank_loss: proj.rank_loss,
            sigma_min: proj.sigma_min,
            tie_break: false,
        });
    }
    let effective = &mut scratch[..evals.len()];
    let (delta, last_set, constraints_active, tie_break) = gate(evals, effective, opts);
    let effective = &*effective;

    // Rank report: the augmented projector down the active stack, whatever the method.
    let mut proj = Projector::new();
    let mut velocity = Vector2::zeros();
    let mut active = 0;
    match opts.method {
        Method::Exact => {
            for (k, e) in evals.iter().enumerate() {
                let a = effective[k];
                if a > 0.0 {
                    active += 1;
                    if e.kind == TaskKind::SetBased {
                        proj.constrain(&e.jacobian, &e.rate, a, &mut velocity, &opts.pinv);
                    } else {
                        velocity += proj.p * task_velocity(e, &opts.pinv) * a;
                        proj.push(&e.jacobian, a, &opts.pinv);
                    }
                }
                if Some(k) == last_set {
                    velocity += proj.p * delta;
                }
            }
        }
        Method::Nested => {
            let mut acc = Vector2::zeros();
            for (k, e) in evals.iter().enumerate().rev() {
                if Some(k) == last_set {
                    acc += delta;
                }
                let a = effective[k];
                if a > 0.0 {
                    let n = crate::pinv::null_space_projector(&e.jacobian, &opts.pinv);
                    let nk = Matrix2::identity() - (Matrix2::identity() - n) * a;
                    acc = task_velocity(e, &opts.pinv) * a + nk * acc;
                }
            }
            velocity = acc;
            for (k, e) in evals.iter().enumerate() {
                if effective[k] > 0.0 {
                    active += 1;
                    proj.push(&e.jacobian, effective[k], &opts.pinv);
                }
            }
        }
        Method::WeightedSum => {
            for (k, e) in evals.iter().enumerate() {
                let a = effective[k];
                if a > 0.0 {
                    active += 1;
                    let own = if e.kind == TaskKind::SetBased {
                        repulsive_velocity(e, &opts.pinv)
                    } else {
                        task_velocity(e, &opts.pinv)
                    };
                    velocity += own * (a * e.weight);
                    proj.push(&e.jacobian, a, &opts.pinv);
                }
            }
            if last_set.is_some() {
                velocity += delta;
            }
        }
        Method::Layered => {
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
                let one_row = e.jacobian.row(1).iter().all(|&x| x == 0.0);
                let behaviour = if e.kind == TaskKind::SetBased && one_row && row.norm() > 0.0 {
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
            velocity = rest;
            for (k, e) in evals.iter().enumerate() {
                if effective[k] > 0.0 {
                    active += 1;
                    proj.push(&e.jacobian, effective[k], &opts.pinv);
                }
            }
        }
    }
    if !velocity.iter().all(|x| x.is_finite()) {
        velocity = Vector2::zeros();
    }
    Ok(Composition {
        velocity,
        active,
        constraints_active,
        rank: proj.rank,
        rank_loss: proj.rank_loss,
        sigma_min: proj.sigma_min,
        tie_break,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::{BarrierParams, FormationTask, ObstacleTask, TargetTask};
    use crate::{Task, TaskContext};

    fn run(evals: &[TaskEval], method: Method) -> Composition {
        let mut s = [0.0; 8];
        compose(evals, &mut s, &ComposeOptions::with_method(method)).expect("scratch fits")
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
        let mut s = [0.0; 2];
        let no_tie = compose(
            &evals,
            &mut s,
            &ComposeOptions {
                tie_break_ratio: 0.0,
                ..ComposeOptions::default()
            },
        )
        .expect("scratch fits");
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

    #[test]
    fn scratch_too_small_is_an_error() {
        let t = TaskEval::velocity(Vector2::new(1.0, 0.0));
        let mut s = [0.0; 1];
        assert!(compose(&[t, t], &mut s, &ComposeOptions::default()).is_err());
    }

    #[test]
    fn method_names_round_trip() {
        for m in Method::ALL {
            assert_eq!(Method::from_name(m.name()), Some(m));
        }
        assert_eq!(Method::from_name("nope"), None);
    }
}
