//! What a run produces: the scene description, the recorded trajectory and the summary metrics.
//! These are plain data, shared with the command line's writers and plots.

use crate::scenario::ObstacleMotion;
use nalgebra::Vector2;
use serde::Serialize;

/// A vehicle's role in the formation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The towfish (or any vehicle) that leads: it goes to the target and distributes v(t).
    Leader,
    /// An AUV that keeps its place in the formation (default).
    #[default]
    Follower,
}

impl Role {
    /// Both roles.
    pub const ALL: [Role; 2] = [Role::Leader, Role::Follower];

    /// The configuration names, in the order of [`Role::ALL`].
    pub const NAMES: &'static [&'static str] = &["leader", "follower"];

    /// The configuration name: `"leader"` or `"follower"`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Leader => Self::NAMES[0],
            Role::Follower => Self::NAMES[1],
        }
    }

    /// Parses a configuration name (see [`Role::name`]).
    pub fn from_name(name: &str) -> Option<Role> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// One vehicle as a report describes it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VehicleInfo {
    /// Name from the scenario (unique).
    pub name: String,
    /// Leader or follower.
    pub role: Role,
    /// `"marine"` (3-DOF dynamics) or `"kinematic"`.
    pub kind: &'static str,
    /// Body radius (m).
    pub radius: f64,
    /// The vehicle's target (m), if it has one (its own, or the mission's for a leader).
    pub target: Option<[f64; 2]>,
}

/// An obstacle as a report describes it.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleInfo {
    /// Centre (m) at t = 0.
    pub centre: Vector2<f64>,
    /// Physical radius (m).
    pub radius: f64,
    /// Safety distance from the centre (m): the obstacle task keeps |η − P₀| ≥ this.
    pub safety_distance: f64,
    /// How the centre moves.
    pub motion: ObstacleMotion,
}

impl ObstacleInfo {
    /// The centre at time `t` (s), m.
    pub fn centre_at(&self, t: f64) -> Vector2<f64> {
        self.motion.state_at(self.centre, t).0
    }
}

/// A polygon or polyline obstacle as a report describes it.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeInfo {
    /// `"polygon"` (closed, the last point joined to the first) or `"polyline"` (open).
    pub kind: &'static str,
    /// Its name in the scenario, if any.
    pub name: Option<String>,
    /// The points (m).
    pub points: Vec<Vector2<f64>>,
    /// The distance a vehicle's body keeps from the boundary (m).
    pub margin: f64,
}

/// The static description of a run's scene, for plots.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneInfo {
    /// Scenario name.
    pub name: String,
    /// Vehicles, in scenario order (index = vehicle id).
    pub vehicles: Vec<VehicleInfo>,
    /// Formation links as (tail, head) vehicle indices.
    pub links: Vec<(usize, usize)>,
    /// Obstacles.
    pub obstacles: Vec<ObstacleInfo>,
    /// Polygon and polyline obstacles.
    pub shapes: Vec<ShapeInfo>,
    /// Target of the leader (m), if any.
    pub target: Option<Vector2<f64>>,
}

/// A vehicle whose centre reached or crossed the boundary of a polygon or polyline during a
/// step (its motion over the step met one of the shape's edges): a collision with the shape,
/// which its barrier and margin were to prevent. Only the first of each vehicle is reported.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShapeCrossing {
    /// Vehicle name.
    pub vehicle: String,
    /// The shape's name, or its field (`polylines[0]`, `polygons[2]`) when it has none.
    pub shape: String,
    /// `"polygon"` or `"polyline"`.
    pub kind: &'static str,
    /// The end of the step in which it happened (s).
    pub time_s: f64,
    /// Where the vehicle was at that time (m).
    pub position_m: [f64; 2],
}

/// A vehicle whose body touched a disc obstacle at the end of a step: its centre came closer
/// to the disc's centre than the disc's physical `radius` plus the vehicle's radius, by more
/// than [`CONTACT_TOLERANCE_M`](crate::CONTACT_TOLERANCE_M). Only the first of each
/// vehicle is reported. Measured over all pairs in scenes of at most
/// [`EXACT_METRIC_PAIRS`](crate::EXACT_METRIC_PAIRS) vehicle–obstacle pairs, by the disc
/// barriers (the pairs within their reach, where a body can touch) in larger ones; the same
/// states either way, but that a large scene's last state is not checked, and that there each
/// chunk of vehicles the planner's threads share out records at most 4 contacts a step (a
/// vehicle still touching is recorded at a later step).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObstacleContact {
    /// Vehicle name.
    pub vehicle: String,
    /// The obstacle's index in `[[obstacles]]` (from 0).
    pub obstacle: usize,
    /// The end of the step in which it happened (s).
    pub time_s: f64,
    /// Where the vehicle was at that time (m).
    pub position_m: [f64; 2],
    /// The vehicle's smallest body gap to any disc from then to the end of the run (m,
    /// negative: its deepest overlap).
    pub gap_m: f64,
}

