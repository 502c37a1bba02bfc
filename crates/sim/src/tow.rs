//! The two-part tow of the paper's Fig. 3 (issue 15): a mother ship on a route, a primary
//! cable to a depressor, a secondary cable to the towfish, which leads the formation with its
//! own thrusters.
//!
//! Frames: x, y the planar simulation's (m), z down (depth, m); the ship at z = 0, the towfish
//! at its [`TowSpec::depth`], held there by its own depth controller (not simulated: only its
//! horizontal motion is, eq. 1-2).
//!
//! Each step, after the vehicles moved (the integrate stage), [`Tow::step`] moves the ship
//! along its route, steps the primary cable (upper end held by the ship, the depressor a free
//! lower end pulled by the secondary cable as it was at the start of the step), then the
//! secondary cable (upper end the depressor, lower end the towfish where it now is), and sets
//! the secondary cable's horizontal pull as the towfish's external force for the next step
//! (explicit coupling, one step of lag, as the guidance's force is held over a step). The
//! secondary cable is one of [`SecondaryCable`]; what each leaves out is stated there.
//!
//! The planner sees the cable through the `tether` task source: the towfish's horizontal
//! distance to the depressor stays within the secondary cable's reach (see
//! [`Tow::tether`]).

use nalgebra::{Vector2, Vector3};
use serde::Serialize;
use towfleet_dynamics::{CableParams, EndBody, EndState, LowerEnd, LumpedCable};

use crate::SimError;

/// A ship's route: waypoints (m) followed at a constant speed, the corners rounded by arcs.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    /// Speed along the route (m/s, > 0).
    speed: f64,
    pieces: Vec<Piece>,
    /// Arc length at the start of each piece, and the total as the last entry (m).
    arc: Vec<f64>,
    points: Vec<Vector2<f64>>,
    turn_radius: f64,
}

/// A straight line or an arc of a [`Route`].
#[derive(Clone, Copy, Debug, PartialEq)]
enum Piece {
    Line {
        from: Vector2<f64>,
        dir: Vector2<f64>,
    },
    Arc {
        centre: Vector2<f64>,
        radius: f64,
        /// Angle of the start point seen from the centre (rad).
        start: f64,
        /// +1 counter-clockwise, −1 clockwise.
        sense: f64,
    },
}

/// Why a route cannot be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RouteError {
    /// Fewer than two points.
    TooFewPoints,
    /// Point k is not finite.
    NonFinite(usize),
    /// Points k and k + 1 coincide.
    ZeroLength(usize),
    /// The speed is not a finite number > 0.
    Speed,
    /// The turn radius is not a finite number ≥ 0.
    TurnRadius,
}

