//! TOML configuration: the file format of `docs/config.md`, parsed with serde into raw structs
//! (`deny_unknown_fields`) and converted into a validated [`Scenario`].
//!
//! Every error names the file, the line and the field: syntax and type errors come with the
//! parser's span; semantic errors (a negative radius, a vehicle inside an obstacle, an
//! infeasible formation) are located by walking the document's spans along the field path.

use std::path::Path;

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;
use towfleet_dynamics::{
    Current, GaussMarkovCurrent, GuidanceParams, Integrator, KinematicParams, MarineParams, Preset,
    VehicleModel, VehicleState,
};
use towfleet_graph::Graph;
use towfleet_task::{Method, PassingSide};

use crate::SimError;
use crate::record::Role;
use crate::scenario::{
    Anchoring, Avoidance, FormationKind, FormationSpec, Mission, Numerics, Obstacle, Scenario,
    VehicleSpec,
};

/// Why a configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown field, a wrong type or a missing value.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The file (or `<embedded>`).
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message (names the field).
        message: String,
    },
    /// The values parse but do not make a runnable scenario.
    #[error("{file}:{line}: {field}: {source}")]
    Invalid {
        /// The file.
        file: String,
        /// 1-based line of the offending field (or of its nearest enclosing table).
        line: usize,
        /// Field path, e.g. `obstacles[1].radius`.
        field: String,
        /// What is wrong (boxed: it keeps `Result<Scenario, ConfigError>` small).
        source: Box<SimError>,
    },
}

impl ConfigError {
    /// The 1-based line the error points at, if any.
    pub fn line(&self) -> Option<usize> {
        match self {
            ConfigError::Io { .. } => None,
            ConfigError::Parse { line, .. } | ConfigError::Invalid { line, .. } => Some(*line),
        }
    }
}

fn d_dt() -> f64 {
    0.01
}
fn d_duration() -> f64 {
    60.0
}
fn d_one() -> f64 {
    1.0
}
fn d_one_usize() -> usize {
    1
}
fn d_true() -> bool {
    true
}
fn d_stall_time() -> f64 {
    10.0
}
fn d_stall_progress() -> f64 {
    0.05
}
fn d_target_tolerance() -> f64 {
    0.1
}
fn d_formed() -> f64 {
    0.05
}
fn d_band() -> f64 {
    1.0
}
fn d_tie() -> f64 {
    0.1
}
fn d_margin() -> f64 {
    0.1
}

/// `[simulation]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    #[serde(default = "d_dt")]
    dt: f64,
    #[serde(default = "d_duration")]
    duration: f64,
    #[serde(default)]
    integrator: RawIntegrator,
    #[serde(default = "d_one_usize")]
    record_every: usize,
    #[serde(default = "d_stall_time")]
    stall_time: f64,
    #[serde(default = "d_stall_progress")]
    stall_progress: f64,
    #[serde(default)]
    threads: usize,
}

impl Default for RawSimulation {
    fn default() -> Self {
        Self {
            dt: d_dt(),
            duration: d_duration(),
            integrator: RawIntegrator::Rk4,
            record_every: 1,
            stall_time: d_stall_time(),
            stall_progress: d_stall_progress(),
            threads: 0,
        }
    }
}

#[derive(Debug, Default, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RawIntegrator {
    #[default]
    Rk4,
    Euler,
}

/// `[mission]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMission {
    target: Option<[f64; 2]>,
    #[serde(default = "d_one")]
    speed: f64,
    #[serde(default = "d_one")]
    target_gain: f64,
    #[serde(default = "d_target_tolerance")]
    target_tolerance: f64,
    #[serde(default = "d_true")]
    stop_at_target: bool,
    #[serde(default = "d_true")]
    form_first: bool,
    #[serde(default = "d_formed")]
    formed_threshold: f64,
}

impl Default for RawMission {
    fn default() -> Self {
        Self {
            target: None,
            speed: 1.0,
            target_gain: 1.0,
            target_tolerance: d_target_tolerance(),
            stop_at_target: true,
            form_first: true,
            formed_threshold: d_formed(),
        }
    }
}

