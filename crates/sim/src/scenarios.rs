//! The scenarios embedded in the library: the paper's Case 3, kinematic (the command line's
//! default run) and with the 3-DOF dynamics (the `case3` bench workload). The files live in
//! this crate (`scenarios/paper/`); `configs/paper/` in the repository links to them.

/// `configs/paper/case3.toml`: the paper's Case 3 with kinematic vehicles.
pub const PAPER_CASE3: &str = include_str!("../scenarios/paper/case3.toml");

/// How errors name [`PAPER_CASE3`].
pub const PAPER_CASE3_ORIGIN: &str = "<embedded configs/paper/case3.toml>";

/// `configs/paper/case3-dynamics.toml`: the paper's Case 3 with the 3-DOF marine model.
pub const PAPER_CASE3_DYNAMICS: &str = include_str!("../scenarios/paper/case3-dynamics.toml");

/// How errors name [`PAPER_CASE3_DYNAMICS`].
pub const PAPER_CASE3_DYNAMICS_ORIGIN: &str = "<embedded configs/paper/case3-dynamics.toml>";