impl Route {
    /// A route through `points` (m) at `speed` (m/s), each corner replaced by the arc of radius
    /// `turn_radius` (m; 0 for sharp corners) tangent to both legs, shrunk where a leg is too
    /// short for it (the arc then uses at most half of each leg).
    pub fn new(
        points: Vec<Vector2<f64>>,
        speed: f64,
        turn_radius: f64,
    ) -> Result<Self, RouteError> {
        if points.len() < 2 {
            return Err(RouteError::TooFewPoints);
        }
        if let Some(k) = points
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(RouteError::NonFinite(k));
        }
        if !(speed.is_finite() && speed > 0.0) {
            return Err(RouteError::Speed);
        }
        if !(turn_radius.is_finite() && turn_radius >= 0.0) {
            return Err(RouteError::TurnRadius);
        }
        for k in 0..points.len() - 1 {
            let len = (points[k + 1] - points[k]).norm();
            if len <= 0.0 || len.is_nan() {
                return Err(RouteError::ZeroLength(k));
            }
        }
        let n = points.len();
        let dir = |k: usize| (points[k + 1] - points[k]).normalize();
        let len = |k: usize| (points[k + 1] - points[k]).norm();
        let mut pieces = Vec::new();
        let mut arc = vec![0.0];
        let mut at = points[0];
        let mut push = |piece: Piece, length: f64, pieces: &mut Vec<Piece>| {
            if length > 0.0 {
                pieces.push(piece);
                let last = arc[arc.len() - 1];
                arc.push(last + length);
            }
        };
        #[allow(
            clippy::needless_range_loop,
            reason = "each corner reads the legs before and after it"
        )]
        for k in 1..n - 1 {
            let (a, b) = (dir(k - 1), dir(k));
            let cross = a.x * b.y - a.y * b.x;
            let turn = cross.atan2(a.dot(&b));
            // Tangent length R·tan(|θ|/2), at most half of either leg.
            let max_tangent = 0.5 * len(k - 1).min(len(k));
            let mut tangent = turn_radius * (0.5 * turn.abs()).tan();
            let mut radius = turn_radius;
            if tangent > max_tangent {
                tangent = max_tangent;
                radius = tangent / (0.5 * turn.abs()).tan();
            }
            let entry = points[k] - a * tangent;
            let exit = points[k] + b * tangent;
            push(
                Piece::Line { from: at, dir: a },
                (entry - at).norm(),
                &mut pieces,
            );
            if tangent > 0.0 && turn.abs() > 1e-12 {
                let sense = turn.signum();
                // The centre lies to the left of a for a left (counter-clockwise) turn.
                let normal = Vector2::new(-a.y, a.x) * sense;
                let centre = entry + normal * radius;
                let start = (entry.y - centre.y).atan2(entry.x - centre.x);
                push(
                    Piece::Arc {
                        centre,
                        radius,
                        start,
                        sense,
                    },
                    radius * turn.abs(),
                    &mut pieces,
                );
            }
            at = exit;
        }
        push(
            Piece::Line {
                from: at,
                dir: dir(n - 2),
            },
            (points[n - 1] - at).norm(),
            &mut pieces,
        );
        Ok(Self {
            speed,
            pieces,
            arc,
            points,
            turn_radius,
        })
    }

    /// The waypoints (m).
    pub fn points(&self) -> &[Vector2<f64>] {
        &self.points
    }

    /// Speed (m/s).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Corner radius (m).
    pub fn turn_radius(&self) -> f64 {
        self.turn_radius
    }

    /// Length of the rounded route (m).
    pub fn length(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// Position (m) and velocity (m/s) at time `t` (s): at rest at the start before t = 0 and
    /// at the end once there. O(log pieces).
    pub fn state_at(&self, t: f64) -> (Vector2<f64>, Vector2<f64>) {
        let total = self.length();
        let s = if t > 0.0 { self.speed * t } else { 0.0 };
        if s >= total || s.is_nan() || self.pieces.is_empty() {
            return (self.points[self.points.len() - 1], Vector2::zeros());
        }
        let k = self
            .arc
            .partition_point(|&a| a <= s)
            .saturating_sub(1)
            .min(self.pieces.len() - 1);
        let along = s - self.arc[k];
        match self.pieces[k] {
            Piece::Line { from, dir } => (from + dir * along, dir * self.speed),
            Piece::Arc {
                centre,
                radius,
                start,
                sense,
            } => {
                let angle = start + sense * along / radius;
                let (sn, cs) = angle.sin_cos();
                let p = centre + Vector2::new(cs, sn) * radius;
                let tangent = Vector2::new(-sn, cs) * sense;
                (p, tangent * self.speed)
            }
        }
    }
}

/// The secondary cable, from the depressor to the towfish.
#[derive(Clone, Debug, PartialEq)]
pub enum SecondaryCable {
    /// A lumped-mass cable ([`LumpedCable`]): stretch, sag, drag, inertia; no bending,
    /// torsion or seabed.
    Lumped {
        /// The cable.
        params: CableParams,
        /// Segments.
        segments: usize,
    },
    /// A massless spring–damper that pulls only when taut: tension k·(d − L) + c·ḋ for a
    /// straight-line distance d > L, 0 otherwise. Leaves out the cable's weight, drag, sag and
    /// inertia.
    SpringDamper {
        /// Unstretched length L (m).
        length: f64,
        /// Stiffness k (N/m).
        stiffness: f64,
        /// Damping c (N·s/m).
        damping: f64,
    },
    /// An inextensible straight cable: the towfish cannot go farther than L from the depressor
    /// (its horizontal position is projected back and its outward velocity removed), with the
    /// normal drag of the straight cable moving through the water, half of it on each end.
    /// Leaves out sag (a straight chord), weight and inertia.
    Inextensible {
        /// Length L (m).
        length: f64,
        /// Diameter (m), for the drag.
        diameter: f64,
        /// Normal drag coefficient (dimensionless).
        normal_drag: f64,
        /// Water density (kg/m³).
        water_density: f64,
    },
}