#[derive(Debug, Default, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RawFormationKind {
    #[default]
    Displacement,
    Distance,
}

#[derive(Debug, Default, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RawAnchoring {
    #[default]
    Anchored,
    Shape,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RawGraph {
    Complete,
    Ring,
    MinimallyRigid,
}

/// `[formation]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFormation {
    #[serde(default)]
    kind: RawFormationKind,
    #[serde(default)]
    anchoring: RawAnchoring,
    #[serde(default = "d_one")]
    gain: f64,
    positions: Vec<[f64; 2]>,
    links: Option<Vec<[String; 2]>>,
    incidence: Option<Vec<Vec<i32>>>,
    graph: Option<RawGraph>,
}

#[derive(Debug, Default, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RawMethod {
    #[default]
    Nsb,
    NsbNested,
    WeightedSum,
    Layered,
}

#[derive(Debug, Default, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RawSide {
    #[default]
    CounterClockwise,
    Clockwise,
}

/// `[avoidance]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAvoidance {
    #[serde(default)]
    method: RawMethod,
    #[serde(default = "d_band")]
    activation_band: f64,
    #[serde(default = "d_one")]
    gain: f64,
    #[serde(default)]
    separation: f64,
    #[serde(default = "d_tie")]
    tie_break_ratio: f64,
    #[serde(default)]
    passing_side: RawSide,
}

impl Default for RawAvoidance {
    fn default() -> Self {
        Self {
            method: RawMethod::Nsb,
            activation_band: d_band(),
            gain: 1.0,
            separation: 0.0,
            tie_break_ratio: d_tie(),
            passing_side: RawSide::CounterClockwise,
        }
    }
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "kebab-case")]
enum RawCurrentKind {
    None,
    Constant,
    GaussMarkov,
}

/// `[current]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCurrent {
    kind: RawCurrentKind,
    #[serde(default)]
    velocity: [f64; 2],
    #[serde(default = "d_duration")]
    time_constant: f64,
    #[serde(default)]
    sigma: f64,
    #[serde(default = "d_one")]
    speed_max: f64,
    #[serde(default)]
    seed: u64,
}

#[derive(Debug, Default, Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum RawRole {
    Leader,
    #[default]
    Follower,
}

#[derive(Debug, Default, Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum RawModel {
    #[default]
    Marine,
    Kinematic,
}

/// Overrides of a preset's parameters (`params = { m11 = 30.0 }`).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParams {
    m11: Option<f64>,
    m22: Option<f64>,
    m33: Option<f64>,
    d11: Option<f64>,
    d22: Option<f64>,
    d33: Option<f64>,
    d_uu: Option<f64>,
    d_vv: Option<f64>,
    d_rr: Option<f64>,
    u_max: Option<f64>,
    v_max: Option<f64>,
    r_max: Option<f64>,
    tau_u_max: Option<f64>,
    tau_r_max: Option<f64>,
}

/// The preset of a marine vehicle that names none.
const DEFAULT_PRESET: &str = "paper_default";

impl RawParams {
    /// True when any override is given.
    fn any(&self) -> bool {
        [
            self.m11,
            self.m22,
            self.m33,
            self.d11,
            self.d22,
            self.d33,
            self.d_uu,
            self.d_vv,
            self.d_rr,
            self.u_max,
            self.v_max,
            self.r_max,
            self.tau_u_max,
            self.tau_r_max,
        ]
        .iter()
        .any(Option::is_some)
    }
}

/// `[[vehicles]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    name: String,
    #[serde(default)]
    role: RawRole,
    #[serde(default)]
    model: RawModel,
    preset: Option<String>,
    #[serde(default)]
    params: RawParams,
    speed_max: Option<f64>,
    initial: [f64; 3],
    #[serde(default)]
    velocity: [f64; 3],
}