/// A vehicle reported stalled: no progress toward its goal within `stall_time`.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StallReport {
    /// Vehicle name.
    pub vehicle: String,
    /// When the stall was detected (s).
    pub time_s: f64,
    /// Where the vehicle was then (m).
    pub position_m: [f64; 2],
    /// What it was doing in the window since its last progress: `"stopped"` (it moved less
    /// than [`crate::STALL_DISPLACEMENT`] from where it was, along a path of less than twice
    /// that), `"trapped"` (it moved, and barriers held it back: a constraint of its stack
    /// bound), `"circling"` (it moved freely, and its goal error did not fall: an orbit round
    /// its goal).
    pub kind: &'static str,
    /// When it made progress again (s), or null if it never did. The report is of the
    /// vehicle's last stall.
    pub recovered_s: Option<f64>,
}

/// One team (a connected part of the formation) in the summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeamSummary {
    /// The leader's name, or null.
    pub leader: Option<String>,
    /// Number of vehicles.
    pub members: usize,
    /// First time the team formed (s), or null.
    pub formation_time_s: Option<f64>,
    /// Times it formed again after being broken (s).
    pub reformed_times_s: Vec<f64>,
    /// When its leader reached its target (s), or null.
    pub time_to_target_s: Option<f64>,
}

/// One vehicle in the summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VehicleSummary {
    /// Name.
    pub name: String,
    /// Its target (m), or null.
    pub target_m: Option<[f64; 2]>,
    /// When it came within `target_tolerance` of its target (s), or null (not reached, or no
    /// target).
    pub arrival_time_s: Option<f64>,
    /// Path length (m).
    pub path_length_m: f64,
    /// How often its stack was degenerate.
    pub composition: crate::CompositionStats,
}

/// One recorded vehicle state: η = (x, y, ψ) and ν = (u, v, r).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Sample {
    /// x (m, earth frame).
    pub x: f64,
    /// y (m, earth frame).
    pub y: f64,
    /// Heading ψ (rad, wrapped to (−π, π]).
    pub psi: f64,
    /// Surge u (m/s).
    pub u: f64,
    /// Sway v (m/s).
    pub v: f64,
    /// Yaw rate r (rad/s).
    pub r: f64,
}

/// The trajectory of every vehicle at the recorded times.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Recording {
    /// Number of vehicles.
    pub vehicles: usize,
    /// Recorded times (s), increasing.
    pub times: Vec<f64>,
    /// Samples, row-major: `samples[k * vehicles + i]` is vehicle i at `times[k]`.
    pub samples: Vec<Sample>,
}

impl Recording {
    /// The samples of time index `k` (one per vehicle).
    pub fn at(&self, k: usize) -> &[Sample] {
        let start = k * self.vehicles;
        self.samples
            .get(start..start + self.vehicles)
            .unwrap_or(&[])
    }

    /// Number of recorded times.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
}