impl SecondaryCable {
    /// The names of the models in TOML, as [`SecondaryCable::name`] gives them.
    pub const NAMES: &'static [&'static str] = &["lumped", "spring", "inextensible"];

    /// Length (m).
    pub fn length(&self) -> f64 {
        match self {
            SecondaryCable::Lumped { params, .. } => params.length,
            SecondaryCable::SpringDamper { length, .. }
            | SecondaryCable::Inextensible { length, .. } => *length,
        }
    }

    /// The configuration name.
    pub fn name(&self) -> &'static str {
        match self {
            SecondaryCable::Lumped { .. } => Self::NAMES[0],
            SecondaryCable::SpringDamper { .. } => Self::NAMES[1],
            SecondaryCable::Inextensible { .. } => Self::NAMES[2],
        }
    }
}

/// A scenario's tow: the ship, its cables, the depressor and which vehicle is the towfish.
#[derive(Clone, Debug, PartialEq)]
pub struct TowSpec {
    /// Index of the towfish among the scenario's vehicles (a marine vehicle).
    pub towfish: usize,
    /// Depth at which the towfish is held (m, > 0).
    pub depth: f64,
    /// The ship's route.
    pub route: Route,
    /// The primary cable, ship to depressor.
    pub primary: CableParams,
    /// Its segments.
    pub primary_segments: usize,
    /// The depressor at the primary cable's lower end.
    pub depressor: EndBody,
    /// The depressor's initial position (m, z down).
    pub depressor_start: Vector3<f64>,
    /// The secondary cable, depressor to towfish.
    pub secondary: SecondaryCable,
    /// Simulated time (s) for which the cables settle before the run, ship and towfish held
    /// at their starting points (default 60 s).
    pub settle: f64,
    /// Fraction of the secondary cable's horizontal reach the `tether` task keeps the towfish
    /// within (default 0.95).
    pub reach_fraction: f64,
}

/// What the planner sees of the tow: the towfish must stay within `reach` (m) of the
/// depressor's horizontal position `anchor` (m), which moves at `velocity` (m/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tether {
    /// The towfish's vehicle index.
    pub vehicle: usize,
    /// The depressor's horizontal position (m).
    pub anchor: Vector2<f64>,
    /// Its horizontal velocity (m/s).
    pub velocity: Vector2<f64>,
    /// The horizontal distance allowed (m).
    pub reach: f64,
}

/// The secondary cable at run time.
#[derive(Clone, Debug)]
enum Secondary {
    Lumped(Box<LumpedCable>),
    Spring {
        length: f64,
        stiffness: f64,
        damping: f64,
        tension: f64,
    },
    Inextensible {
        length: f64,
        drag: f64,
        tension: f64,
    },
}

/// The recorded tow, one entry per recorded step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TowRecording {
    /// Recorded times (s).
    pub times: Vec<f64>,
    /// Ship positions (m).
    pub ship: Vec<Vector2<f64>>,
    /// Depressor positions (m, z down).
    pub depressor: Vec<Vector3<f64>>,
    /// Tensions (N): primary at the ship, primary at the depressor, secondary at the
    /// depressor, secondary at the towfish.
    pub tensions: Vec<[f64; 4]>,
    /// The cable's horizontal force on the towfish (N).
    pub force: Vec<Vector2<f64>>,
    /// Node positions of the primary then the secondary cable (m, z down), row-major:
    /// `nodes[k * nodes_per_record ..]` at `times[k]` (empty for a secondary without nodes).
    pub nodes: Vec<Vector3<f64>>,
    /// Nodes per record: primary segments + 1, plus secondary segments + 1 when lumped (else
    /// its two ends).
    pub nodes_per_record: usize,
    /// Nodes of the primary cable in each record.
    pub primary_nodes: usize,
}

