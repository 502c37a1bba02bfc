//! The [`Task`] trait: the extension point a planner implements to add its own behaviour.
//!
//! A task i has a value σᵢ(η), a Jacobian Jᵢ = ∂σᵢ/∂η, a desired value σᵢ,d with rate σ̇ᵢ,d and a
//! gain Λᵢ (eq. 30-31). Its velocity is (eq. 33)
//!
//! ```text
//! vᵢ = Jᵢ† (σ̇ᵢ,d + Λᵢ σ̃ᵢ),   σ̃ᵢ = σᵢ,d − σᵢ
//! ```
//!
//! Tasks here act on a vehicle's planar position η ∈ ℝ² (the NSB layer outputs a desired planar
//! velocity). A planar task has dimension m = 1 or 2; values and Jacobians are stored padded to
//! two rows ([`TaskVector`], [`TaskJacobian`]), the unused row zero. A zero row changes neither
//! J† (its column of J† is zero) nor the null-space projector, so every task shares one static
//! type and no evaluation allocates.

use nalgebra::{Matrix2, Vector2};

/// A task value σ or rate, padded to two components (unused components are zero).
pub type TaskVector = Vector2<f64>;
/// A task Jacobian J (m × 2), padded to 2 × 2 (unused rows are zero).
pub type TaskJacobian = Matrix2<f64>;

/// What a task sees of its vehicle at the time of evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskContext {
    /// Simulation time (s).
    pub time: f64,
    /// Planar position η = (x, y) (m, earth frame).
    pub position: Vector2<f64>,
    /// Planar velocity η̇ = (ẋ, ẏ) (m/s, earth frame).
    pub velocity: Vector2<f64>,
    /// Heading ψ (rad, wrapped to (−π, π]).
    pub heading: f64,
}

impl TaskContext {
    /// A context at rest at `position`, heading 0, time 0.
    #[inline]
    pub fn at(position: Vector2<f64>) -> Self {
        Self {
            time: 0.0,
            position,
            velocity: Vector2::zeros(),
            heading: 0.0,
        }
    }
}

/// How a task's validity is defined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskKind {
    /// An equality task: σ should track σ_d (go-to-target, formation).
    Equality,
    /// A set-based (inequality) task with valid set σ ≥ σ_d (obstacle, separation; Moe et al.
    /// 2016). It constrains the lower tasks only when they would drive σ out of the set; see
    /// [`crate::compose()`] for the gating rule.
    SetBased,
}

/// One task evaluated at one state: everything the composition needs, in static types.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskEval {
    /// Jacobian J, padded to 2 × 2.
    pub jacobian: TaskJacobian,
    /// The task-space reference σ̇_d + Λ σ̃ (units of σ per second), padded.
    pub rate: TaskVector,
    /// Activation a ∈ [0, 1] from the task itself (0 inactive, 1 fully active).
    pub activation: f64,
    /// Equality or set-based.
    pub kind: TaskKind,
    /// Upper bound on |vᵢ| (m/s); `f64::INFINITY` for none.
    pub speed_limit: f64,
    /// Weight in the weighted-sum (motor schema) arbitration (dimensionless, default 1).
    pub weight: f64,
}

impl TaskEval {
    /// An equality task with Jacobian `jacobian` and reference `rate`, fully active.
    #[inline]
    pub fn equality(jacobian: TaskJacobian, rate: TaskVector) -> Self {
        Self {
            jacobian,
            rate,
            activation: 1.0,
            kind: TaskKind::Equality,
            speed_limit: f64::INFINITY,
            weight: 1.0,
        }
    }

    /// A planar velocity task, J = I, reference `velocity` (m/s).
    #[inline]
    pub fn velocity(velocity: Vector2<f64>) -> Self {
        Self::equality(Matrix2::identity(), velocity)
    }
}

/// A prioritized task: the extension point for downstream planners.
///
/// Required: [`value`](Task::value), [`jacobian`](Task::jacobian), [`desired`](Task::desired).
/// Everything else has a default. A task is usable as `&T`, `Box<dyn Task>` or `&dyn Task`.
///
/// # Example: a planner's own task
/// ```
/// use nalgebra::{Matrix2, Vector2};
/// use towfleet_task::{Task, TaskContext, TaskVector, TaskJacobian};
///
/// /// Hold the depth-contour line y = y0 (a 1-D task σ = y).
/// struct HoldLine { y0: f64 }
/// impl Task for HoldLine {
///     fn name(&self) -> &str { "hold-line" }
///     fn dim(&self) -> usize { 1 }
///     fn value(&self, ctx: &TaskContext) -> TaskVector { Vector2::new(ctx.position.y, 0.0) }
///     fn jacobian(&self, _: &TaskContext) -> TaskJacobian { Matrix2::new(0.0, 1.0, 0.0, 0.0) }
///     fn desired(&self, _: &TaskContext) -> TaskVector { Vector2::new(self.y0, 0.0) }
/// }
/// let e = HoldLine { y0: 2.0 }.evaluate(&TaskContext::at(Vector2::new(0.0, 0.5)));
/// assert_eq!(e.rate, Vector2::new(1.5, 0.0)); // Λ σ̃ with Λ = 1
/// ```
pub trait Task {
    /// A short name for reports (default `"task"`).
    fn name(&self) -> &str {
        "task"
    }

