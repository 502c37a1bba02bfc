//! The simulation layer's error type.

use towfleet_dynamics::DynamicsError;
use towfleet_graph::GraphError;
use towfleet_task::geometry::ShapeError;

/// Why a scenario cannot be run, or why a run stopped. Every variant names the vehicle, link,
/// obstacle or field concerned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A field cannot be used as given (a combination of fields that contradict each other, a
    /// missing companion field, a degenerate path).
    #[error("{field}: {reason}")]
    InvalidField {
        /// Field path, e.g. `obstacles[2].path[1]`.
        field: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// A scalar setting is out of its domain.
    #[error("{field} = {}: {reason}", number(*.value))]
    InvalidValue {
        /// Field path, e.g. `simulation.dt`.
        field: String,
        /// The offending value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A number is outside the documented range of its field (`config::limits`).
    #[error(
        "{field} = {}: out of range, must be within [{}, {}] {unit}",
        number(*.value),
        number(*.min),
        number(*.max)
    )]
    OutOfRange {
        /// Field path, e.g. `avoidance.gain`.
        field: String,
        /// The offending value.
        value: f64,
        /// Smallest value of the range.
        min: f64,
        /// Largest value of the range.
        max: f64,
        /// Unit of the range (empty for a dimensionless number).
        unit: &'static str,
    },
    /// An array of the file is shorter or longer than its field's fixed length.
    #[error("invalid length {found}, expected exactly {expected} {what}")]
    ArrayLength {
        /// Field path, e.g. `vehicles[0].initial` or `formation.links[2]`.
        field: String,
        /// The field's length.
        expected: usize,
        /// The array's length.
        found: usize,
        /// What the items are, e.g. `numbers`.
        what: &'static str,
    },
    /// A file describes more of something than a scenario may have (`config::limits`).
    #[error("{count} {what}: more than the {limit} a scenario may have")]
    TooMany {
        /// Field path, e.g. `vehicles` or `formation.graph`.
        field: String,
        /// What is counted, e.g. `vehicles`.
        what: &'static str,
        /// How many the file gives (or would generate).
        count: usize,
        /// The cap.
        limit: usize,
    },
    /// A target lies inside an obstacle's safety distance (plus the radius of the vehicle
    /// going there): the barrier keeps the vehicle out, so it can never arrive.
    #[error(
        "target ({x}, {y}) is {distance:.3} m from obstacle {obstacle}'s centre, inside its safety distance plus the vehicle's radius, {safety:.3} m: it cannot be reached"
    )]
    TargetInsideObstacle {
        /// The target's field, e.g. `mission.target` or `vehicles[2].target`.
        field: String,
        /// Target x (m).
        x: f64,
        /// Target y (m).
        y: f64,
        /// Obstacle index (0-based, scenario order).
        obstacle: usize,
        /// Distance from the target to the centre (m).
        distance: f64,
        /// Safety distance plus the vehicle's radius (m).
        safety: f64,
    },
    /// A polygon or polyline is degenerate (too few points, a non-finite point, two
    /// consecutive points equal) or, a polygon, not simple: the task layer's [`ShapeError`].
    #[error("{shape}: {source}{}", at.as_ref().map_or(String::new(), |a| format!(" ({a})")))]
    Shape {
        /// The points, e.g. `polygons[2].points[5]` (or `polygons[2].points_file`).
        field: String,
        /// The shape, e.g. `polygon 'breakwater'`.
        shape: String,
        /// What is wrong.
        source: ShapeError,
        /// Where in a `points_file`, e.g. `row 6, line 7 of coast.csv`.
        at: Option<String>,
    },
    /// A shape's `points_file` cannot be read or holds a row that is not a point.
    #[error("{path}{}: {reason}", line.map_or(String::new(), |l| format!(":{l}")))]
    PointsFile {
        /// The field, e.g. `polylines[0].points_file`.
        field: String,
        /// The file, as resolved (relative to the scenario file's folder).
        path: String,
        /// 1-based line of the file, if the error is on one.
        line: Option<usize>,
        /// What is wrong.
        reason: String,
    },
    /// A vehicle starts inside a polygon, or closer to a shape's boundary than its margin plus
    /// the vehicle's radius.
    #[error(
        "vehicle '{vehicle}' starts {} {shape} ({shape_field}): a vehicle must start outside it, at least {safety:.3} m (its margin plus the vehicle's radius) from its boundary",
        place(*distance)
    )]
    StartsInsideShape {
        /// The vehicle's `initial`, e.g. `vehicles[1].initial`.
        field: String,
        /// Vehicle name.
        vehicle: String,
        /// The shape, e.g. `polygon 'breakwater'`.
        shape: String,
        /// The shape's field, e.g. `polygons[0]`.
        shape_field: String,
        /// Signed distance to the boundary (m; negative inside a polygon).
        distance: f64,
        /// The shape's margin plus the vehicle's radius (m).
        safety: f64,
    },
    /// A target lies inside a polygon, or closer to a shape's boundary than its margin plus
    /// the radius of the vehicle going there: the barriers keep the vehicle out.
    #[error(
        "target ({x}, {y}) lies {} {shape} ({shape_field}), inside its margin plus the vehicle's radius ({safety:.3} m): it cannot be reached",
        place(*distance)
    )]
    TargetInsideShape {
        /// The target's field, e.g. `mission.target` or `vehicles[2].target`.
        field: String,
        /// Target x (m).
        x: f64,
        /// Target y (m).
        y: f64,
        /// The shape, e.g. `polyline 'pier'`.
        shape: String,
        /// The shape's field, e.g. `polylines[1]`.
        shape_field: String,
        /// Signed distance to the boundary (m; negative inside a polygon).
        distance: f64,
        /// The shape's margin plus the vehicle's radius (m).
        safety: f64,
    },
    /// A vehicle's parameters were rejected by the vehicle layer.
    #[error("vehicle '{vehicle}': {source}")]
    Vehicle {
        /// Vehicle name.
        vehicle: String,
        /// Field path of the parameter, e.g. `vehicles[0].params.m11`.
        field: String,
        /// The vehicle layer's reason.
        source: DynamicsError,
    },
    /// The formation graph or shape was rejected by the graph layer.
    #[error("{0}")]
    Graph(#[from] GraphError),
    /// The formation's shape was rejected by the graph layer's checks, at `field`.
    #[error("{source}")]
    Formation {
        /// Where, e.g. `formation.positions[1]`.
        field: String,
        /// The graph layer's finding.
        source: GraphError,
    },
    /// Two vehicles share a name.
    #[error("two vehicles are named '{name}'")]
    DuplicateVehicle {
        /// The repeated name.
        name: String,
        /// Where the second one is named, e.g. `vehicles[3].name`.
        field: String,
    },
    /// A link or setting names a vehicle that does not exist.
    #[error("{field} names vehicle '{name}', which does not exist")]
    UnknownVehicle {
        /// Where the name appears.
        field: String,
        /// The unknown name.
        name: String,
    },
    /// A team (a connected part of the formation, or the whole scenario without one) has
    /// more than one leader.
    #[error("{count} vehicles of one team have role 'leader' ({names}); at most one may lead")]
    TooManyLeaders {
        /// How many.
        count: usize,
        /// Their names, comma separated.
        names: String,
        /// The role of the second, e.g. `vehicles[2].role`.
        field: String,
    },
    /// A vehicle starts inside an obstacle's safety distance.
    #[error(
        "vehicle '{vehicle}' starts {distance:.3} m from obstacle {obstacle}'s centre, inside its safety distance {safety:.3} m"
    )]
    StartsInsideObstacle {
        /// The vehicle's `initial`, e.g. `vehicles[1].initial`.
        field: String,
        /// Vehicle name.
        vehicle: String,
        /// Obstacle index (0-based, scenario order).
        obstacle: usize,
        /// Distance to the centre (m).
        distance: f64,
        /// Safety distance (m).
        safety: f64,
    },
    /// An obstacle set between steps ([`crate::Simulation::set_obstacle`]) would hold a
    /// vehicle inside its safety distance (plus the vehicle's radius).
    #[error(
        "obstacle {obstacle} set there would hold vehicle '{vehicle}' {distance:.3} m from its centre, inside its safety distance {safety:.3} m"
    )]
    SetInsideObstacle {
        /// The obstacle's field, e.g. `obstacles[0].centre`.
        field: String,
        /// Vehicle name.
        vehicle: String,
        /// Obstacle index (0-based, scenario order).
        obstacle: usize,
        /// The vehicle's distance to the new centre (m).
        distance: f64,
        /// The new safety distance plus the vehicle's radius (m).
        safety: f64,
    },
    /// Two vehicles start at the same point (the formation's z = 0 and the separation task's
    /// direction are undefined).
    #[error("vehicles '{first}' and '{second}' start {distance:.3e} m apart (the same point)")]
    SamePosition {
        /// The second vehicle's `initial`.
        field: String,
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
    /// The tow's secondary cable cannot reach the towfish's depth from where the depressor
    /// hangs once the cables have settled.
    #[error(
        "tow.depth = {depth} m: after settling the depressor hangs at {depressor_depth:.2} m, \
         {gap:.2} m from the towfish's depth, and the secondary cable is {length} m long: it \
         cannot reach (make the towfish's depth and the depressor's differ by less than the \
         secondary's length)",
        gap = (depth - depressor_depth).abs()
    )]
    TowOutOfReach {
        /// The towfish's depth (m).
        depth: f64,
        /// The depressor's depth after settling (m).
        depressor_depth: f64,
        /// The secondary cable's length (m).
        length: f64,
    },
    /// The vehicle `tow.towfish` names (or the leader it defaults to) is not a marine one.
    #[error(
        "tow.towfish = '{vehicle}' (vehicles[{index}]): the towfish must be a marine vehicle (a \
         cable's pull needs a mass), and '{vehicle}' is kinematic"
    )]
    TowfishNotMarine {
        /// The vehicle's name.
        vehicle: String,
        /// Its index in `vehicles`, from 0.
        index: usize,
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
    #[error("unknown workload '{name}' (known: {known})")]
    UnknownWorkload {
        /// The name given.
        name: String,
        /// The known names, comma separated.
        known: String,
    },
    /// A stack names a task source that is not registered.
    #[error("unknown task `{name}` (known: {known})")]
    UnknownTask {
        /// Where, e.g. `stack[1].tasks[0]`.
        field: String,
        /// The name given.
        name: String,
        /// The registered names, comma separated.
        known: String,
    },
    /// A task source's parameter is missing, of the wrong type or out of range.
    #[error("{message}")]
    TaskParameter {
        /// Where, e.g. `stack[1].tasks[0].range`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A level of the stack has no task.
    #[error("level {level} of the stack has no task")]
    EmptyLevel {
        /// Where, e.g. `stack[2].tasks`.
        field: String,
        /// The level (0-based).
        level: usize,
    },
    /// A vehicle has a target but keeps a place in a formation it does not lead.
    #[error(
        "vehicle '{vehicle}' has its own target but follows a leader in the formation; only a team's leader, or a vehicle without formation links, may have one"
    )]
    FollowerWithTarget {
        /// Vehicle name.
        vehicle: String,
        /// Its `target`, e.g. `vehicles[2].target`.
        field: String,
    },
}