/// The tow in `summary.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TowSummary {
    /// The secondary cable's model (`"lumped"`, `"spring"`, `"inextensible"`).
    pub secondary_model: &'static str,
    /// Largest and mean tension at the ship (N).
    pub ship_tension_max_n: f64,
    /// Mean tension at the ship (N).
    pub ship_tension_mean_n: f64,
    /// Largest tension at the towfish (N).
    pub towfish_tension_max_n: f64,
    /// Mean tension at the towfish (N).
    pub towfish_tension_mean_n: f64,
    /// The towfish's velocity tracking error |v_desired − v| (m/s): root mean square.
    pub towfish_tracking_rms_m_s: f64,
    /// Its largest value (m/s).
    pub towfish_tracking_max_m_s: f64,
    /// Steps at which the towfish was at or beyond the tether's reach.
    pub tether_reached_steps: u64,
    /// Largest horizontal distance of the towfish from the depressor over the secondary
    /// cable's horizontal length (dimensionless; above 1 a stretched cable).
    pub max_reach_ratio: f64,
    /// The most sub-steps a step of the cables took, the settling's included (1: none; see
    /// [`MAX_SEGMENT_TURN`]).
    pub max_cable_substeps: usize,
    /// The secondary cable's length L (m).
    pub secondary_length_m: f64,
    /// The smallest horizontal length the secondary could span over the run,
    /// √(L² − Δz²) for the depth Δz between the depressor and the towfish (m; the tether's
    /// reach is [`TowSpec::reach_fraction`] of it). Below [`TAUT_HORIZONTAL_FRACTION`]·L the
    /// cable hangs nearly vertical and nearly taut between them: the towfish's depth is held
    /// by its own controller, so the cable's tension is then that of a cable stretched
    /// between two fixed depths (the CLI warns).
    pub min_secondary_horizontal_m: f64,
}

/// A secondary cable whose horizontal length falls below this fraction of its length
/// (default 0.2, dimensionless: a depth difference above 0.98·L) counts as hanging taut and
/// vertical ([`TowSummary::min_secondary_horizontal_m`]): `towfleet run` warns. Found: the
/// shipped `configs/tow/ship-turn.toml` with `tow.depth` 15.2 m instead of 28 m (the towfish
/// 14.8 m above a depressor at 30 m, on a 15 m secondary) ran with 1.2 kN at the towfish,
/// unwarned.
pub const TAUT_HORIZONTAL_FRACTION: f64 = 0.2;

/// Most steps of the cables' settling before a run (100,000): a longer `settle` is cut there
/// (at the largest settling step, 0.1 s, that is 10,000 s).
pub const MAX_SETTLE_STEPS: usize = 100_000;

/// The tow at run time.
#[derive(Clone, Debug)]
pub struct Tow {
    spec: TowSpec,
    primary: LumpedCable,
    secondary: Secondary,
    ship: (Vector2<f64>, Vector2<f64>),
    /// The secondary cable's pull on the depressor at the end of the last step (N).
    depressor_load: Vector3<f64>,
    /// The cable's horizontal force on the towfish (N).
    force: Vector2<f64>,
    recording: TowRecording,
    // Statistics.
    steps: u64,
    ship_max: f64,
    ship_sum: f64,
    fish_max: f64,
    fish_sum: f64,
    track_sum2: f64,
    track_max: f64,
    reached: u64,
    reach_ratio: f64,
    /// The smallest [`horizontal_length`](Self::horizontal_length) of the run's steps (m; ∞
    /// before the first).
    min_horizontal: f64,
    // Sub-stepping of the cables (see `Tow::cables`).
    /// The cables before the step being tried, to take it again shorter.
    saved: (LumpedCable, Option<LumpedCable>),
    /// The towfish's end of the secondary at the end of the last step (position m, velocity
    /// m/s), where the next step's interpolation starts.
    fish_end: (Vector3<f64>, Vector3<f64>),
    /// The sub-steps the last step took (its successor starts from half of them).
    substeps: usize,
    /// The most sub-steps any step took (the settling's included).
    substeps_max: usize,
}

/// Largest angle (rad, default 0.1) a cable segment may turn through in one sub-step of
/// [`Tow::step`]: each sub-step of the cables is linearly implicit with the segments'
/// directions held ([`LumpedCable::step`]), which is exact for the axial stiffness, however
/// stiff, but not for a segment that swings through a large angle within it. A step whose
/// segments turned further is taken again in twice as many sub-steps (up to
/// [`MAX_CABLE_SUBSTEPS`]). Measured on `configs/tow/ship-turn.toml`: its shipped cables take
/// at most 8 sub-steps (in the settle, whose steps are 4·dt); with the secondary cut into 80 to
/// 200 segments and no sub-steps, the settle diverged (docs/tow.md).
pub const MAX_SEGMENT_TURN: f64 = 0.1;

/// Most sub-steps of one cable step (default 64): a step that still turns a segment beyond
/// [`MAX_SEGMENT_TURN`] at 64 keeps that, and the summary's `max_cable_substeps` shows it.
pub const MAX_CABLE_SUBSTEPS: usize = 64;

