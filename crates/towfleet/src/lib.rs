//! # towfleet: formation control of a towfish and AUVs with null-space-based obstacle avoidance
//!
//! The facade of the workspace: it re-exports the layers ([`dynamics`], [`graph`], [`task`],
//! [`sim`]) and holds what the `towfleet` command writes at the edge of a run:
//!
//! - [`output`]: `trajectory.csv` and `summary.json`, every file written atomically;
//! - [`plot`]: the paper's figures (paths, inter-vehicle distances, yaw) as SVG and PNG, drawn
//!   with an embedded font;
//! - [`progress`]: a progress bar on stderr for long runs.
#![deny(missing_docs)]

/// The linear-algebra crate of every public type (re-exported so versions always match).
pub use nalgebra;
pub use towfleet_dynamics as dynamics;
pub use towfleet_graph as graph;
pub use towfleet_sim as sim;
pub use towfleet_task as task;

pub mod output;
pub mod plot;
pub mod progress;

pub use output::{OutputError, write_run};
pub use plot::plot_run;
pub use progress::Progress;
