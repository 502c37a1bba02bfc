//! The validated description of an experiment: vehicles, formation, obstacles, mission, phases,
//! the task stack and numerics. Built from TOML by [`crate::config`] or directly by a planner
//! in code. Defaults live here (`Default` impls); the configuration's defaults are these.

use nalgebra::Vector2;
use towfleet_dynamics::{Current, DynamicsError, Integrator, VehicleModel, VehicleState};
use towfleet_graph::Graph;
pub use towfleet_graph::TargetKind;
use towfleet_task::geometry::{Polygon, Polyline, ShapeError};
use towfleet_task::{BarrierParams, ComposeOptions};

use crate::SimError;
use crate::record::Role;
use crate::shape_index::ShapeIndex;
use crate::stack::StackSpec;

/// One vehicle of a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleSpec {
    /// Unique name (used in outputs and errors).
    pub name: String,
    /// Leader or follower.
    pub role: Role,
    /// Dynamics (marine 3-DOF with guidance, or kinematic).
    pub model: VehicleModel,
    /// Initial state: η = (x m, y m, ψ rad), ν = (u m/s, v m/s, r rad/s).
    pub initial: VehicleState,
    /// Body radius (m, default 0: a point): separations and obstacle clearances are measured
    /// from the body, not the centre.
    pub radius: f64,
    /// The vehicle's own target (m; default none): a leader goes there instead of
    /// `mission.target`, a vehicle without formation links leads itself there.
    pub target: Option<Vector2<f64>>,
    /// Its own mission speed toward the target (m/s; default `mission.speed`).
    pub speed: Option<f64>,
}

impl VehicleSpec {
    /// A vehicle of role `role` with the default radius (0), no own target or speed.
    pub fn new(name: &str, role: Role, model: VehicleModel, initial: VehicleState) -> Self {
        Self {
            name: name.to_string(),
            role,
            model,
            initial,
            radius: 0.0,
            target: None,
            speed: None,
        }
    }
}

/// Whether the forming phase pins the formation to X^f in the earth frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Anchoring {
    /// The leader moves to its X^f position while the followers form on it (the reading that
    /// reproduces "formed when the leader towfish reaches 4 m", Fig. 13c; default).
    #[default]
    Anchored,
    /// Pure Arcak feedback: every vehicle, leader included, follows uᵢ; only the shape is
    /// controlled, and the centroid is preserved while no speed cap or barrier cuts a
    /// vehicle's feedback. Once formed, a leader with a target goes for it and the followers
    /// take its velocity as feed-forward, as in [`Anchoring::Anchored`].
    ShapeOnly,
}

impl Anchoring {
    /// Both readings, in documentation order.
    pub const ALL: [Anchoring; 2] = [Anchoring::Anchored, Anchoring::ShapeOnly];

    /// The configuration names, in the order of [`Anchoring::ALL`].
    pub const NAMES: &'static [&'static str] = &["anchored", "shape"];

    /// The configuration name: `"anchored"` or `"shape"`.
    pub fn name(self) -> &'static str {
        match self {
            Anchoring::Anchored => Self::NAMES[0],
            Anchoring::ShapeOnly => Self::NAMES[1],
        }
    }

    /// Parses a configuration name (see [`Anchoring::name`]).
    pub fn from_name(name: &str) -> Option<Anchoring> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// Largest formation (vehicles, default 200) whose Laplacian's largest eigenvalue the
/// time-step warning computes exactly (O(N³), a few milliseconds at 200); above it, a bound.
pub const FORMATION_EIGEN_NODES: usize = 200;

/// Most vehicle pairs (default 2·10⁶, about 2,000 vehicles) the formed-spacing warning checks
/// one by one; a larger displacement formation has its linked pairs checked.
pub const SLOT_PAIRS_CHECKED: usize = 2_000_000;

/// Default formation gain K (1.0; 1/s displacement, 1/(m²·s) distance).
pub const DEFAULT_FORMATION_GAIN: f64 = 1.0;

/// Default physical radius margin of an obstacle given without a safety distance (0.1, m):
/// d = radius + margin.
pub const DEFAULT_OBSTACLE_MARGIN: f64 = 0.1;

/// The formation: graph, shape and feedback gain.
#[derive(Clone, Debug, PartialEq)]
pub struct FormationSpec {
    /// Formation graph over the vehicles (node i = vehicle i).
    pub graph: Graph,
    /// X^f: desired position of each vehicle (m), scenario order.
    pub positions: Vec<Vector2<f64>>,
    /// Displacement- or distance-based (the graph layer's [`TargetKind`]).
    pub kind: TargetKind,
    /// Anchored or shape-only.
    pub anchoring: Anchoring,
    /// Feedback gain K (1/s for displacement; 1/(m²·s) for distance-based).
    pub gain: f64,
}

/// An obstacle: a disc with a safety distance measured from its centre, fixed or moving.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Centre (m) at t = 0.
    pub centre: Vector2<f64>,
    /// Physical radius (m), for plots and the clearance report.
    pub radius: f64,
    /// Safety distance from the centre (m): the obstacle task keeps |η − P₀| ≥ this (≥ radius).
    pub safety_distance: f64,
    /// How the centre moves (default fixed).
    pub motion: ObstacleMotion,
}

impl Obstacle {
    /// A fixed disc: centre (m), radius (m), safety distance from the centre (m).
    pub fn fixed(centre: Vector2<f64>, radius: f64, safety_distance: f64) -> Self {
        Self {
            centre,
            radius,
            safety_distance,
            motion: ObstacleMotion::Fixed,
        }
    }

    /// Whether the obstacle moves.
    pub fn is_moving(&self) -> bool {
        !matches!(self.motion, ObstacleMotion::Fixed)
    }

    /// The centre (m) and its velocity (m/s) at time `t` (s).
    pub fn state_at(&self, t: f64) -> (Vector2<f64>, Vector2<f64>) {
        self.motion.state_at(self.centre, t)
    }

    /// The centre (m) at time `t` (s) and the velocity (m/s) the planner takes for the step to
    /// `t + dt`: [`ObstacleMotion::step_velocity`].
    pub fn step_state(&self, t: f64, dt: f64) -> (Vector2<f64>, Vector2<f64>) {
        let (c, v) = self.state_at(t);
        (c, self.motion.step_velocity(self.centre, t, dt, v))
    }
}

/// How an obstacle's centre moves.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum ObstacleMotion {
    /// It does not.
    #[default]
    Fixed,
    /// At a constant velocity (m/s): P(t) = P(0) + t·v.
    Velocity(Vector2<f64>),
    /// Along a piecewise-linear path at a constant speed.
    Path(ObstaclePath),
}

impl ObstacleMotion {
    /// The centre (m) and its velocity (m/s) at time `t` (s) of an obstacle whose centre is
    /// `start` (m) at t = 0 (a path starts at its own first point).
    pub fn state_at(&self, start: Vector2<f64>, t: f64) -> (Vector2<f64>, Vector2<f64>) {
        match self {
            ObstacleMotion::Fixed => (start, Vector2::zeros()),
            ObstacleMotion::Velocity(v) => (start + t * v, *v),
            ObstacleMotion::Path(p) => p.state_at(t),
        }
    }

    /// The velocity (m/s) over the step from `t` to `t + dt` (s), given `v`, the velocity at
    /// `t`: `v` itself, unless a path turns a corner (or ends) within the step, where it is
    /// the mean velocity over the step, (P(t + dt) − P(t))/dt. The barriers take the obstacle
    /// to move at it for the step, so they hold at the step's end as for an obstacle moving
    /// straight (with the velocity at `t`, a corner mid-step carried an obstacle 0.07 m into a
    /// stopped vehicle's safety distance at dt = 0.5 s, `tests/moving.rs`).
    pub fn step_velocity(
        &self,
        start: Vector2<f64>,
        t: f64,
        dt: f64,
        v: Vector2<f64>,
    ) -> Vector2<f64> {
        match self {
            ObstacleMotion::Path(p) if dt > 0.0 && dt.is_finite() && p.turns_within(t, dt) => {
                (p.state_at(t + dt).0 - self.state_at(start, t).0) / dt
            }
            _ => v,
        }
    }