fn invalid(field: &str, value: f64, reason: &'static str) -> SimError {
    SimError::InvalidValue {
        field: field.to_string(),
        value,
        reason,
    }
}

impl Tow {
    /// The tow at t = 0 with the towfish at `towfish` (m), its cables laid straight and
    /// settled for [`TowSpec::settle`] seconds with steps of `dt` (s). `records` is the number
    /// of records to reserve room for.
    pub fn new(
        spec: &TowSpec,
        towfish: Vector2<f64>,
        dt: f64,
        records: usize,
    ) -> Result<Self, SimError> {
        let vehicle_err = |e: towfleet_dynamics::DynamicsError| SimError::Vehicle {
            vehicle: "tow".into(),
            field: "tow".into(),
            source: e,
        };
        let (ship, _) = spec.route.state_at(0.0);
        let ship3 = Vector3::new(ship.x, ship.y, 0.0);
        let fish3 = Vector3::new(towfish.x, towfish.y, spec.depth);
        let primary = LumpedCable::new(
            spec.primary,
            spec.primary_segments,
            ship3,
            spec.depressor_start,
            LowerEnd::Free(spec.depressor),
        )
        .map_err(vehicle_err)?;
        let secondary = match &spec.secondary {
            SecondaryCable::Lumped { params, segments } => Secondary::Lumped(Box::new(
                LumpedCable::new(
                    *params,
                    *segments,
                    spec.depressor_start,
                    fish3,
                    LowerEnd::Held,
                )
                .map_err(vehicle_err)?,
            )),
            SecondaryCable::SpringDamper {
                length,
                stiffness,
                damping,
            } => Secondary::Spring {
                length: *length,
                stiffness: *stiffness,
                damping: *damping,
                tension: 0.0,
            },
            SecondaryCable::Inextensible {
                length,
                diameter,
                normal_drag,
                water_density,
            } => Secondary::Inextensible {
                length: *length,
                // ½ρ C_n d L, half on each end.
                drag: 0.25 * water_density * normal_drag * diameter * length,
                tension: 0.0,
            },
        };
        if !(spec.depth.is_finite() && spec.depth > 0.0) {
            return Err(invalid(
                "tow.depth",
                spec.depth,
                "must be a finite number > 0",
            ));
        }
        let primary_nodes = spec.primary_segments + 1;
        let nodes_per_record = primary_nodes
            + match &spec.secondary {
                SecondaryCable::Lumped { segments, .. } => segments + 1,
                _ => 2,
            };
        let recording = TowRecording {
            times: Vec::with_capacity(records),
            ship: Vec::with_capacity(records),
            depressor: Vec::with_capacity(records),
            tensions: Vec::with_capacity(records),
            force: Vec::with_capacity(records),
            nodes: Vec::with_capacity(records * nodes_per_record),
            nodes_per_record,
            primary_nodes,
        };
        let saved = (
            primary.clone(),
            match &secondary {
                Secondary::Lumped(c) => Some((**c).clone()),
                _ => None,
            },
        );
        let mut tow = Self {
            spec: spec.clone(),
            primary,
            secondary,
            ship: (ship, Vector2::zeros()),
            depressor_load: Vector3::zeros(),
            force: Vector2::zeros(),
            recording,
            steps: 0,
            ship_max: 0.0,
            ship_sum: 0.0,
            fish_max: 0.0,
            fish_sum: 0.0,
            track_sum2: 0.0,
            track_max: 0.0,
            reached: 0,
            reach_ratio: 0.0,
            min_horizontal: f64::INFINITY,
            saved,
            fish_end: (fish3, Vector3::zeros()),
            substeps: 1,
            substeps_max: 0,
        };
        // Settle: ship and towfish held, the cables find their hanging shape. Larger steps
        // than the run's (the implicit step damps what it does not resolve), at most 0.1 s.
        let h = (4.0 * dt).min(0.1).max(dt);
        let settle_steps = ((spec.settle / h).ceil() as usize).min(MAX_SETTLE_STEPS);
        for _ in 0..settle_steps {
            tow.cables(h, towfish, Vector2::zeros(), Vector2::zeros());
        }
        // The secondary must reach the towfish's depth from the depressor: else the tether's
        // reach √(L² − Δz²) is none, and the cable hauls the towfish (or hangs on it).
        let n = tow.primary.segments();
        let depressor_depth = tow.primary.nodes()[n].z;
        let length = spec.secondary.length();
        if (spec.depth - depressor_depth).abs() >= length || !depressor_depth.is_finite() {
            return Err(SimError::TowOutOfReach {
                depth: spec.depth,
                depressor_depth,
                length,
            });
        }
        Ok(tow)
    }

