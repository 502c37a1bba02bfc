//! The simulation layer's error type.

use towfleet_dynamics::DynamicsError;
use towfleet_graph::GraphError;

/// Why a scenario cannot be run, or why a run stopped. Every variant names the vehicle, link,
/// obstacle or field concerned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A scalar setting is out of its domain.
    #[error("{field} = {value}: {reason}")]
    InvalidValue {
        /// Field path, e.g. `simulation.dt`.
        field: String,
        /// The offending value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A vehicle's parameters were rejected by the vehicle layer.
    #[error("vehicle '{vehicle}': {source}")]
    Vehicle {
        /// Vehicle name.
        vehicle: String,
        /// The vehicle layer's reason.
        source: DynamicsError,
    },
    /// The formation graph or shape was rejected by the graph layer.
    #[error("{0}")]
    Graph(#[from] GraphError),
    /// Two vehicles share a name.
    #[error("two vehicles are named '{name}'")]
    DuplicateVehicle {
        /// The repeated name.
        name: String,
    },
    /// A link or setting names a vehicle that does not exist.
    #[error("{field} names vehicle '{name}', which does not exist")]
    UnknownVehicle {
        /// Where the name appears.
        field: String,
        /// The unknown name.
        name: String,
    },
    /// A scenario needs at most one leader.
    #[error("{count} vehicles have role 'leader' ({names}); at most one may lead")]
    TooManyLeaders {
        /// How many.
        count: usize,
        /// Their names, comma separated.
        names: String,
    },
    /// A vehicle starts inside an obstacle's safety distance.
    #[error(
        "vehicle '{vehicle}' starts {distance:.3} m from obstacle {obstacle}'s centre, inside its safety distance {safety:.3} m"
    )]
    StartsInsideObstacle {
        /// Vehicle name.
        vehicle: String,
        /// Obstacle index (0-based, scenario order).
        obstacle: usize,
        /// Distance to the centre (m).
        distance: f64,
        /// Safety distance (m).
        safety: f64,
    },
    /// Two vehicles start at the same point (the formation's z = 0 and the separation task's
    /// direction are undefined).
    #[error("vehicles '{first}' and '{second}' start {distance:.3e} m apart (the same point)")]
    SamePosition {
        /// First vehicle.
        first: String,
        /// Second vehicle.
        second: String,
        /// Their distance (m).
        distance: f64,
    },
    /// The number of formation positions does not match the vehicles.
    #[error("formation.positions has {found} entries for {expected} vehicles")]
    FormationSize {
        /// Vehicles.
        expected: usize,
        /// Positions given.
        found: usize,
    },
    /// A vehicle's state became NaN or infinite during the run.
    #[error("vehicle '{vehicle}' has a non-finite state at t = {time} s")]
    NonFiniteState {
        /// Vehicle name.
        vehicle: String,
        /// Simulation time (s).
        time: f64,
    },
    /// A bench workload name is not known.
    #[error("unknown workload '{name}' (known: case3, medium, large)")]
    UnknownWorkload {
        /// The name given.
        name: String,
    },
}
