//! # towfleet-sim: scenarios, configuration and the simulation loop
//!
//! Wires the layers together: the graph layer's formation feedback (eq. 25-27) becomes each
//! follower's formation task, the task layer composes it with obstacle and separation tasks
//! (eq. 48 and its exact generalisation), and the vehicle layer turns the desired velocity into
//! bounded forces and integrates the dynamics (eq. 1-2).
//!
//! - [`Scenario`]: the validated experiment (built in code or from TOML by [`config`]);
//! - [`Simulation`] / [`run`]: the loop; [`RunOutput`]: trajectory, scene and [`Summary`].
#![deny(missing_docs)]

pub mod bench;
pub mod config;
mod engine;
mod error;
pub mod grid;
mod metrics;
mod plan;
pub mod record;
pub mod scenario;

pub use config::ConfigError;
pub use engine::{EXACT_METRIC_PAIRS, PARALLEL_MIN_VEHICLES, Phase, Simulation, run};
pub use error::SimError;
pub use record::{
    ObstacleInfo, Recording, Role, RunOutput, Sample, SceneInfo, Summary, VehicleInfo,
};
pub use scenario::{
    Anchoring, Avoidance, FormationKind, FormationSpec, Mission, Numerics, Obstacle, Scenario,
    VehicleSpec,
};