    /// The spec.
    pub fn spec(&self) -> &TowSpec {
        &self.spec
    }

    /// Steps the cables by `h` (s), the ship where `self.ship` says, the towfish at `fish`
    /// (m) moving at `fish_velocity` (m/s), in `current` (m/s); updates the force on the
    /// towfish and the depressor's load. Returns the towfish's position correction (m) and
    /// velocity correction (m/s) that an inextensible secondary cable imposes (zero else).
    ///
    /// In sub-steps: the ends (ship and towfish) move linearly from where the last step left
    /// them, and the depressor's load follows each sub-step. A step is taken in the sub-steps
    /// its predecessor needed, halved, and again in twice as many while a segment turned
    /// beyond [`MAX_SEGMENT_TURN`] in a sub-step (up to [`MAX_CABLE_SUBSTEPS`]). The choice
    /// depends on the state alone, so runs stay deterministic.
    fn cables(
        &mut self,
        h: f64,
        fish: Vector2<f64>,
        fish_velocity: Vector2<f64>,
        current: Vector2<f64>,
    ) -> (Vector2<f64>, Vector2<f64>) {
        let (ship, ship_v) = self.ship;
        let water = Vector3::new(current.x, current.y, 0.0);
        let ship_end = (
            Vector3::new(ship.x, ship.y, 0.0),
            Vector3::new(ship_v.x, ship_v.y, 0.0),
        );
        let ship_start = (self.primary.nodes()[0], self.primary.velocities()[0]);
        let fish_end = (
            Vector3::new(fish.x, fish.y, self.spec.depth),
            Vector3::new(fish_velocity.x, fish_velocity.y, 0.0),
        );
        let fish_start = self.fish_end;
        let (load, force) = (self.depressor_load, self.force);
        let lerp = |a: (Vector3<f64>, Vector3<f64>), b: (Vector3<f64>, Vector3<f64>), t: f64| {
            if t >= 1.0 {
                b
            } else {
                (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t)
            }
        };
        self.save();
        let mut k = (self.substeps / 2).max(1);
        let correction = loop {
            let mut correction = (Vector2::zeros(), Vector2::zeros());
            let mut turn = 0.0f64;
            for s in 1..=k {
                let t = s as f64 / k as f64;
                let top = lerp(ship_start, ship_end, t);
                let bottom = lerp(fish_start, fish_end, t);
                correction = self.cables_once(h / k as f64, top, bottom, water);
                turn = turn.max(self.last_turn());
            }
            if turn <= MAX_SEGMENT_TURN || k >= MAX_CABLE_SUBSTEPS {
                break correction;
            }
            self.restore();
            self.depressor_load = load;
            self.force = force;
            k = (2 * k).min(MAX_CABLE_SUBSTEPS);
        };
        self.substeps = k;
        self.substeps_max = self.substeps_max.max(k);
        self.fish_end = fish_end;
        correction
    }

    /// The largest segment turn of the cables' last sub-step (rad; 0 for a secondary that is
    /// not a lumped cable).
    fn last_turn(&self) -> f64 {
        let secondary = match &self.secondary {
            Secondary::Lumped(c) => c.last_turn(),
            _ => 0.0,
        };
        self.primary.last_turn().max(secondary)
    }

    /// Keeps the cables' state, to take the step again.
    fn save(&mut self) {
        self.saved.0.restore_from(&self.primary);
        if let (Secondary::Lumped(c), Some(saved)) = (&self.secondary, &mut self.saved.1) {
            saved.restore_from(c);
        }
    }

    /// Goes back to the state [`save`](Self::save) kept.
    fn restore(&mut self) {
        self.primary.restore_from(&self.saved.0);
        if let (Secondary::Lumped(c), Some(saved)) = (&mut self.secondary, &self.saved.1) {
            c.restore_from(saved);
        }
    }