/// `[[obstacles]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    centre: [f64; 2],
    radius: f64,
    safety_distance: Option<f64>,
    margin: Option<f64>,
}

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    #[serde(default)]
    #[allow(
        dead_code,
        reason = "documentation field, kept so that files may carry it"
    )]
    description: String,
    #[serde(default)]
    simulation: RawSimulation,
    #[serde(default)]
    mission: RawMission,
    formation: Option<RawFormation>,
    #[serde(default)]
    avoidance: RawAvoidance,
    current: Option<RawCurrent>,
    vehicles: Vec<RawVehicle>,
    #[serde(default)]
    obstacles: Vec<RawObstacle>,
}

/// Loads and validates a scenario file.
pub fn load_file(path: &Path) -> Result<Scenario, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: file.clone(),
        source,
    })?;
    load_str(&text, &file)
}

/// Parses and validates scenario `text`; `origin` names it in errors (a path or `<embedded>`).
pub fn load_str(text: &str, origin: &str) -> Result<Scenario, ConfigError> {
    let raw: RawScenario = toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        let mut message = e.message().trim().to_string();
        // serde's type and length messages do not name the key: add it from the line.
        if let Some(key) = text
            .lines()
            .nth(line - 1)
            .and_then(|l| l.split_once('='))
            .map(|(k, _)| k.trim())
            && !key.is_empty()
            && !key.starts_with('[')
            && !message.contains(&format!("`{key}`"))
        {
            message.push_str(&format!(" (key `{key}`)"));
        }
        ConfigError::Parse {
            file: origin.to_string(),
            line,
            column,
            message,
        }
    })?;
    let names: Vec<String> = raw.vehicles.iter().map(|v| v.name.clone()).collect();
    let graph_key = match &raw.formation {
        Some(f) if f.links.is_some() => "formation.links",
        Some(f) if f.incidence.is_some() => "formation.incidence",
        Some(f) if f.graph.is_some() => "formation.graph",
        _ => "formation",
    };
    let invalid = |source: SimError| {
        let field = field_of(&source, &names, graph_key);
        let line = locate(text, &field);
        ConfigError::Invalid {
            file: origin.to_string(),
            line,
            field,
            source: Box::new(source),
        }
    };
    let scenario = build(raw).map_err(invalid)?;
    scenario.validate().map_err(invalid)?;
    Ok(scenario)
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The field path a semantic error concerns.
fn field_of(err: &SimError, names: &[String], graph_key: &str) -> String {
    let idx = |name: &str| names.iter().position(|n| n == name);
    match err {
        SimError::InvalidValue { field, .. } | SimError::UnknownVehicle { field, .. } => {
            field.clone()
        }
        SimError::Vehicle { vehicle, source } => {
            let base = idx(vehicle).map_or("vehicles".to_string(), |i| format!("vehicles[{i}]"));
            match source {
                towfleet_dynamics::DynamicsError::InvalidParameter { field, .. } => {
                    let leaf = field.rsplit('.').next().unwrap_or(field);
                    match leaf {
                        // The kinematic speed bound is a vehicle key, not a `params` key.
                        "speed_max" => format!("{base}.speed_max"),
                        "quadratic[0]" => format!("{base}.params.d_uu"),
                        "quadratic[1]" => format!("{base}.params.d_vv"),
                        "quadratic[2]" => format!("{base}.params.d_rr"),
                        _ => format!("{base}.params.{leaf}"),
                    }
                }
                towfleet_dynamics::DynamicsError::UnknownPreset { .. } => format!("{base}.preset"),
                _ => base,
            }
        }
        // The first repeat: the second vehicle with that name.
        SimError::DuplicateVehicle { name } => names
            .iter()
            .enumerate()
            .filter(|(_, n)| *n == name)
            .nth(1)
            .map_or("vehicles".into(), |(i, _)| format!("vehicles[{i}].name")),
        SimError::TooManyLeaders { names, .. } => names
            .split(", ")
            .nth(1)
            .and_then(idx)
            .map_or("vehicles".into(), |i| format!("vehicles[{i}].role")),
        SimError::StartsInsideObstacle { vehicle, .. } => {
            idx(vehicle).map_or("vehicles".into(), |i| format!("vehicles[{i}].initial"))
        }
        SimError::SamePosition { second, .. } => {
            idx(second).map_or("vehicles".into(), |i| format!("vehicles[{i}].initial"))
        }
        SimError::FormationSize { .. } => "formation.positions".into(),
        SimError::Graph(g) => match g {
            towfleet_graph::GraphError::NonFinite { what, index } if what.contains("position") => {
                format!("formation.positions[{index}]")
            }
            towfleet_graph::GraphError::LengthMismatch { .. } => "formation.positions".into(),
            _ => graph_key.to_string(),
        },
        _ => String::new(),
    }
}