    /// The fastest the centre moves (m/s).
    pub fn max_speed(&self) -> f64 {
        match self {
            ObstacleMotion::Fixed => 0.0,
            ObstacleMotion::Velocity(v) => v.norm(),
            ObstacleMotion::Path(p) => p.speed,
        }
    }
}

/// A piecewise-linear path travelled at a constant speed: from its first point through the
/// others in order, then either stopping at the last one or (looping) back to the first and
/// round again.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstaclePath {
    /// The points (m), the first one the obstacle's centre at t = 0.
    points: Vec<Vector2<f64>>,
    /// Arc length at each point (m), and, looping, the closed length as a last entry.
    arc: Vec<f64>,
    /// Speed along the path (m/s, > 0).
    speed: f64,
    looping: bool,
}

/// Why a path cannot be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PathError {
    /// Fewer than two points.
    TooFewPoints,
    /// Point `k` is not finite.
    NonFinite(usize),
    /// Points `k` and `k + 1` (cyclically, looping) coincide.
    ZeroLength(usize),
    /// The speed is not a finite number > 0.
    Speed,
}

impl ObstaclePath {
    /// A path through `points` (m; the first is the start) at `speed` (m/s), looping or not.
    pub fn new(points: Vec<Vector2<f64>>, speed: f64, looping: bool) -> Result<Self, PathError> {
        if points.len() < 2 {
            return Err(PathError::TooFewPoints);
        }
        if let Some(k) = points
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(PathError::NonFinite(k));
        }
        if !(speed.is_finite() && speed > 0.0) {
            return Err(PathError::Speed);
        }
        let n = points.len();
        let segments = if looping { n } else { n - 1 };
        let mut arc = Vec::with_capacity(segments + 1);
        arc.push(0.0);
        for k in 0..segments {
            let len = (points[(k + 1) % n] - points[k]).norm();
            if len <= 0.0 || len.is_nan() {
                return Err(PathError::ZeroLength(k));
            }
            arc.push(arc[k] + len);
        }
        Ok(Self {
            points,
            arc,
            speed,
            looping,
        })
    }

    /// The points (m).
    pub fn points(&self) -> &[Vector2<f64>] {
        &self.points
    }

    /// The same path moved by `d` (m): every point shifted, lengths and speed unchanged.
    pub(crate) fn translate(&mut self, d: Vector2<f64>) {
        for p in &mut self.points {
            *p += d;
        }
    }

    /// Speed along the path (m/s).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Whether it loops back to its first point.
    pub fn looping(&self) -> bool {
        self.looping
    }

    /// The segment the obstacle is on at time `t` (s), and its arc length there (m); `None`
    /// once a path that does not loop has ended.
    fn segment_at(&self, t: f64) -> Option<(usize, f64)> {
        let total = self.arc[self.arc.len() - 1];
        let mut s = if t > 0.0 { self.speed * t } else { 0.0 };
        if self.looping {
            s = s.rem_euclid(total);
        } else if s >= total || s.is_nan() {
            return None;
        }
        // The segment k with arc[k] ≤ s < arc[k + 1].
        let k = self.arc.partition_point(|&a| a <= s).saturating_sub(1);
        Some((k.min(self.arc.len() - 2), s))
    }

    /// Whether the obstacle changes segment (turns a corner, or stops at the end) between `t`
    /// and `t + dt` (s).
    pub fn turns_within(&self, t: f64, dt: f64) -> bool {
        let a = self.segment_at(t).map(|(k, _)| k);
        let b = self.segment_at(t + dt).map(|(k, _)| k);
        // A looping path that goes all the way round within the step also counts.
        a != b || (self.looping && self.speed * dt >= self.arc[self.arc.len() - 1])
    }

    /// Position (m) and velocity (m/s) at time `t` (s; before 0, the start at rest). O(log n).
    pub fn state_at(&self, t: f64) -> (Vector2<f64>, Vector2<f64>) {
        let Some((k, s)) = self.segment_at(t) else {
            return (self.points[self.points.len() - 1], Vector2::zeros());
        };
        let (a, b) = (self.points[k], self.points[(k + 1) % self.points.len()]);
        let len = self.arc[k + 1] - self.arc[k];
        let dir = (b - a) / len;
        (a + (s - self.arc[k]) * dir, self.speed * dir)
    }
}

/// The geometry of a [`ShapeObstacle`] (the task layer's [`towfleet_task::geometry`] types,
/// already checked for too few points, non-finite points and zero-length edges).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A closed polygon, convex or not (a breakwater, an island): vehicles keep out of it and
    /// its margin. It must be simple (no two edges cross or touch), checked by
    /// [`Scenario::validate`].
    Polygon(Polygon),
    /// An open polyline (a pier, a coastline, the bank of a channel): vehicles keep its margin
    /// on both sides and round its ends. It may cross itself.
    Polyline(Polyline),
}

impl Shape {
    /// `"polygon"` or `"polyline"`.
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Polygon(_) => "polygon",
            Shape::Polyline(_) => "polyline",
        }
    }

    /// The points (m): a polygon's vertices (the last joined to the first), a polyline's points
    /// in order.
    pub fn points(&self) -> &[Vector2<f64>] {
        match self {
            Shape::Polygon(p) => p.points(),
            Shape::Polyline(p) => p.points(),
        }
    }

    /// Number of edges (a polygon's vertices; a polyline's points − 1).
    pub fn edge_count(&self) -> usize {
        match self {
            Shape::Polygon(p) => p.edge_count(),
            Shape::Polyline(p) => p.edge_count(),
        }
    }
}

/// An obstacle that is not a disc: a polygon or a polyline, with the margin a vehicle's body
/// keeps from its boundary. The obstacle barriers (built-in source `obstacles`) keep the
/// distance from a vehicle's centre to the boundary (its nearest edge or vertex) at least
/// `margin` + the vehicle's radius + its reaction margin.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeObstacle {
    /// A name for reports and errors (default none).
    pub name: Option<String>,
    /// The polygon or polyline.
    pub shape: Shape,
    /// Distance the vehicle's body keeps from the boundary (m, default
    /// [`DEFAULT_OBSTACLE_MARGIN`] = 0.1, as a disc's `margin`).
    pub margin: f64,
}

impl ShapeObstacle {
    /// A polygon obstacle through `points` (m) with the default margin (0.1 m), unnamed.
    pub fn polygon(points: Vec<Vector2<f64>>) -> Result<Self, ShapeError> {
        Ok(Self {
            name: None,
            shape: Shape::Polygon(Polygon::new(points)?),
            margin: DEFAULT_OBSTACLE_MARGIN,
        })
    }

    /// A polyline obstacle through `points` (m) with the default margin (0.1 m), unnamed.
    pub fn polyline(points: Vec<Vector2<f64>>) -> Result<Self, ShapeError> {
        Ok(Self {
            name: None,
            shape: Shape::Polyline(Polyline::new(points)?),
            margin: DEFAULT_OBSTACLE_MARGIN,
        })
    }
}