    /// One sub-step of [`cables`](Self::cables), by `h` (s), with the ship at `top` and the
    /// towfish at `bottom` (position m, velocity m/s) at its end.
    fn cables_once(
        &mut self,
        h: f64,
        top: (Vector3<f64>, Vector3<f64>),
        bottom: (Vector3<f64>, Vector3<f64>),
        water: Vector3<f64>,
    ) -> (Vector2<f64>, Vector2<f64>) {
        let top = EndState {
            position: top.0,
            velocity: top.1,
        };
        self.primary.step(h, top, top, water, self.depressor_load);
        let n = self.primary.segments();
        let dep = EndState {
            position: self.primary.nodes()[n],
            velocity: self.primary.velocities()[n],
        };
        let (fish3, fish_v3) = bottom;
        let fish = fish3.xy();
        let fish_velocity = fish_v3.xy();
        let mut correction = (Vector2::zeros(), Vector2::zeros());
        let (on_depressor, on_fish) = match &mut self.secondary {
            Secondary::Lumped(c) => {
                let bottom = EndState {
                    position: fish3,
                    velocity: fish_v3,
                };
                c.step(h, dep, bottom, water, Vector3::zeros());
                (c.top_force(), c.bottom_force())
            }
            Secondary::Spring {
                length,
                stiffness,
                damping,
                tension,
            } => {
                let d = fish3 - dep.position;
                let dist = d.norm();
                let (t, e) = if dist > *length && dist > 0.0 {
                    let e = d / dist;
                    let rate = e.dot(&(fish_v3 - dep.velocity));
                    (
                        (*stiffness * (dist - *length) + *damping * rate).max(0.0),
                        e,
                    )
                } else {
                    (0.0, Vector3::zeros())
                };
                *tension = t;
                (e * t, -e * t)
            }
            Secondary::Inextensible {
                length,
                drag,
                tension,
            } => {
                let dz = self.spec.depth - dep.position.z;
                let reach = (length.powi(2) - dz * dz).max(0.0).sqrt();
                let anchor = dep.position.xy();
                let d = fish - anchor;
                let dist = d.norm();
                let chord = fish3 - dep.position;
                let e3 = if chord.norm() > 0.0 {
                    chord / chord.norm()
                } else {
                    Vector3::zeros()
                };
                // The straight cable's mean relative velocity; its normal part's drag, half
                // on each end.
                let vr = water - 0.5 * (fish_v3 + dep.velocity);
                let vn = vr - e3 * vr.dot(&e3);
                let drag_force = vn * (*drag * vn.norm());
                if dist > reach && dist > 0.0 {
                    let n2 = d / dist;
                    let outward = n2.dot(&(fish_velocity - dep.velocity.xy())).max(0.0);
                    correction = (anchor + n2 * reach - fish, -n2 * outward);
                }
                // The constraint's pull (the tension the engine measured at the last step)
                // acts on the depressor along the chord; on the towfish it is the projection,
                // so only the drag is a force there.
                (drag_force + e3 * *tension, drag_force)
            }
        };
        self.depressor_load = on_depressor;
        self.force = on_fish.xy();
        correction
    }

    /// One run step: the ship to time `t` (s, the end of the step), the cables by `dt` (s)
    /// with the towfish at `fish` moving at `fish_velocity`, in `current`. Returns the position
    /// and velocity correction an inextensible cable imposes on the towfish (zero else).
    pub fn step(
        &mut self,
        t: f64,
        dt: f64,
        fish: Vector2<f64>,
        fish_velocity: Vector2<f64>,
        current: Vector2<f64>,
    ) -> (Vector2<f64>, Vector2<f64>) {
        self.ship = self.spec.route.state_at(t);
        let c = self.cables(dt, fish, fish_velocity, current);
        let (ship_t, _, _, fish_t) = self.tensions();
        self.steps += 1;
        self.ship_max = self.ship_max.max(ship_t);
        self.ship_sum += ship_t;
        self.fish_max = self.fish_max.max(fish_t);
        self.fish_sum += fish_t;
        let tether = self.tether(self.spec.towfish);
        let horizontal = self.horizontal_length();
        if horizontal < self.min_horizontal {
            self.min_horizontal = horizontal;
        }
        let dist = (fish + c.0 - tether.anchor).norm();
        if horizontal > 0.0 {
            self.reach_ratio = self.reach_ratio.max(dist / horizontal);
        }
        if dist >= tether.reach {
            self.reached += 1;
        }
        c
    }

    /// The tension (N) an inextensible secondary cable carried in the last step: the towfish's
    /// mass times the outward speed the constraint removed, over the step (set by the engine,
    /// which knows the mass). Ignored by the other models.
    pub fn set_constraint_tension(&mut self, t: f64) {
        if let Secondary::Inextensible { tension, .. } = &mut self.secondary {
            *tension = if t.is_finite() { t.max(0.0) } else { 0.0 };
        }
    }

