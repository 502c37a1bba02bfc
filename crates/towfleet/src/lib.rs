//! # towfleet: formation control of a towfish and AUVs with null-space-based obstacle avoidance
//!
//! The facade of the workspace: it re-exports the library layers and nothing else.
//!
//! - [`dynamics`]: the 3-DOF vehicle model (eq. 1-2), kinematic agents, guidance, integrators;
//! - [`graph`]: incidence algebra and the formation feedback (eq. 4-29);
//! - [`task`]: the prioritized [`task::Task`] trait, priority levels and the null-space-based
//!   composition (eq. 30-48);
//! - [`sim`]: scenarios, TOML configuration, task sources and the simulation loop.
//!
//! The `towfleet` command (feature `cli`, on by default) lives in the `towfleet-cli` crate; a
//! planner depending on `towfleet = { version = "0.1", default-features = false }` compiles the
//! layers only.
//!
//! # Example
//! ```
//! use towfleet::sim::{config, run, scenarios};
//! let scenario = config::load_str(scenarios::PAPER_CASE3, scenarios::PAPER_CASE3_ORIGIN).unwrap();
//! let out = run(&scenario, &mut |_, _, _| {}).unwrap();
//! assert!(out.summary.reached_target);
//! ```
#![deny(missing_docs)]

/// The linear-algebra crate of every public type (re-exported so versions always match).
pub use nalgebra;
pub use towfleet_dynamics as dynamics;
pub use towfleet_graph as graph;
pub use towfleet_sim as sim;
pub use towfleet_task as task;