/// The leader's mission and the phases of Fig. 6.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mission {
    /// Target of the leader (m); `None` for a formation-only run (the paper's Case 1).
    pub target: Option<Vector2<f64>>,
    /// Mission speed |v(t)| once formed (m/s, default 1.0).
    pub speed: f64,
    /// Gain Λ₂ of the go-to-target task (1/s, default 1.0).
    pub target_gain: f64,
    /// Distance at which the target counts as reached (m, default 0.1).
    pub target_tolerance: f64,
    /// Stop the run once the target is reached and the formation has formed again (default true).
    pub stop_at_target: bool,
    /// Form the formation first with v(t) = 0, then move (Fig. 6; default true).
    pub form_first: bool,
    /// The formation counts as formed when its error falls below this (m, default 0.05). It
    /// counts as broken again above twice this value (hysteresis, for the re-formed report).
    pub formed_threshold: f64,
    /// Speed headroom the followers keep over their leader (dimensionless, default 0.25): a
    /// leader of followers travels at most at the slowest follower's speed bound divided by
    /// 1 + this, so followers held back by an obstacle can catch up and the formation forms
    /// again on the way (the paper's Fig. 13f) instead of only at the target. 0 lets the leader
    /// travel at its followers' top speed, as the paper's `v(t)` of 1 m/s literally reads.
    pub follower_headroom: f64,
}

impl Mission {
    /// The default [`Mission::follower_headroom`].
    pub const FOLLOWER_HEADROOM: f64 = 0.25;
}

impl Default for Mission {
    fn default() -> Self {
        Self {
            target: None,
            speed: 1.0,
            target_gain: 1.0,
            target_tolerance: 0.1,
            stop_at_target: true,
            form_first: true,
            formed_threshold: 0.05,
            follower_headroom: Self::FOLLOWER_HEADROOM,
        }
    }
}

/// Obstacle and vehicle–vehicle avoidance settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Avoidance {
    /// Influence band δ outside each safety distance (m, default 1.0; the simulation raises it
    /// to at least 1.1·v_max/Λ₁) and gain Λ₁ (1/s, default 1.0); the safety distance itself
    /// comes from each obstacle.
    pub barrier: BarrierParams,
    /// Minimum vehicle–vehicle distance (m, default 0: no separation task).
    pub separation: f64,
    /// Reciprocal separation (default false): each vehicle of a pair takes half of the
    /// avoidance relative to the pair's mean velocity (ORCA's reciprocity), so that vehicles
    /// moving together are not held back, but a vehicle squeezed between others may find no
    /// velocity that keeps every pair, and then bodies can overlap. Not reciprocal, each
    /// treats the other as standing still: standing still always keeps every pair, so the
    /// separation holds by construction (see [`crate::sources::SeparationSource`]).
    pub reciprocal: bool,
    /// Blocked turn of a vehicle with another vehicle within reach (rad, default π/2; 0 turns
    /// it off): see [`ComposeOptions::blocked_turn`]. Around fixed obstacles only the
    /// tie-break acts.
    pub crowd_turn: f64,
    /// Reaction margins (default true): a marine vehicle's barriers keep its reaction
    /// envelope at its current speed (how far it may overshoot after the command turns away,
    /// [`towfleet_dynamics::ReactionEnvelope`]) on top of every safety distance, so that its
    /// lag does not carry it inside. False: the barriers assume the vehicle follows its
    /// command at once, as a kinematic one does.
    pub reaction_margin: bool,
    /// Composition method, tolerances and tie-break.
    pub compose: ComposeOptions,
}

impl Default for Avoidance {
    fn default() -> Self {
        Self {
            barrier: BarrierParams::default(),
            separation: 0.0,
            reciprocal: false,
            crowd_turn: std::f64::consts::FRAC_PI_2,
            reaction_margin: true,
            compose: ComposeOptions::default(),
        }
    }
}

/// Numerics and stop conditions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Numerics {
    /// Time step (s, default 0.01).
    pub dt: f64,
    /// Simulated duration (s, default 60).
    pub duration: f64,
    /// Fixed-step integrator (default RK4).
    pub integrator: Integrator,
    /// Record every k-th step (default 1; the initial and final states are always recorded).
    pub record_every: usize,
    /// A vehicle that, within `stall_time`, neither reduces its goal error by `stall_progress`
    /// nor moves more than 0.5 m, while away from its goal, is reported stalled (s, default
    /// 10). The goal error is the distance to the target (leader) or the largest error of the
    /// vehicle's formation links (follower).
    pub stall_time: f64,
    /// See `stall_time` (m, default 0.05).
    pub stall_progress: f64,
    /// Stepping threads (default 0: the machine's parallelism), capped at the machine's
    /// parallelism and at one thread per [`crate::VEHICLES_PER_THREAD`] (512) vehicles, rounded up
    /// ([`crate::ThreadPlan`]; `towfleet run` warns when it cuts the count). Results are
    /// bit-identical whatever the count.
    pub threads: usize,
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            dt: 0.01,
            duration: 60.0,
            integrator: Integrator::Rk4,
            record_every: 1,
            stall_time: 10.0,
            stall_progress: 0.05,
            threads: 0,
        }
    }
}

/// A complete, validated experiment.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name (used for the default output folder `runs/<name>/`).
    pub name: String,
    /// Vehicles (index = graph node).
    pub vehicles: Vec<VehicleSpec>,
    /// Formation; `None` for vehicles without a formation (each follower then holds still).
    pub formation: Option<FormationSpec>,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Polygon and polyline obstacles (default none): in the file, `[[polygons]]` then
    /// `[[polylines]]` (see [`Scenario::shape_field`]).
    pub shapes: Vec<ShapeObstacle>,
    /// Mission and phases.
    pub mission: Mission,
    /// Avoidance settings.
    pub avoidance: Avoidance,
    /// Numerics.
    pub numerics: Numerics,
    /// Ocean current (default none).
    pub current: Current,
    /// The task stack, levels of task sources (default: [`StackSpec::default`],
    /// `(obstacles + separation) / (target + formation)`).
    pub stack: StackSpec,
    /// The two-part tow of the towfish (default none): see [`crate::tow`].
    pub tow: Option<crate::tow::TowSpec>,
}

/// Most steps a run may take (default 10⁹): duration / dt above this is rejected.
pub const MAX_STEPS: u64 = 1_000_000_000;

/// Most vehicle states a run may record (default 5·10⁷, 48 bytes each).
pub const MAX_RECORDED_SAMPLES: u64 = 50_000_000;

/// Two vehicles closer than this at the start count as the same point (m, default 1e-6).
pub const SAME_POINT_DISTANCE: f64 = 1e-6;

/// A field's name for an error: a `&str`, or a closure that formats it, called only when the
/// value is refused (a scene of 10,000 vehicles formatted 70,000 names it never showed:
/// 67 M of its 95 M instructions of validation under callgrind).
trait FieldName {
    fn name(self) -> String;
}

impl FieldName for &str {
    fn name(self) -> String {
        self.to_string()
    }
}

impl<F: FnOnce() -> String> FieldName for F {
    fn name(self) -> String {
        self()
    }
}

fn positive(field: impl FieldName, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidValue {
            field: field.name(),
            value,
            reason: "must be a finite number > 0",
        })
    }
}

fn non_negative(field: impl FieldName, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidValue {
            field: field.name(),
            value,
            reason: "must be a finite number ≥ 0",
        })
    }
}

fn finite(field: impl FieldName, value: f64) -> Result<(), SimError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(SimError::InvalidValue {
            field: field.name(),
            value,
            reason: "must be finite",
        })
    }
}

impl Scenario {
    /// A scenario of `vehicles` with every other part at its default: no formation, no
    /// obstacles, still water, the default mission, avoidance, numerics and stack.
    pub fn new(name: &str, vehicles: Vec<VehicleSpec>) -> Self {
        Self {
            name: name.to_string(),
            vehicles,
            formation: None,
            obstacles: Vec::new(),
            shapes: Vec::new(),
            mission: Mission::default(),
            avoidance: Avoidance::default(),
            numerics: Numerics::default(),
            current: Current::None,
            stack: StackSpec::default(),
            tow: None,
        }
    }