/// The 1-based line of `field` (e.g. `vehicles[2].initial[0]`) in `text`, or of the deepest
/// part of the path that exists; 1 if nothing matches.
fn locate(text: &str, field: &str) -> usize {
    use toml::de::{DeTable, DeValue};
    let Ok(doc) = DeTable::parse(text) else {
        return 1;
    };
    let mut span = 0..0;
    let mut table: Option<&DeTable<'_>> = Some(doc.get_ref());
    let mut value: Option<&DeValue<'_>> = None;
    for part in field.split('.') {
        let (key, indices) = match part.find('[') {
            Some(b) => (&part[..b], &part[b..]),
            None => (part, ""),
        };
        let Some(t) = table.or(match value {
            Some(DeValue::Table(t)) => Some(t),
            _ => None,
        }) else {
            break;
        };
        let Some(v) = t.get(key) else { break };
        span = v.span();
        value = Some(v.get_ref());
        table = None;
        for idx in indices.split(']').filter(|s| !s.is_empty()) {
            let Ok(i) = idx.trim_start_matches('[').parse::<usize>() else {
                break;
            };
            match value {
                Some(DeValue::Array(a)) if i < a.len() => {
                    span = a[i].span();
                    value = Some(a[i].get_ref());
                }
                _ => break,
            }
        }
    }
    line_col(text, span.start).0
}