/// The verdict of a run: every metric is computed during the run. (`Default` is an empty
/// summary, for tests and hand-built outputs.)
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Composition method (`"nsb"`, `"nsb-nested"`, `"weighted-sum"`, `"layered"`).
    pub method: &'static str,
    /// The task stack, e.g. `(obstacles + separation) / (target + formation)`.
    pub stack: String,
    /// True when the leader came within the target tolerance of its target.
    pub reached_target: bool,
    /// Time at which the leader reached its target (s), or null.
    pub time_to_target_s: Option<f64>,
    /// First time the leader's team formed (s), or null.
    pub formation_time_s: Option<f64>,
    /// Times at which the leader's team formed again after being broken (s).
    pub reformed_times_s: Vec<f64>,
    /// Smallest (distance to an obstacle centre − that obstacle's safety distance − the
    /// vehicle's body radius), or (signed distance to a polygon's or polyline's boundary − its
    /// margin − the body radius), over the run and all vehicles (m); negative means a safety
    /// distance or margin was violated. Null without obstacles of any kind. For discs, exact
    /// over all pairs in scenes of at most `EXACT_METRIC_PAIRS` vehicle–obstacle pairs; larger
    /// scenes, and every shape, check the pairs within the obstacle barriers' reach (where the
    /// margin can be small), and report the band width if no vehicle ever came that close.
    pub min_safety_margin_m: Option<f64>,
    /// Smallest distance between a vehicle's body and an obstacle's over the run (m): distance
    /// to a disc's centre − the disc's physical `radius` − the vehicle's radius, or signed
    /// distance to a polygon's or polyline's boundary − the vehicle's radius; negative means
    /// they touched (the run's report says so). At least `min_safety_margin_m` (a safety
    /// distance is at least its disc's radius), over the same pairs; when no vehicle came
    /// within the barriers' reach in a large scene, the same lower bound (the band width).
    /// Null without obstacles of any kind.
    pub min_obstacle_gap_m: Option<f64>,
    /// Smallest centre-to-centre distance between two vehicles over the run (m); null with one
    /// vehicle. Exact in scenes of at most `EXACT_METRIC_PAIRS` vehicle pairs; larger scenes
    /// check the pairs within the separation barriers' reach (null if separation is off or no
    /// pair came that close).
    pub min_vehicle_separation_m: Option<f64>,
    /// Smallest distance between two vehicles' bodies (centre distance − both radii) over the
    /// run (m); equal to the separation for point vehicles. Same pairs as the separation.
    pub min_vehicle_gap_m: Option<f64>,
    /// Formation error at the end of the run (m): the largest link error.
    pub final_formation_error_m: f64,
    /// Largest formation error after the leader's team first formed (m), or null.
    pub max_formation_error_after_formed_m: Option<f64>,
    /// Largest follower–leader distance once their team formed (m), or null (the paper's
    /// Assumption 2 bounds it by 6 m).
    pub max_comm_range_m: Option<f64>,
    /// Vehicles that reached their target.
    pub arrived: usize,
    /// Vehicles with a target.
    pub with_target: usize,
    /// Vehicles that made no progress toward their goal for longer than the stall time.
    pub stalled: Vec<StallReport>,
    /// Vehicles whose centre reached or crossed the boundary of a polygon or polyline (the
    /// first time for each vehicle, in the order they happened): empty when every wall held.
    pub shape_crossings: Vec<ShapeCrossing>,
    /// The vehicles whose body touched a disc obstacle, each the first time, in the order they
    /// did (see [`ObstacleContact`]).
    pub obstacle_contacts: Vec<ObstacleContact>,
    /// Path length travelled by each vehicle (m), in scenario order.
    pub path_length_m: Vec<f64>,
    /// Leader position where its team first formed (m), or null.
    pub leader_position_when_formed_m: Option<[f64; 2]>,
    /// The composition diagnostics of all vehicles together.
    pub composition: crate::CompositionStats,
    /// The teams with formation links.
    pub teams: Vec<TeamSummary>,
    /// Every vehicle: target, arrival, path and composition diagnostics.
    pub vehicles: Vec<VehicleSummary>,
    /// Simulation steps taken.
    pub steps: u64,
    /// Simulated time (s).
    pub simulated_time_s: f64,
    /// Wall-clock time of the stepping loop (s), excluding file output.
    pub wall_time_s: f64,
    /// The tow (cable tensions, the towfish's tracking), with a `[tow]`; absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tow: Option<crate::tow::TowSummary>,
    /// True when some step ran without the per-vehicle tracks
    /// ([`Simulation::set_track_metrics`](crate::Simulation::set_track_metrics)): `stalled` is
    /// then empty, `max_comm_range_m` null and the path lengths NaN (null in JSON), as not
    /// measured. Absent from JSON when false (every TOML run).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub tracks_skipped: bool,
}

/// Everything a run returns.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutput {
    /// The scene.
    pub scene: SceneInfo,
    /// The recorded trajectory.
    pub recording: Recording,
    /// The metrics.
    pub summary: Summary,
    /// The tow's recording (ship, depressor, tensions, cable shapes), with a `[tow]`.
    pub tow: Option<crate::tow::TowRecording>,
}