    /// Task dimension m (1 or 2 for planar tasks; default 2).
    fn dim(&self) -> usize {
        2
    }

    /// Task value σ(η), padded to two components.
    fn value(&self, ctx: &TaskContext) -> TaskVector;

    /// Jacobian J(η) = ∂σ/∂η, padded to 2 × 2.
    fn jacobian(&self, ctx: &TaskContext) -> TaskJacobian;

    /// Desired value σ_d (for a set-based task: the lower bound of the valid set).
    fn desired(&self, ctx: &TaskContext) -> TaskVector;

    /// Desired rate σ̇_d (default zero).
    fn desired_rate(&self, _ctx: &TaskContext) -> TaskVector {
        TaskVector::zeros()
    }

    /// Task error σ̃ = σ_d − σ (default). Override for angles, to wrap them.
    fn error(&self, ctx: &TaskContext) -> TaskVector {
        self.desired(ctx) - self.value(ctx)
    }

    /// Gain Λ = λ I (default 1, 1/s).
    fn gain(&self) -> f64 {
        1.0
    }

    /// Equality or set-based (default equality).
    fn kind(&self) -> TaskKind {
        TaskKind::Equality
    }

    /// Activation a ∈ [0, 1] (default 1: always active).
    fn activation(&self, _ctx: &TaskContext) -> f64 {
        1.0
    }

    /// Upper bound on this task's velocity |vᵢ| (m/s; default none).
    fn speed_limit(&self) -> f64 {
        f64::INFINITY
    }

    /// Weight in the weighted-sum arbitration (default 1).
    fn weight(&self) -> f64 {
        1.0
    }

    /// Evaluates the task at `ctx`: J and the reference σ̇_d + Λσ̃ of eq. 33, rows beyond
    /// [`dim`](Task::dim) zeroed. For a set-based task outside its set boundary the reference
    /// Λ(σ_d − σ) is negative: it is the fastest allowed approach to the boundary, and the
    /// composition applies it only when the lower tasks would approach faster (see
    /// [`crate::compose()`]), so the task never pulls a vehicle onto the boundary.
    fn evaluate(&self, ctx: &TaskContext) -> TaskEval {
        let mut jacobian = self.jacobian(ctx);
        let error = self.error(ctx);
        let mut rate = self.desired_rate(ctx) + self.gain() * error;
        for row in self.dim().min(2)..2 {
            jacobian.row_mut(row).fill(0.0);
            rate[row] = 0.0;
        }
        let activation = self.activation(ctx);
        TaskEval {
            jacobian,
            rate,
            activation: if activation.is_finite() {
                activation.clamp(0.0, 1.0)
            } else {
                0.0
            },
            kind: self.kind(),
            speed_limit: self.speed_limit(),
            weight: self.weight(),
        }
    }
}

/// Forwards every [`Task`] method through a pointer type.
macro_rules! forward_task {
    ($($ptr:ty),*) => {$(
        impl<T: Task + ?Sized> Task for $ptr {
            fn name(&self) -> &str { (**self).name() }
            fn dim(&self) -> usize { (**self).dim() }
            fn value(&self, ctx: &TaskContext) -> TaskVector { (**self).value(ctx) }
            fn jacobian(&self, ctx: &TaskContext) -> TaskJacobian { (**self).jacobian(ctx) }
            fn desired(&self, ctx: &TaskContext) -> TaskVector { (**self).desired(ctx) }
            fn desired_rate(&self, ctx: &TaskContext) -> TaskVector { (**self).desired_rate(ctx) }
            fn error(&self, ctx: &TaskContext) -> TaskVector { (**self).error(ctx) }
            fn gain(&self) -> f64 { (**self).gain() }
            fn kind(&self) -> TaskKind { (**self).kind() }
            fn activation(&self, ctx: &TaskContext) -> f64 { (**self).activation(ctx) }
            fn speed_limit(&self) -> f64 { (**self).speed_limit() }
            fn weight(&self) -> f64 { (**self).weight() }
            fn evaluate(&self, ctx: &TaskContext) -> TaskEval { (**self).evaluate(ctx) }
        }
    )*};
}

forward_task!(&T, Box<T>);