    /// The field path of shape `k` of [`Scenario::shapes`]: `polygons[j]` for the j-th polygon,
    /// `polylines[j]` for the j-th polyline (0-based, the order of the file).
    pub fn shape_field(&self, k: usize) -> String {
        let kind = |s: &ShapeObstacle| matches!(s.shape, Shape::Polygon(_));
        let polygon = self.shapes.get(k).is_some_and(kind);
        let j = self.shapes[..k.min(self.shapes.len())]
            .iter()
            .filter(|s| kind(s) == polygon)
            .count();
        format!("{}[{j}]", if polygon { "polygons" } else { "polylines" })
    }

    /// Index of the first leader, if any.
    pub fn leader(&self) -> Option<usize> {
        self.vehicles.iter().position(|v| v.role == Role::Leader)
    }

    /// Checks everything that can be checked before running (values in their domains, no
    /// start and no target inside an obstacle's safety distance, teams, the formation). Every
    /// error carries the field path it concerns ([`SimError::field`]): the vehicle, link,
    /// obstacle or setting. The upper ends of the file's ranges and the caps on its size are
    /// the loader's (`config::limits`).
    pub fn validate(&self) -> Result<(), SimError> {
        let n = &self.numerics;
        positive("simulation.dt", n.dt)?;
        positive("simulation.duration", n.duration)?;
        positive("simulation.stall_time", n.stall_time)?;
        non_negative("simulation.stall_progress", n.stall_progress)?;
        let steps = n.duration / n.dt;
        if steps > MAX_STEPS as f64 {
            return Err(SimError::InvalidValue {
                field: "simulation.dt".into(),
                value: n.dt,
                reason: "too small for simulation.duration: duration / dt exceeds the 10⁹ steps a run may take",
            });
        }
        if n.record_every == 0 {
            return Err(SimError::InvalidValue {
                field: "simulation.record_every".into(),
                value: 0.0,
                reason: "must be ≥ 1",
            });
        }
        let records = (steps / n.record_every as f64 + 2.0) * self.vehicles.len() as f64;
        if records > MAX_RECORDED_SAMPLES as f64 {
            return Err(SimError::InvalidValue {
                field: "simulation.record_every".into(),
                value: n.record_every as f64,
                reason: "the run would record more than 5·10⁷ vehicle states (2.4 GB); raise record_every",
            });
        }
        let m = &self.mission;
        positive("mission.speed", m.speed)?;
        positive("mission.target_gain", m.target_gain)?;
        positive("mission.target_tolerance", m.target_tolerance)?;
        positive("mission.formed_threshold", m.formed_threshold)?;
        if !(0.0..=10.0).contains(&m.follower_headroom) {
            return Err(SimError::InvalidValue {
                field: "mission.follower_headroom".into(),
                value: m.follower_headroom,
                reason: "must lie in [0, 10]",
            });
        }
        if let Some(t) = m.target {
            finite("mission.target[0]", t.x)?;
            finite("mission.target[1]", t.y)?;
        }
        let a = &self.avoidance;
        non_negative("avoidance.activation_band", a.barrier.activation_band)?;
        positive("avoidance.gain", a.barrier.gain)?;
        non_negative("avoidance.separation", a.separation)?;
        non_negative("avoidance.tie_break_ratio", a.compose.tie_break_ratio)?;
        non_negative("avoidance.crowd_turn", a.crowd_turn)?;
        if a.crowd_turn > std::f64::consts::FRAC_PI_2 {
            return Err(SimError::InvalidValue {
                field: "avoidance.crowd_turn".into(),
                value: a.crowd_turn,
                reason: "must be at most π/2 rad (1.5707963267948966)",
            });
        }
        a.compose
            .pinv
            .validate()
            .map_err(|e| SimError::InvalidValue {
                field: "avoidance.pinv".into(),
                value: f64::NAN,
                reason: match e {
                    towfleet_task::TaskError::InvalidOption { reason, .. } => reason,
                    _ => "invalid",
                },
            })?;
        if self.vehicles.is_empty() {
            return Err(SimError::InvalidValue {
                field: "vehicles".into(),
                value: 0.0,
                reason: "at least one vehicle is needed",
            });
        }
        let mut seen = std::collections::HashSet::with_capacity(self.vehicles.len());
        for (i, v) in self.vehicles.iter().enumerate() {
            if !seen.insert(v.name.as_str()) {
                return Err(SimError::DuplicateVehicle {
                    name: v.name.clone(),
                    field: format!("vehicles[{i}].name"),
                });
            }
            v.model.validate().map_err(|source| SimError::Vehicle {
                vehicle: v.name.clone(),
                field: model_field(i, &v.model, &source),
                source,
            })?;
            for (k, x) in v.initial.eta.iter().chain(v.initial.nu.iter()).enumerate() {
                let key = if k < 3 { "initial" } else { "velocity" };
                finite(|| format!("vehicles[{i}].{key}[{}]", k % 3), *x)?;
            }
            non_negative(|| format!("vehicles[{i}].radius"), v.radius)?;
            if let Some(t) = v.target {
                finite(|| format!("vehicles[{i}].target[0]"), t.x)?;
                finite(|| format!("vehicles[{i}].target[1]"), t.y)?;
            }
            if let Some(speed) = v.speed {
                positive(|| format!("vehicles[{i}].speed"), speed)?;
            }
        }
        self.validate_teams()?;
        for (k, o) in self.obstacles.iter().enumerate() {
            finite(|| format!("obstacles[{k}].centre[0]"), o.centre.x)?;
            finite(|| format!("obstacles[{k}].centre[1]"), o.centre.y)?;
            non_negative(|| format!("obstacles[{k}].radius"), o.radius)?;
            positive(
                || format!("obstacles[{k}].safety_distance"),
                o.safety_distance,
            )?;
            if o.safety_distance < o.radius {
                return Err(SimError::InvalidValue {
                    field: format!("obstacles[{k}].safety_distance"),
                    value: o.safety_distance,
                    reason: "must be at least the obstacle's radius",
                });
            }
            if let ObstacleMotion::Velocity(v) = o.motion {
                finite(|| format!("obstacles[{k}].velocity[0]"), v.x)?;
                finite(|| format!("obstacles[{k}].velocity[1]"), v.y)?;
            }
        }
        if let Some(t) = &self.tow {
            let Some(v) = self.vehicles.get(t.towfish) else {
                return Err(SimError::InvalidValue {
                    field: "tow.towfish".into(),
                    value: t.towfish as f64,
                    reason: "names no vehicle",
                });
            };
            if !matches!(v.model, VehicleModel::Marine { .. }) {
                return Err(SimError::TowfishNotMarine {
                    vehicle: v.name.clone(),
                    index: t.towfish,
                });
            }
            positive("tow.depth", t.depth)?;
            non_negative("tow.settle", t.settle)?;
            non_negative("tow.depressor.mass", t.depressor.mass)?;
            non_negative("tow.depressor.drag_area", t.depressor.drag_area)?;
            finite("tow.depressor.wet_weight", t.depressor.wet_weight)?;
            for (k, x) in t.depressor_start.iter().enumerate() {
                finite(|| format!("tow.depressor.initial[{k}]"), *x)?;
            }
            if !(t.reach_fraction > 0.0 && t.reach_fraction <= 1.0) {
                return Err(SimError::InvalidValue {
                    field: "tow.reach_fraction".into(),
                    value: t.reach_fraction,
                    reason: "must be in (0, 1]",
                });
            }
        }
        self.validate_starts_outside_obstacles()?;
        self.validate_targets_outside_obstacles()?;
        self.validate_shapes()?;
        // Same-point check: sort by x so the scan is O(N log N) for large swarms.
        let mut order: Vec<usize> = (0..self.vehicles.len()).collect();
        order.sort_by(|&a, &b| {
            self.vehicles[a]
                .initial
                .eta
                .x
                .total_cmp(&self.vehicles[b].initial.eta.x)
        });
        for (w, &i) in order.iter().enumerate() {
            let pi = self.vehicles[i].initial.eta.xy();
            for &j in &order[w + 1..] {
                let pj = self.vehicles[j].initial.eta.xy();
                if pj.x - pi.x >= SAME_POINT_DISTANCE {
                    break;
                }
                let d = (pi - pj).norm();
                if d < SAME_POINT_DISTANCE {
                    let (a, b) = (i.min(j), i.max(j));
                    return Err(SimError::SamePosition {
                        field: format!("vehicles[{b}].initial"),
                        first: self.vehicles[a].name.clone(),
                        second: self.vehicles[b].name.clone(),
                        distance: d,
                    });
                }
            }
        }
        if let Some(f) = &self.formation {
            positive("formation.gain", f.gain)?;
            if f.positions.len() != self.vehicles.len() {
                return Err(SimError::FormationSize {
                    expected: self.vehicles.len(),
                    found: f.positions.len(),
                });
            }
            let report = self.formation_report(f);
            if let Some(e) = report.errors.into_iter().next() {
                return Err(match e {
                    towfleet_graph::GraphError::NonFinite { index, .. } => SimError::Formation {
                        field: format!("formation.positions[{index}]"),
                        source: e,
                    },
                    other => SimError::Graph(other),
                });
            }
        }
        for (l, level) in self.stack.levels.iter().enumerate() {
            if level.sources.is_empty() {
                return Err(SimError::EmptyLevel {
                    field: format!("stack[{l}].tasks"),
                    level: l,
                });
            }
        }
        Ok(())
    }