    /// Folds in the towfish's velocity tracking error (m/s) of a step.
    pub fn track(&mut self, error: f64) {
        if error.is_finite() {
            self.track_sum2 += error * error;
            self.track_max = self.track_max.max(error);
        }
    }

    /// The cable's horizontal force on the towfish now (N).
    pub fn force(&self) -> Vector2<f64> {
        self.force
    }

    /// The tensions (N): primary at the ship and at the depressor, secondary at the depressor
    /// and at the towfish.
    pub fn tensions(&self) -> (f64, f64, f64, f64) {
        let (a, b) = (self.primary.top_tension(), self.primary.bottom_tension());
        let (c, d) = match &self.secondary {
            Secondary::Lumped(c) => (c.top_tension(), c.bottom_tension()),
            Secondary::Spring { tension, .. } | Secondary::Inextensible { tension, .. } => {
                (*tension, *tension)
            }
        };
        (a, b, c, d)
    }

    /// The secondary cable's horizontal length at the towfish's depth below the depressor (m).
    fn horizontal_length(&self) -> f64 {
        let n = self.primary.segments();
        let dz = self.spec.depth - self.primary.nodes()[n].z;
        (self.spec.secondary.length().powi(2) - dz * dz)
            .max(0.0)
            .sqrt()
    }

    /// What the planner sees: the towfish `vehicle` within [`TowSpec::reach_fraction`] of the
    /// secondary cable's horizontal length of the depressor.
    pub fn tether(&self, vehicle: usize) -> Tether {
        let n = self.primary.segments();
        let dep = self.primary.nodes()[n];
        let v = self.primary.velocities()[n];
        Tether {
            vehicle,
            anchor: dep.xy(),
            velocity: v.xy(),
            reach: self.spec.reach_fraction * self.horizontal_length(),
        }
    }

    /// Records the tow at time `t` (s).
    pub fn record(&mut self, t: f64) {
        let (a, b, c, d) = self.tensions();
        let r = &mut self.recording;
        r.times.push(t);
        r.ship.push(self.ship.0);
        let n = self.primary.segments();
        r.depressor.push(self.primary.nodes()[n]);
        r.tensions.push([a, b, c, d]);
        r.force.push(self.force);
        r.nodes.extend_from_slice(self.primary.nodes());
        match &self.secondary {
            Secondary::Lumped(c) => r.nodes.extend_from_slice(c.nodes()),
            _ => {
                r.nodes.push(self.primary.nodes()[n]);
                // The towfish end is not known here: the caller's last position.
                r.nodes.push(self.primary.nodes()[n]);
            }
        }
    }

    /// Sets the last recorded secondary end (the towfish, m) for secondaries without nodes.
    pub fn record_towfish(&mut self, fish: Vector2<f64>) {
        if matches!(self.secondary, Secondary::Lumped(_)) {
            return;
        }
        if let Some(last) = self.recording.nodes.last_mut() {
            *last = Vector3::new(fish.x, fish.y, self.spec.depth);
        }
    }

    /// Whether the cables' states are finite.
    pub fn is_finite(&self) -> bool {
        self.primary.is_finite()
            && match &self.secondary {
                Secondary::Lumped(c) => c.is_finite(),
                _ => true,
            }
    }

    /// The recording and the summary, at the end of the run.
    pub fn finish(self) -> (TowRecording, TowSummary) {
        let steps = self.steps.max(1) as f64;
        let summary = TowSummary {
            secondary_model: self.spec.secondary.name(),
            ship_tension_max_n: self.ship_max,
            ship_tension_mean_n: self.ship_sum / steps,
            towfish_tension_max_n: self.fish_max,
            towfish_tension_mean_n: self.fish_sum / steps,
            towfish_tracking_rms_m_s: (self.track_sum2 / steps).sqrt(),
            towfish_tracking_max_m_s: self.track_max,
            tether_reached_steps: self.reached,
            max_reach_ratio: self.reach_ratio,
            max_cable_substeps: self.substeps_max,
            secondary_length_m: self.spec.secondary.length(),
            min_secondary_horizontal_m: if self.min_horizontal.is_finite() {
                self.min_horizontal
            } else {
                self.horizontal_length()
            },
        };
        (self.recording, summary)
    }
}
