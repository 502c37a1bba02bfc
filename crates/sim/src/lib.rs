//! # towfleet-sim: scenarios, configuration and the simulation loop
//!
//! Wires the layers together: the graph layer's formation feedback (eq. 25-27) becomes each
//! follower's formation task, the task layer composes it with obstacle and separation tasks
//! in priority levels (eq. 48 and its exact generalisation), and the vehicle layer turns the
//! desired velocity into bounded forces and integrates the dynamics (eq. 1-2).
//!
//! - [`Scenario`]: the validated experiment (built in code or from TOML by [`config`]), with
//!   its task stack [`StackSpec`]: levels of [`TaskSource`]s (the built-ins of [`sources`], or
//!   a planner's own, named in TOML through a [`registry::Registry`]);
//! - [`Simulation`] / [`run`]: the loop, in named stages; [`mission`]: who goes where and the
//!   phases; [`RunOutput`]: trajectory, scene and [`Summary`].
//!
//! # Example: a scenario built in code
//! ```
//! use towfleet_sim::{Role, Scenario, VehicleSpec, run};
//! use towfleet_dynamics::{KinematicParams, VehicleModel, VehicleState};
//! use towfleet_dynamics::nalgebra::Vector2;
//!
//! let model = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 });
//! let mut a = VehicleSpec::new("a", Role::Leader, model, VehicleState::at_rest(0.0, 0.0, 0.0));
//! a.target = Some(Vector2::new(3.0, 0.0));
//! let mut sc = Scenario::new("one", vec![a]);
//! sc.numerics.duration = 10.0;
//! let out = run(&sc, &mut |_, _, _| {}).unwrap();
//! assert!(out.summary.reached_target);
//! ```
#![deny(missing_docs)]

pub mod bench;
pub mod config;
mod engine;
mod error;
pub mod grid;
mod metrics;
pub mod mission;
pub mod mix;
pub mod record;
pub mod registry;
pub mod scenario;
pub mod scenarios;
pub mod shape_index;
pub mod source;
pub mod sources;
pub mod stack;
pub mod sweep;
pub mod tow;

pub use config::ConfigError;
pub use engine::{
    KINEMATIC_STEP_WORK, MARINE_STEP_WORK, MAX_EXACT_THREADS, PARALLEL_HYSTERESIS,
    PARALLEL_MIN_VEHICLES, PARALLEL_MIN_WORK, Simulation, TASK_WORK, ThreadCap, ThreadPlan,
    VEHICLES_PER_THREAD, run, run_interruptible,
};
pub use error::SimError;
pub use metrics::{CONTACT_TOLERANCE_M, CompositionStats, EXACT_METRIC_PAIRS, STALL_DISPLACEMENT};
pub use mission::{Goal, MissionState, Phase};
pub use mix::{Mix, SourceMix};
pub use record::{
    ObstacleContact, ObstacleInfo, Recording, Role, RunOutput, Sample, SceneInfo, ShapeCrossing,
    ShapeInfo, StallReport, Summary, TeamSummary, VehicleInfo, VehicleSummary,
};
pub use registry::Registry;
pub use scenario::{
    Anchoring, Avoidance, FormationSpec, Mission, Numerics, Obstacle, ObstacleMotion, ObstaclePath,
    PathError, Scenario, Shape, ShapeObstacle, TargetKind, VehicleSpec,
};
pub use shape_index::{ShapeClearance, ShapeIndex};
pub use source::{SourceBox, TaskOut, TaskSource, WorldView};
pub use stack::{LevelSpec, StackSpec};

/// The linear-algebra crate of the public API (re-exported so versions always match).
pub use nalgebra;