    /// No vehicle starts inside an obstacle's safety distance (plus its radius). A grid over
    /// the obstacle centres makes this O(N + M) for scattered obstacles, not O(N·M); the first
    /// violation in (vehicle, obstacle) order is reported.
    fn validate_starts_outside_obstacles(&self) -> Result<(), SimError> {
        if self.obstacles.is_empty() {
            return Ok(());
        }
        let centres: Vec<Vector2<f64>> = self.obstacles.iter().map(|o| o.centre).collect();
        let reach = self
            .obstacles
            .iter()
            .map(|o| o.safety_distance)
            .fold(0.0, f64::max)
            + self.vehicles.iter().map(|v| v.radius).fold(0.0, f64::max);
        let mut grid = crate::grid::Grid::new();
        grid.rebuild(&centres, reach.max(1e-3));
        for (i, v) in self.vehicles.iter().enumerate() {
            let p = v.initial.eta.xy();
            let mut first: Option<usize> = None;
            grid.for_each_near(&p, reach, |k| {
                let o = &self.obstacles[k];
                if (p - o.centre).norm() < o.safety_distance + v.radius {
                    first = Some(first.map_or(k, |f| f.min(k)));
                }
            });
            if let Some(k) = first {
                let o = &self.obstacles[k];
                return Err(SimError::StartsInsideObstacle {
                    field: format!("vehicles[{i}].initial"),
                    vehicle: v.name.clone(),
                    obstacle: k,
                    distance: (p - o.centre).norm(),
                    safety: o.safety_distance + v.radius,
                });
            }
        }
        Ok(())
    }

    /// The polygon and polyline obstacles: margins in their domain, every polygon simple, and
    /// no vehicle starting, and no target lying, inside a polygon or within a shape's margin
    /// plus the vehicle's radius (the barriers would hold it out, or in). The distances are
    /// queried on a [`ShapeIndex`] over the edges: O(edges + (vehicles + targets) · nearby
    /// edges), not O(vehicles · edges).
    fn validate_shapes(&self) -> Result<(), SimError> {
        if self.shapes.is_empty() {
            return Ok(());
        }
        for (k, s) in self.shapes.iter().enumerate() {
            let field = self.shape_field(k);
            non_negative(|| format!("{field}.margin"), s.margin)?;
            if let Shape::Polygon(p) = &s.shape {
                p.check_simple().map_err(|source| SimError::Shape {
                    field: format!("{field}.points"),
                    shape: shape_label(s),
                    source,
                    at: None,
                })?;
            }
        }
        let max_margin = self.shapes.iter().map(|s| s.margin).fold(0.0, f64::max);
        let max_radius = self.vehicles.iter().map(|v| v.radius).fold(0.0, f64::max);
        let index = ShapeIndex::new(&self.shapes, max_margin + max_radius);
        for (i, v) in self.vehicles.iter().enumerate() {
            if let Some(c) = index.violation(v.initial.eta.xy(), v.radius) {
                let s = &self.shapes[c.shape];
                return Err(SimError::StartsInsideShape {
                    field: format!("vehicles[{i}].initial"),
                    vehicle: v.name.clone(),
                    shape: shape_label(s),
                    shape_field: self.shape_field(c.shape),
                    distance: c.distance,
                    safety: s.margin + v.radius,
                });
            }
        }
        for (field, t, _, r) in self.targets() {
            if let Some(c) = index.violation(t, r) {
                let s = &self.shapes[c.shape];
                return Err(SimError::TargetInsideShape {
                    field,
                    x: t.x,
                    y: t.y,
                    shape: shape_label(s),
                    shape_field: self.shape_field(c.shape),
                    distance: c.distance,
                    safety: s.margin + r,
                });
            }
        }
        Ok(())
    }

    /// At most one leader per team (a connected part of the formation graph; the whole
    /// scenario without a formation), and an own target only for a vehicle that leads or has
    /// no formation links.
    fn validate_teams(&self) -> Result<(), SimError> {
        let n = self.vehicles.len();
        let (labels, linked) = match &self.formation {
            Some(f) if f.graph.node_count() == n => {
                let mut linked = vec![false; n];
                for (t, h) in f.graph.links() {
                    linked[t] = true;
                    linked[h] = true;
                }
                (f.graph.component_labels(), linked)
            }
            _ => (vec![0; n], vec![false; n]),
        };
        let teams = labels.iter().copied().max().map_or(0, |m| m + 1);
        let mut leaders: Vec<Vec<usize>> = vec![Vec::new(); teams];
        for (i, v) in self.vehicles.iter().enumerate() {
            if v.role == Role::Leader {
                leaders[labels[i]].push(i);
            }
        }
        for team in &leaders {
            if team.len() > 1 {
                let names: Vec<&str> = team
                    .iter()
                    .map(|&i| self.vehicles[i].name.as_str())
                    .collect();
                return Err(SimError::TooManyLeaders {
                    count: team.len(),
                    names: names.join(", "),
                    field: format!("vehicles[{}].role", team[1]),
                });
            }
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            if v.target.is_some() && v.role != Role::Leader && linked[i] {
                return Err(SimError::FollowerWithTarget {
                    vehicle: v.name.clone(),
                    field: format!("vehicles[{i}].target"),
                });
            }
        }
        Ok(())
    }

    /// The graph layer's findings on the formation, with a disconnected graph moved from the
    /// errors to the warnings: each connected part is a team of its own (its own leader and
    /// phases; see [`crate::mission`]).
    fn formation_report(&self, f: &FormationSpec) -> towfleet_graph::FormationReport {
        let shape = towfleet_graph::Formation::new(f.positions.clone());
        let mut report = towfleet_graph::validate_formation(&f.graph, &shape, f.kind);
        report
            .errors
            .retain(|e| !matches!(e, towfleet_graph::GraphError::Disconnected { .. }));
        report
    }