fn build(raw: RawScenario) -> Result<Scenario, SimError> {
    let names: Vec<&str> = raw.vehicles.iter().map(|v| v.name.as_str()).collect();
    // Duplicates first: a copy-pasted [[vehicles]] block would otherwise surface as a link to a
    // "missing" vehicle.
    let mut seen = std::collections::HashSet::with_capacity(names.len());
    for n in &names {
        if !seen.insert(*n) {
            return Err(SimError::DuplicateVehicle {
                name: (*n).to_string(),
            });
        }
    }
    let mut vehicles = Vec::with_capacity(raw.vehicles.len());
    for (i, v) in raw.vehicles.iter().enumerate() {
        let model = match v.model {
            RawModel::Kinematic => {
                if v.preset.is_some() {
                    return Err(SimError::InvalidValue {
                        field: format!("vehicles[{i}].preset"),
                        value: f64::NAN,
                        reason: "applies to marine vehicles; a kinematic one takes only speed_max",
                    });
                }
                if v.params.any() {
                    return Err(SimError::InvalidValue {
                        field: format!("vehicles[{i}].params"),
                        value: f64::NAN,
                        reason: "applies to marine vehicles; a kinematic one takes only speed_max",
                    });
                }
                let speed_max = v.speed_max.unwrap_or(1.0);
                VehicleModel::Kinematic(KinematicParams { speed_max })
            }
            RawModel::Marine => {
                if v.speed_max.is_some() {
                    return Err(SimError::InvalidValue {
                        field: format!("vehicles[{i}].speed_max"),
                        value: v.speed_max.unwrap_or(f64::NAN),
                        reason: "applies to kinematic vehicles; set params.u_max for a marine one",
                    });
                }
                let preset: Preset = v
                    .preset
                    .as_deref()
                    .unwrap_or(DEFAULT_PRESET)
                    .parse()
                    .map_err(|source| SimError::Vehicle {
                        vehicle: v.name.clone(),
                        source,
                    })?;
                let mut p = MarineParams::preset(preset);
                let o = &v.params;
                let set = |x: &mut f64, o: Option<f64>| {
                    if let Some(o) = o {
                        *x = o;
                    }
                };
                set(&mut p.m11, o.m11);
                set(&mut p.m22, o.m22);
                set(&mut p.m33, o.m33);
                set(&mut p.d11, o.d11);
                set(&mut p.d22, o.d22);
                set(&mut p.d33, o.d33);
                set(&mut p.quadratic[0], o.d_uu);
                set(&mut p.quadratic[1], o.d_vv);
                set(&mut p.quadratic[2], o.d_rr);
                set(&mut p.limits.u_max, o.u_max);
                set(&mut p.limits.v_max, o.v_max);
                set(&mut p.limits.r_max, o.r_max);
                set(&mut p.limits.tau_u_max, o.tau_u_max);
                set(&mut p.limits.tau_r_max, o.tau_r_max);
                VehicleModel::Marine {
                    params: p,
                    guidance: GuidanceParams::default(),
                }
            }
        };
        vehicles.push(VehicleSpec {
            name: v.name.clone(),
            role: if v.role == RawRole::Leader {
                Role::Leader
            } else {
                Role::Follower
            },
            model,
            initial: VehicleState {
                eta: Vector3::new(v.initial[0], v.initial[1], v.initial[2]),
                nu: Vector3::new(v.velocity[0], v.velocity[1], v.velocity[2]),
            },
        });
    }
    let formation = match raw.formation {
        None => None,
        Some(f) => {
            let n = vehicles.len();
            let positions: Vec<Vector2<f64>> = f
                .positions
                .iter()
                .map(|p| Vector2::new(p[0], p[1]))
                .collect();
            let given = [f.links.is_some(), f.incidence.is_some(), f.graph.is_some()]
                .iter()
                .filter(|&&b| b)
                .count();
            if given != 1 {
                return Err(SimError::InvalidValue {
                    field: "formation".into(),
                    value: given as f64,
                    reason: "give exactly one of `links`, `incidence` or `graph`",
                });
            }
            let graph = if let Some(links) = &f.links {
                let mut idx = Vec::with_capacity(links.len());
                for (k, [a, b]) in links.iter().enumerate() {
                    let find = |name: &str, end: usize| {
                        names.iter().position(|n| *n == name).ok_or_else(|| {
                            SimError::UnknownVehicle {
                                field: format!("formation.links[{k}][{end}]"),
                                name: name.to_string(),
                            }
                        })
                    };
                    idx.push((find(a, 0)?, find(b, 1)?));
                }
                Graph::from_links(n, &idx)?
            } else if let Some(rows) = &f.incidence {
                if rows.len() != n {
                    return Err(SimError::InvalidValue {
                        field: "formation.incidence".into(),
                        value: rows.len() as f64,
                        reason: "needs one row per vehicle",
                    });
                }
                Graph::from_incidence_rows(rows)?
            } else {
                match f.graph {
                    Some(RawGraph::Complete) => Graph::complete(n),
                    Some(RawGraph::Ring) => Graph::ring(n),
                    Some(RawGraph::MinimallyRigid) | None => Graph::minimally_rigid(&positions),
                }
            };
            Some(FormationSpec {
                graph,
                positions,
                kind: match f.kind {
                    RawFormationKind::Displacement => FormationKind::Displacement,
                    RawFormationKind::Distance => FormationKind::Distance,
                },
                anchoring: match f.anchoring {
                    RawAnchoring::Anchored => Anchoring::Anchored,
                    RawAnchoring::Shape => Anchoring::ShapeOnly,
                },
                gain: f.gain,
            })
        }
    };
    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (k, o) in raw.obstacles.iter().enumerate() {
        let safety = match (o.safety_distance, o.margin) {
            (Some(_), Some(m)) => {
                return Err(SimError::InvalidValue {
                    field: format!("obstacles[{k}].margin"),
                    value: m,
                    reason: "give either safety_distance or margin, not both",
                });
            }
            (Some(s), None) => s,
            (None, m) => {
                let m = m.unwrap_or_else(d_margin);
                if !(m.is_finite() && m >= 0.0) {
                    return Err(SimError::InvalidValue {
                        field: format!("obstacles[{k}].margin"),
                        value: m,
                        reason: "must be a finite number ≥ 0",
                    });
                }
                o.radius + m
            }
        };
        obstacles.push(Obstacle {
            centre: Vector2::new(o.centre[0], o.centre[1]),
            radius: o.radius,
            safety_distance: safety,
        });
    }
    let m = raw.mission;
    let a = raw.avoidance;
    let s = raw.simulation;
    let current = match raw.current {
        None => Current::None,
        Some(c) => match c.kind {
            RawCurrentKind::None => Current::None,
            RawCurrentKind::Constant => {
                for (i, x) in c.velocity.iter().enumerate() {
                    if !x.is_finite() {
                        return Err(SimError::InvalidValue {
                            field: format!("current.velocity[{i}]"),
                            value: *x,
                            reason: "must be finite",
                        });
                    }
                }
                Current::Constant(Vector2::new(c.velocity[0], c.velocity[1]))
            }
            RawCurrentKind::GaussMarkov => Current::GaussMarkov(
                GaussMarkovCurrent::new(
                    Vector2::new(c.velocity[0], c.velocity[1]),
                    c.time_constant,
                    c.sigma,
                    c.speed_max,
                    c.seed,
                )
                .map_err(|source| match source {
                    towfleet_dynamics::DynamicsError::InvalidParameter {
                        field,
                        value,
                        reason,
                    } => SimError::InvalidValue {
                        // The vehicle layer names the mean `mean.x/y`; the file calls it `velocity`.
                        field: match field.trim_start_matches("current.") {
                            "mean.x" => "current.velocity[0]".to_string(),
                            "mean.y" => "current.velocity[1]".to_string(),
                            leaf => format!("current.{leaf}"),
                        },
                        value,
                        reason,
                    },
                    other => SimError::InvalidValue {
                        field: format!("current ({other})"),
                        value: f64::NAN,
                        reason: "invalid",
                    },
                })?,
            ),
        },
    };
    Ok(Scenario {
        name: raw.name,
        vehicles,
        formation,
        obstacles,
        mission: Mission {
            target: m.target.map(|t| Vector2::new(t[0], t[1])),
            speed: m.speed,
            target_gain: m.target_gain,
            target_tolerance: m.target_tolerance,
            stop_at_target: m.stop_at_target,
            form_first: m.form_first,
            formed_threshold: m.formed_threshold,
        },
        avoidance: Avoidance {
            barrier: towfleet_task::BarrierParams {
                safety_distance: 0.0,
                activation_band: a.activation_band,
                gain: a.gain,
            },
            separation: a.separation,
            compose: towfleet_task::ComposeOptions {
                method: match a.method {
                    RawMethod::Nsb => Method::Exact,
                    RawMethod::NsbNested => Method::Nested,
                    RawMethod::WeightedSum => Method::WeightedSum,
                    RawMethod::Layered => Method::Layered,
                },
                tie_break_ratio: a.tie_break_ratio,
                passing_side: match a.passing_side {
                    RawSide::CounterClockwise => PassingSide::CounterClockwise,
                    RawSide::Clockwise => PassingSide::Clockwise,
                },
                ..towfleet_task::ComposeOptions::default()
            },
        },
        numerics: Numerics {
            dt: s.dt,
            duration: s.duration,
            integrator: match s.integrator {
                RawIntegrator::Rk4 => Integrator::Rk4,
                RawIntegrator::Euler => Integrator::Euler,
            },
            record_every: s.record_every,
            stall_time: s.stall_time,
            stall_progress: s.stall_progress,
            threads: s.threads,
        },
        current,
    })
}
