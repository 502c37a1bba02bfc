//! # towfleet-task: prioritized tasks and null-space-based (NSB) composition
//!
//! The behavioural layer of the paper's Section 3.2 (eq. 30-48). A task i is described by a
//! value σᵢ(η), its Jacobian Jᵢ(η) = ∂σᵢ/∂η, a desired value σᵢ,d with rate σ̇ᵢ,d and a gain Λᵢ.
//! Its velocity is (eq. 33)
//!
//! ```text
//! vᵢ = Jᵢ† (σ̇ᵢ,d + Λᵢ (σᵢ,d − σᵢ))
//! ```
//!
//! and tasks are stacked by priority through null-space projectors N = I − J†J (eq. 34):
//! a lower task only acts in the directions that leave the higher ones untouched. For the
//! paper's two tasks, v_d = v₁ + N₁v₂ (eq. 48).
//!
//! What this crate adds to the paper (see `ARCHITECTURE.md` and `docs/` in the repository):
//! - [`pinv`]: SVD-based Moore–Penrose and damped least-squares pseudoinverses that never divide
//!   by zero and report rank and smallest singular value (the paper's J† = Jᵀ(JJᵀ)⁻¹, eq. 32, is
//!   undefined where J loses rank);
//! - [`Stack`] and [`compose`](mod@compose): tasks in priority levels (tasks of equal rank
//!   share a level), the exact (augmented-Jacobian) composition as default, the paper's nested
//!   form (eq. 35-36), and weighted-sum and layered arbitration for comparison (Fig. 11);
//! - [`planar`]: the exact 2-variable problem of a level of set-based tasks (every barrier of
//!   the level kept at once; least violation when they conflict);
//! - set-based obstacle and separation tasks read as first-order barriers (σ̇ ≥ −Λ(σ − d)) with
//!   a gating that keeps the composed velocity continuous (no chattering), and a
//!   deterministic tie-break for a goal straight behind an obstacle centre;
//! - [`Task`]: the extension point for downstream planners;
//! - [`dynamic`]: the same composition on faer matrices for stacks sized at run time;
//! - [`geometry`]: distance and gradient to polygons and polylines (obstacles that are not
//!   discs).
//!
//! Per-vehicle evaluation and composition use nalgebra static types only and never allocate.
//!
//! # Example
//! ```
//! use nalgebra::Vector2;
//! use towfleet_task::{compose, BarrierParams, ComposeOptions, ObstacleTask, TargetTask, Task, TaskContext};
//!
//! let ctx = TaskContext::at(Vector2::new(4.1, 0.2)); // 0.447 m from the centre
//! let obstacle = ObstacleTask { centre: Vector2::new(4.5, 0.0), params: BarrierParams::default() };
//! let target = TargetTask::new(Vector2::new(15.0, 0.0));
//! let stack = [obstacle.evaluate(&ctx), target.evaluate(&ctx)];
//! let out = compose(&stack, &ComposeOptions::default());
//! // Inside the 0.5 m safety distance the velocity never points further in.
//! let n = (ctx.position - obstacle.centre).normalize();
//! assert!(out.velocity.dot(&n) >= 0.0);
//! ```
#![deny(missing_docs)]

pub mod compose;
pub mod dynamic;
mod error;
pub mod geometry;
pub mod pinv;
pub mod planar;
pub mod stack;
mod task;
pub mod tasks;

/// The linear-algebra crates of the public API (re-exported so versions always match).
pub use faer;
pub use nalgebra;

pub use compose::{
    ComposeOptions, ComposePath, Composer, Composition, Method, PassingSide, SlackCheck,
    SlackOutcome, compose, task_velocity,
};
pub use error::TaskError;
pub use pinv::{
    Damping, Pinv, PinvOptions, null_space_projector, null_space_projector_dyn, pseudo_inverse,
    pseudo_inverse_dyn,
};
pub use stack::Stack;
pub use task::{Task, TaskContext, TaskEval, TaskJacobian, TaskKind, TaskVector};
pub use tasks::{
    BarrierParams, FormationTask, MovingObstacleTask, ObstacleTask, SeparationTask, TargetTask,
    TetherTask, barrier_eval,
};