    /// Warnings worth printing before a run (parallel links, non-rigid distance graph, a
    /// formation in several teams, ...).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(f) = &self.formation {
            for w in self.formation_report(f).warnings {
                out.push(match w {
                    towfleet_graph::GraphWarning::ParallelLinks {
                        first,
                        second,
                        reversed,
                    } => self.parallel_links_warning(f, first, second, reversed),
                    towfleet_graph::GraphWarning::CoincidentTargets { link } => {
                        self.coincident_targets_warning(f, link)
                    }
                    other => other.to_string(),
                });
            }
            let parts = f.graph.components();
            if parts > 1 {
                out.push(format!(
                    "the formation graph has {parts} connected parts: each is a team of its own, with its own leader and phases, and their relative placement is not controlled"
                ));
            }
        }
        if self.mission.target.is_some() && self.leader().is_none() {
            out.push(
                "mission.target is set but no vehicle has role 'leader': nobody goes there".into(),
            );
        }
        out.extend(self.enclosure_warnings());
        out.extend(self.step_warnings());
        out.extend(self.current_warnings());
        out
    }

    /// Gains too large for the time step: a barrier's Euler step σₖ₊₁ − d = (1 − Λ₁dt)(σₖ − d)
    /// at its allowed approach keeps σ ≥ d only while Λ₁·dt ≤ 1 (2Λ₁·dt ≤ 1 between two
    /// vehicles that both approach, docs/crowds.md), and the go-to-target step
    /// eₖ₊₁ = (1 − Λ₂dt)eₖ passes the target and flips about it for Λ₂·dt > 1.
    fn step_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let dt = self.numerics.dt;
        let barrier = self.avoidance.barrier.gain * dt;
        // Vehicles keep apart by avoidance.separation plus their bodies' radii: a barrier
        // between them as soon as either is positive (the separation source's reach).
        let bodies = self.vehicles.iter().any(|v| v.radius > 0.0);
        let separation = (self.avoidance.separation > 0.0 || bodies) && self.vehicles.len() > 1;
        if !self.obstacles.is_empty() || !self.shapes.is_empty() || separation {
            let (limit, what) = if separation {
                (
                    0.5,
                    "2·avoidance.gain·simulation.dt ≤ 1 between vehicles (a separation or a radius)",
                )
            } else {
                (1.0, "avoidance.gain·simulation.dt ≤ 1")
            };
            if barrier > limit {
                out.push(format!(
                    "avoidance.gain = {} 1/s at simulation.dt = {dt} s: a barrier's step may carry a vehicle inside its safety distance (the discrete-time argument needs {what}: dt ≤ {} s)",
                    self.avoidance.barrier.gain,
                    limit / self.avoidance.barrier.gain,
                ));
            }
        }
        if let Some(w) = self.formation_step_warning() {
            out.push(w);
        }
        if let Some(w) = self.slot_spacing_warning() {
            out.push(w);
        }
        if let Some(w) = self.guidance_step_warning() {
            out.push(w);
        }
        let target = self.mission.target_gain * dt;
        if target > 1.0 && !self.targets().is_empty() {
            out.push(format!(
                "mission.target_gain = {} 1/s at simulation.dt = {dt} s: the go-to-target step overshoots the target{} (a monotone approach needs target_gain·dt ≤ 1: dt ≤ {} s)",
                self.mission.target_gain,
                if target >= 2.0 { " and does not settle on it" } else { "" },
                1.0 / self.mission.target_gain,
            ));
        }
        out
    }

    /// A displacement formation's feedback too strong for the step: the forming vehicles
    /// follow ẋ = −K·L·x (L = D·Dᵀ, the graph's Laplacian), whose Euler step
    /// xₖ₊₁ = (I − K·dt·L)xₖ does not converge once K·dt·λ_max(L) ≥ 2; λ_max exactly for graphs of up
    /// to [`FORMATION_EIGEN_NODES`] vehicles, else its bound max over links of the two
    /// degrees' sum (Gershgorin on DᵀD, multiple links included). A distance formation's
    /// gain is per m² and its linearisation depends on the distances: not checked.
    fn formation_step_warning(&self) -> Option<String> {
        let f = self.formation.as_ref()?;
        // A gain that is not a positive number is refused by validation before this.
        if f.kind != TargetKind::Displacement || f.gain.is_nan() || f.gain <= 0.0 {
            return None;
        }
        let g = &f.graph;
        let exact = g.node_count() <= FORMATION_EIGEN_NODES;
        let lambda = if exact {
            g.laplacian_eigenvalues()
                .ok()?
                .into_iter()
                .fold(0.0, f64::max)
        } else {
            g.links()
                .map(|(t, h)| {
                    (g.degree(towfleet_graph::NodeId(t)) + g.degree(towfleet_graph::NodeId(h)))
                        as f64
                })
                .fold(0.0, f64::max)
        };
        let dt = self.numerics.dt;
        // At exactly 2 the mode of λ_max flips sign without decaying: not forming either; the
        // eigenvalue's rounding (relative 1e-9) counts as 2.
        let product = f.gain * dt * lambda;
        if product.is_nan() || product < 2.0 * (1.0 - 1e-9) {
            return None;
        }
        Some(format!(
            "formation.gain = {} 1/s at simulation.dt = {dt} s: the formation feedback's step does not converge, and the vehicles may never form (its Euler step needs formation.gain·dt·λ_max(L) < 2, with λ_max(L) {} {:.3} for this graph: dt < {:.4} s)",
            f.gain,
            if exact { "=" } else { "≤" },
            lambda,
            2.0 / (f.gain * lambda),
        ))
    }

    /// Marine vehicles whose guidance loops are too fast for the step: each loop (yaw rate
    /// k_r, surge k_u, heading k_ψ, the current observer's 2ω) holds its force over the step,
    /// and a first-order loop of gain k stepped by dt overshoots for k·dt > 1 and diverges
    /// above 2; the reaction envelope behind the marine margins is measured at 0.01 s and no
    /// longer bounds the vehicle's reaction. Names the loop with the largest k·dt and up to
    /// three vehicles (found: `paper_default` non-finite at dt = 0.8 s with Euler, `small_auv`
    /// 0.32 m inside a safety distance at dt = 1 s with RK4, both with no warning).
    fn guidance_step_warning(&self) -> Option<String> {
        let dt = self.numerics.dt;
        let mut worst: Option<(f64, &'static str, f64)> = None;
        let mut names = Vec::new();
        for v in &self.vehicles {
            let VehicleModel::Marine { guidance: g, .. } = &v.model else {
                continue;
            };
            let loops = [
                (g.yaw_rate_gain, "yaw_rate_gain"),
                (g.surge_gain, "surge_gain"),
                (g.heading_gain, "heading_gain"),
                (2.0 * g.current_observer, "current_observer (2ω)"),
            ];
            let (k, name) = loops
                .into_iter()
                .fold((0.0, ""), |a, b| if b.0 > a.0 { b } else { a });
            if k * dt > 1.0 {
                names.push(v.name.as_str());
                if worst.is_none_or(|w| k > w.0) {
                    worst = Some((k, name, k * dt));
                }
            }
        }
        let (k, name, product) = worst?;
        let who = if names.len() > 3 {
            format!("{}, ... ({} vehicles)", names[..3].join(", "), names.len())
        } else {
            names.join(", ")
        };
        Some(format!(
            "simulation.dt = {dt} s is long for the guidance of {who}: guidance.{name} = {k} 1/s gives k·dt = {product:.2}, and a loop stepped with k·dt > 1 overshoots (above 2 it diverges), so the reaction margins, measured at 0.01 s, may not hold (dt ≤ {:.3} s keeps k·dt ≤ 1)",
            1.0 / k
        ))
    }

    /// Two vehicles of one team whose formed distance is less than the separation barrier
    /// keeps between them (`avoidance.separation` + both radii): the barrier, above the
    /// formation in the stack, holds them apart and the team never forms. The formed distance
    /// is |X^f_i − X^f_j| of a displacement formation, for every pair of a team (every pair
    /// up to [`SLOT_PAIRS_CHECKED`] pairs, the linked ones above); a distance formation's is
    /// its links' target lengths. Reports the closest such pair.
    fn slot_spacing_warning(&self) -> Option<String> {
        let f = self.formation.as_ref()?;
        let has_separation = self
            .stack
            .levels
            .iter()
            .any(|l| l.sources.iter().any(|s| s.get().name() == "separation"));
        if !has_separation {
            return None;
        }
        let sep = self.avoidance.separation;
        let n = self.vehicles.len().min(f.positions.len());
        let team = f.graph.component_labels();
        let need = |i: usize, j: usize| sep + self.vehicles[i].radius + self.vehicles[j].radius;
        // The pair whose formed distance falls shortest of what the barrier keeps.
        let mut worst: Option<(f64, usize, usize, f64)> = None;
        let mut look = |i: usize, j: usize| {
            if i == j || team.get(i) != team.get(j) {
                return;
            }
            let d = (f.positions[i] - f.positions[j]).norm();
            let short = need(i, j) - d;
            // Coincident slots have a warning of their own.
            if d > 0.0 && short > 0.0 && worst.is_none_or(|w| short > w.0) {
                worst = Some((short, i.min(j), i.max(j), d));
            }
        };
        let all_pairs =
            f.kind == TargetKind::Displacement && n * n.saturating_sub(1) / 2 <= SLOT_PAIRS_CHECKED;
        if all_pairs {
            for i in 0..n {
                for j in i + 1..n {
                    look(i, j);
                }
            }
        } else {
            for (t, h) in f.graph.links() {
                if t < n && h < n {
                    look(t, h);
                }
            }
        }
        let (_, i, j, d) = worst?;
        Some(format!(
            "{} and {} are {d:.3} m apart in the formation, closer than the separation barrier keeps them ({:.3} m: avoidance.separation {sep} m plus their radii): the barrier holds them apart and the team cannot form",
            self.vehicles[i].name,
            self.vehicles[j].name,
            need(i, j),
        ))
    }

    /// Kinematic vehicles no faster through the water than the current can be: they cannot
    /// hold station over ground, so no barrier is sure to hold (the composition relaxes it and
    /// counts the step in `composition.infeasible_steps`).
    fn current_warnings(&self) -> Vec<String> {
        let bound = match &self.current {
            Current::None => return Vec::new(),
            Current::Constant(c) => c.norm(),
            Current::GaussMarkov(g) => g.speed_max(),
        };
        let slow: Vec<&str> = self
            .vehicles
            .iter()
            .filter(|v| {
                matches!(v.model, VehicleModel::Kinematic(_)) && v.model.max_speed() <= bound
            })
            .map(|v| v.name.as_str())
            .collect();
        if slow.is_empty() {
            return Vec::new();
        }
        let names = if slow.len() > 3 {
            format!("{}, ... ({} vehicles)", slow[..3].join(", "), slow.len())
        } else {
            slow.join(", ")
        };
        vec![format!(
            "the current reaches {bound} m/s, as fast as the speed_max of kinematic vehicle(s) {names}: they cannot hold station over ground, so their safety distances and separations may not hold (relaxed steps are counted in composition.infeasible_steps)"
        )]
    }

    /// The doubled-link warning in the convention of the files and of the paper: links are
    /// counted from 1, the k-th link being column k of `incidence` or entry k of `links`
    /// (`configs/paper/case1.toml`: "columns 2 and 4 are the AUV1-AUV2 link in both
    /// directions"), and the two vehicles are named.
    fn parallel_links_warning(
        &self,
        f: &FormationSpec,
        first: towfleet_graph::LinkId,
        second: towfleet_graph::LinkId,
        reversed: bool,
    ) -> String {
        let name = |k: towfleet_graph::LinkId| {
            let (t, h) = f.graph.link(k);
            let n = |i: usize| self.vehicles.get(i).map_or("?", |v| v.name.as_str());
            format!("{} -> {}", n(t.0), n(h.0))
        };
        format!(
            "formation links {} and {} (counted from 1: columns of `incidence`, entries of `links`) join the same vehicles{} ({} and {}): their gain in u = -(D (x) I) psi is doubled",
            first.0 + 1,
            second.0 + 1,
            if reversed { ", reversed" } else { "" },
            name(first),
            name(second),
        )
    }

    /// The coincident-targets warning in the same convention as the doubled link's: the link
    /// counted from 1 and its vehicles named.
    fn coincident_targets_warning(
        &self,
        f: &FormationSpec,
        link: towfleet_graph::LinkId,
    ) -> String {
        let (t, h) = f.graph.link(link);
        let n = |i: usize| self.vehicles.get(i).map_or("?", |v| v.name.as_str());
        format!(
            "formation link {} (counted from 1: a column of `incidence`, an entry of `links`) joins {} and {}, whose target positions coincide: they would collide, and a distance target of 0 makes the link's potential degenerate",
            link.0 + 1,
            n(t.0),
            n(h.0),
        )
    }

    /// The targets and who goes there: `(field, target, start, radius)` for `mission.target`
    /// with every leader that has no own target (none if no vehicle leads) and for every
    /// vehicle's own `target`.
    fn targets(&self) -> Vec<(String, Vector2<f64>, Vector2<f64>, f64)> {
        let mut out = Vec::new();
        if let Some(t) = self.mission.target {
            for v in self
                .vehicles
                .iter()
                .filter(|v| v.role == Role::Leader && v.target.is_none())
            {
                out.push(("mission.target".into(), t, v.initial.eta.xy(), v.radius));
            }
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            if let Some(t) = v.target {
                out.push((
                    format!("vehicles[{i}].target"),
                    t,
                    v.initial.eta.xy(),
                    v.radius,
                ));
            }
        }
        out
    }

    /// No target lies inside an obstacle's safety distance plus the radius of the vehicle
    /// going there (the barrier would keep it out for the whole run). `O(targets · M)` on a
    /// grid over the centres.
    fn validate_targets_outside_obstacles(&self) -> Result<(), SimError> {
        if self.obstacles.is_empty() {
            return Ok(());
        }
        let targets = self.targets();
        if targets.is_empty() {
            return Ok(());
        }
        let centres: Vec<Vector2<f64>> = self.obstacles.iter().map(|o| o.centre).collect();
        let reach = self
            .obstacles
            .iter()
            .map(|o| o.safety_distance)
            .fold(0.0, f64::max)
            + targets.iter().map(|t| t.3).fold(0.0, f64::max);
        let mut grid = crate::grid::Grid::new();
        grid.rebuild(&centres, reach.max(1e-3));
        for (field, t, _, r) in targets {
            let mut first: Option<usize> = None;
            grid.for_each_near(&t, reach, |k| {
                let o = &self.obstacles[k];
                // A moving obstacle only passes over a target: not an error.
                if !o.is_moving() && (t - o.centre).norm() < o.safety_distance + r {
                    first = Some(first.map_or(k, |f| f.min(k)));
                }
            });
            if let Some(k) = first {
                let o = &self.obstacles[k];
                return Err(SimError::TargetInsideObstacle {
                    field,
                    x: t.x,
                    y: t.y,
                    obstacle: k,
                    distance: (t - o.centre).norm(),
                    safety: o.safety_distance + r,
                });
            }
        }
        Ok(())
    }

    /// Targets walled off from their vehicle's start by obstacles: the union of the safety
    /// discs (each widened by the vehicle's radius) separates the two points.
    ///
    /// Method: two discs whose widened safety discs overlap are joined by the segment between
    /// their centres, which lies inside the union. A cycle of such segments walls a point in
    /// exactly when it winds round it; a cycle separates the target from the start when its
    /// winding numbers about the two differ. Winding numbers are additive over cycles, so it
    /// is enough to test the fundamental cycles of a spanning forest of the overlap graph:
    /// along every forest path the signed angle seen from the point is summed, and a non-tree
    /// overlap closes a cycle whose winding number is (that sum + its own angle) / 2π.
    /// Cost `O(M)` to find the E overlapping pairs on a grid, then `O(L + E)` per target over
    /// the L obstacles that overlap another; skipped with a warning when targets · (L + E) is
    /// above `config::limits::MAX_ENCLOSURE_WORK`.
    fn enclosure_warnings(&self) -> Vec<String> {
        let targets = self.targets();
        if targets.is_empty() || self.obstacles.len() < 2 {
            return Vec::new();
        }
        let mut out = Vec::new();
        let m = self.obstacles.len();
        let centres: Vec<Vector2<f64>> = self.obstacles.iter().map(|o| o.centre).collect();
        // Overlaps are judged with the largest radius of a vehicle going to a target (a
        // slight over-estimate for the smaller ones, stated in docs/config.md).
        let widen = targets.iter().map(|t| t.3).fold(0.0, f64::max);
        let d_max = self
            .obstacles
            .iter()
            .map(|o| o.safety_distance)
            .fold(0.0, f64::max);
        let mut grid = crate::grid::Grid::new();
        grid.rebuild(&centres, (2.0 * (d_max + widen)).max(1e-3));
        let mut adjacency: Vec<Vec<usize>> = vec![Vec::new(); m];
        let mut edges = 0usize;
        for (i, a) in self.obstacles.iter().enumerate() {
            grid.for_each_near(&a.centre, 2.0 * (d_max + widen), |j| {
                let b = &self.obstacles[j];
                // Moving obstacles wall nothing off for good.
                if j > i
                    && !a.is_moving()
                    && !b.is_moving()
                    && (a.centre - b.centre).norm()
                        < a.safety_distance + b.safety_distance + 2.0 * widen
                {
                    adjacency[i].push(j);
                    adjacency[j].push(i);
                    edges += 1;
                }
            });
            if edges > crate::config::limits::MAX_ENCLOSURE_PAIRS {
                return vec![format!(
                    "obstacles: the check that no target is walled off by overlapping safety distances was skipped (more than {} overlapping pairs)",
                    crate::config::limits::MAX_ENCLOSURE_PAIRS
                )];
            }
        }
        if edges == 0 {
            return out;
        }
        // Only obstacles that overlap another can be part of a wall: the graph on those,
        // renumbered (`ids` maps back to obstacle indices).
        let ids: Vec<usize> = (0..m).filter(|&k| !adjacency[k].is_empty()).collect();
        let mut local = vec![usize::MAX; m];
        for (l, &k) in ids.iter().enumerate() {
            local[k] = l;
        }
        let compact: Vec<Vec<usize>> = ids
            .iter()
            .map(|&k| {
                let mut adj: Vec<usize> = adjacency[k].iter().map(|&j| local[j]).collect();
                adj.sort_unstable();
                adj
            })
            .collect();
        let compact_centres: Vec<Vector2<f64>> = ids.iter().map(|&k| centres[k]).collect();
        let work = targets.len().saturating_mul(ids.len() + edges);
        if work > crate::config::limits::MAX_ENCLOSURE_WORK {
            return vec![format!(
                "obstacles: the check that no target is walled off by overlapping safety distances was skipped ({} targets x ({} overlapping obstacles + {edges} overlapping pairs) is above {})",
                targets.len(),
                ids.len(),
                crate::config::limits::MAX_ENCLOSURE_WORK
            )];
        }
        for (field, target, start, _) in &targets {
            if let Some(ring) = separating_cycle(&compact_centres, &compact, *target, *start)
                .map(|ring| ring.into_iter().map(|l| ids[l]).collect::<Vec<_>>())
            {
                out.push(format!(
                    "{field}: the target ({}, {}) is walled off from its vehicle's start by a ring of {} obstacles whose safety distances overlap (obstacles {}{}): it cannot be reached without crossing a safety distance",
                    target.x,
                    target.y,
                    ring.len(),
                    ring.iter()
                        .take(8)
                        .map(|k| k.to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                    if ring.len() > 8 { ", ..." } else { "" }
                ));
            }
        }
        out
    }
}

/// A cycle of overlapping obstacles (centres joined where their widened safety discs overlap,
/// `adjacency`) whose winding numbers about `a` and `b` differ, as obstacle indices along a
/// spanning-forest path, or `None`. Neither point may lie inside a disc (the targets are
/// checked first; the starts are validated), so no segment passes through either point.
fn separating_cycle(
    centres: &[Vector2<f64>],
    adjacency: &[Vec<usize>],
    a: Vector2<f64>,
    b: Vector2<f64>,
) -> Option<Vec<usize>> {
    use std::f64::consts::TAU;
    // The signed angle swept by the segment p → q as seen from o, in (−π, π).
    let sweep = |o: Vector2<f64>, p: Vector2<f64>, q: Vector2<f64>| {
        let (u, v) = (p - o, q - o);
        (u.x * v.y - u.y * v.x).atan2(u.dot(&v))
    };
    let m = centres.len();
    // Unwrapped angles of each centre about a and b along the forest, and the parent.
    let mut phi: Vec<Option<(f64, f64)>> = vec![None; m];
    let mut parent = vec![usize::MAX; m];
    let mut queue = Vec::new();
    for root in 0..m {
        if phi[root].is_some() || adjacency[root].is_empty() {
            continue;
        }
        phi[root] = Some((0.0, 0.0));
        queue.clear();
        queue.push(root);
        let mut head = 0;
        while let Some(&i) = queue.get(head) {
            head += 1;
            let (pa, pb) = phi[i].unwrap_or((0.0, 0.0));
            for &j in &adjacency[i] {
                let (sa, sb) = (
                    sweep(a, centres[i], centres[j]),
                    sweep(b, centres[i], centres[j]),
                );
                match phi[j] {
                    None => {
                        phi[j] = Some((pa + sa, pb + sb));
                        parent[j] = i;
                        queue.push(j);
                    }
                    Some((qa, qb)) if parent[j] != i && parent[i] != j => {
                        // Non-tree overlap i–j: the cycle root → i → j → root.
                        let wa = ((pa + sa - qa) / TAU).round();
                        let wb = ((pb + sb - qb) / TAU).round();
                        if wa != wb {
                            return Some(tree_cycle(&parent, i, j));
                        }
                    }
                    Some(_) => {}
                }
            }
        }
    }
    None
}

/// The cycle closed by the non-tree edge `i`–`j` of a forest given by `parent` (`usize::MAX`
/// at roots): from `i` up to the common ancestor, then down to `j`.
fn tree_cycle(parent: &[usize], i: usize, j: usize) -> Vec<usize> {
    let up = |mut k: usize| {
        let mut path = vec![k];
        while parent[k] != usize::MAX && path.len() <= parent.len() {
            k = parent[k];
            path.push(k);
        }
        path
    };
    let (a, b) = (up(i), up(j));
    let on_b: std::collections::HashSet<usize> = b.iter().copied().collect();
    let meet = a
        .iter()
        .position(|k| on_b.contains(k))
        .unwrap_or(a.len() - 1);
    let mut cycle: Vec<usize> = a[..=meet].to_vec();
    let down = b.iter().position(|&k| k == a[meet]).unwrap_or(b.len());
    cycle.extend(b[..down].iter().rev());
    cycle
}

/// How an error names a shape: `polygon 'breakwater'` or `polyline` (without a name).
pub(crate) fn shape_label(s: &ShapeObstacle) -> String {
    match &s.name {
        Some(n) => format!("{} '{n}'", s.shape.kind()),
        None => s.shape.kind().to_string(),
    }
}

/// The field path of a vehicle-layer error: `vehicles[i].speed_max` for a kinematic vehicle,
/// `vehicles[i].guidance.<gain>` for a guidance gain, else `vehicles[i].params.<parameter>`.
fn model_field(i: usize, model: &VehicleModel, e: &DynamicsError) -> String {
    let base = format!("vehicles[{i}]");
    match (model, e) {
        (VehicleModel::Kinematic(_), _) => format!("{base}.speed_max"),
        (_, DynamicsError::InvalidParameter { field, .. }) => match field.split_once('.') {
            Some(("guidance", leaf)) => format!("{base}.guidance.{leaf}"),
            Some((_, leaf)) => format!("{base}.params.{leaf}"),
            None => format!("{base}.params.{field}"),
        },
        (_, DynamicsError::UnknownPreset { .. }) => format!("{base}.preset"),
        _ => base,
    }
}