impl SimError {
    /// The field path the error concerns, e.g. `obstacles[1].radius` or `vehicles[0].initial`
    /// (`formation` for the formation graph), if it concerns one.
    pub fn field(&self) -> Option<&str> {
        match self {
            SimError::InvalidValue { field, .. }
            | SimError::InvalidField { field, .. }
            | SimError::OutOfRange { field, .. }
            | SimError::ArrayLength { field, .. }
            | SimError::TooMany { field, .. }
            | SimError::TargetInsideObstacle { field, .. }
            | SimError::Vehicle { field, .. }
            | SimError::DuplicateVehicle { field, .. }
            | SimError::UnknownVehicle { field, .. }
            | SimError::TooManyLeaders { field, .. }
            | SimError::StartsInsideObstacle { field, .. }
            | SimError::SetInsideObstacle { field, .. }
            | SimError::SamePosition { field, .. }
            | SimError::UnknownTask { field, .. }
            | SimError::TaskParameter { field, .. }
            | SimError::EmptyLevel { field, .. }
            | SimError::FollowerWithTarget { field, .. }
            | SimError::Formation { field, .. }
            | SimError::Shape { field, .. }
            | SimError::PointsFile { field, .. }
            | SimError::StartsInsideShape { field, .. }
            | SimError::TargetInsideShape { field, .. } => Some(field),
            SimError::Graph(_) => Some("formation"),
            SimError::FormationSize { .. } => Some("formation.positions"),
            SimError::TowOutOfReach { .. } => Some("tow.depth"),
            SimError::TowfishNotMarine { .. } => Some("tow.towfish"),
            SimError::NonFiniteState { .. } | SimError::UnknownWorkload { .. } => None,
        }
    }

    /// True when the error is about the input (a configuration, a scenario built in code, a
    /// workload name), false when it arose during a run (a non-finite state).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, SimError::NonFiniteState { .. })
    }
}

/// A number as a reader writes it: plain between 10⁻³ and 10⁶, else in e-notation (`1e308`).
fn number(x: f64) -> String {
    if x == 0.0 || (1e-3..=1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Where a point lies relative to a shape's boundary, for the messages: `0.120 m from the
/// boundary of` or `inside, 1.500 m from the boundary of`.
fn place(distance: f64) -> String {
    if distance < 0.0 {
        format!("inside, {:.3} m from the boundary of", -distance)
    } else {
        format!("{distance:.3} m from the boundary of")
    }
}
