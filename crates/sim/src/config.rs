//! TOML configuration: the file format of `docs/config.md`, parsed with serde into raw structs
//! (`deny_unknown_fields`) and converted into a validated [`Scenario`].
//!
//! One source of truth: every default is the domain type's (`Mission::default()`, …; a field
//! left out of the file is `None` in the raw struct and takes it), and every enumerated name
//! parses through the domain type's own table (`Method::NAMES`, `Integrator::NAMES`, …), so an
//! unknown name lists the valid ones.
//!
//! Every error names the file, the line and the field: syntax and type errors come with the
//! parser's span; semantic errors carry their field path ([`SimError::field`]) from where they
//! are found, during the conversion or in [`Scenario::validate`], and the line is that of the
//! field (found by walking the document's spans along the path).

use std::io::Read;
use std::path::Path;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Deserializer};
use towfleet_dynamics::{
    Current, GaussMarkovCurrent, GuidanceParams, Integrator, KinematicParams, MarineParams, Preset,
    VehicleModel, VehicleState,
};
use towfleet_graph::{Graph, TargetKind};
use towfleet_task::geometry::{Polygon, Polyline, ShapeError};
use towfleet_task::{Method, PassingSide};

use crate::SimError;
use crate::record::Role;
use crate::registry::{Registry, TaskParams};
use crate::scenario::{
    Anchoring, Avoidance, DEFAULT_FORMATION_GAIN, DEFAULT_OBSTACLE_MARGIN, FormationSpec, Mission,
    Numerics, Obstacle, ObstacleMotion, ObstaclePath, PathError, Scenario, Shape, ShapeObstacle,
    VehicleSpec,
};
use crate::stack::{LevelSpec, StackSpec};
use crate::tow::TowSpec;

pub mod limits;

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
    /// The path is not a regular file (a directory, a FIFO, a device such as `/dev/zero`):
    /// found from its metadata, before it is opened.
    #[error("{file}: cannot read: not a regular file ({kind})")]
    NotAFile {
        /// The file.
        file: String,
        /// What it is instead, e.g. `a FIFO`.
        kind: &'static str,
    },
    /// The file (or text) is larger than [`limits::MAX_FILE_BYTES`].
    #[error(
        "{file}: cannot read: {size} bytes or more, above the {limit}-byte limit of a scenario file"
    )]
    TooLarge {
        /// The file.
        file: String,
        /// Its size as far as it was read (bytes).
        size: u64,
        /// The limit (bytes).
        limit: u64,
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
        /// The key path the parser's span falls on (e.g. `avoidance.gain`,
        /// `obstacles[0].radius`), when it falls on a key or a value ([`key_at`]).
        field: Option<String>,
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
            ConfigError::Io { .. }
            | ConfigError::NotAFile { .. }
            | ConfigError::TooLarge { .. } => None,
            ConfigError::Parse { line, .. } | ConfigError::Invalid { line, .. } => Some(*line),
        }
    }

    /// The field path the error concerns (`obstacles[1].radius`), if it names one: a
    /// semantic error's field, or the key a syntax or type error's span falls on.
    pub fn field(&self) -> Option<&str> {
        match self {
            ConfigError::Parse { field, .. } => field.as_deref(),
            ConfigError::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Names and exact-length arrays

/// An enumerated value named in the file through its domain type's table.
trait Named: Sized + 'static {
    const NAMES: &'static [&'static str];
    fn from_name(name: &str) -> Option<Self>;
}

macro_rules! named {
    ($($t:ty),*) => {$(
        impl Named for $t {
            const NAMES: &'static [&'static str] = <$t>::NAMES;
            fn from_name(name: &str) -> Option<Self> {
                <$t>::from_name(name)
            }
        }
    )*};
}
named!(Method, PassingSide, Integrator, TargetKind, Anchoring, Role);

/// The vehicle models by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ModelKind {
    Marine,
    Kinematic,
}

impl Named for ModelKind {
    const NAMES: &'static [&'static str] = &["marine", "kinematic"];
    fn from_name(name: &str) -> Option<Self> {
        match name {
            "marine" => Some(ModelKind::Marine),
            "kinematic" => Some(ModelKind::Kinematic),
            _ => None,
        }
    }
}

/// The generated graphs by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum GraphKind {
    Complete,
    Ring,
    MinimallyRigid,
}

impl Named for GraphKind {
    const NAMES: &'static [&'static str] = &["complete", "ring", "minimally-rigid"];
    fn from_name(name: &str) -> Option<Self> {
        match name {
            "complete" => Some(GraphKind::Complete),
            "ring" => Some(GraphKind::Ring),
            "minimally-rigid" => Some(GraphKind::MinimallyRigid),
            _ => None,
        }
    }
}

/// The secondary cable models by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SecondaryKind {
    Lumped,
    Spring,
    Inextensible,
}

impl Named for SecondaryKind {
    const NAMES: &'static [&'static str] = crate::tow::SecondaryCable::NAMES;
    fn from_name(name: &str) -> Option<Self> {
        let all = [
            SecondaryKind::Lumped,
            SecondaryKind::Spring,
            SecondaryKind::Inextensible,
        ];
        Self::NAMES.iter().position(|n| *n == name).map(|k| all[k])
    }
}

/// The current kinds by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum CurrentKind {
    None,
    Constant,
    GaussMarkov,
}

impl Named for CurrentKind {
    const NAMES: &'static [&'static str] = &["none", "constant", "gauss-markov"];
    fn from_name(name: &str) -> Option<Self> {
        match name {
            "none" => Some(CurrentKind::None),
            "constant" => Some(CurrentKind::Constant),
            "gauss-markov" => Some(CurrentKind::GaussMarkov),
            _ => None,
        }
    }
}

/// A name of `T`; an unknown one is the parser's "unknown variant" error, listing the names.
#[derive(Clone, Copy, Debug)]
struct Name<T>(T);

impl<'de, T: Named> Deserialize<'de> for Name<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        T::from_name(&s)
            .map(Name)
            .ok_or_else(|| serde::de::Error::unknown_variant(&s, T::NAMES))
    }
}

/// Exactly N numbers. The length is kept, not judged, here: a shorter or longer array becomes
/// a typed [`SimError::ArrayLength`] with its field path in [`check_shapes`] (serde's
/// fixed-size arrays would ignore extra items, and its errors carry no path). The length is
/// checked before the items, so `[0, 0, 0, 99, "junk"]` for 3 numbers is reported for its
/// length; an item that is not a number in an array of the right length is a parse error.
#[derive(Clone, Copy, Debug)]
struct Nums<const N: usize>([f64; N], usize);

impl<'de, const N: usize> Deserialize<'de> for Nums<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<toml::Value>::deserialize(d)?;
        if v.len() != N {
            return Ok(Nums([f64::NAN; N], v.len()));
        }
        let mut out = [0.0; N];
        for (o, item) in out.iter_mut().zip(&v) {
            *o = match item {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(serde::de::Error::invalid_type(
                        serde::de::Unexpected::Other(other.type_str()),
                        &"a number",
                    ));
                }
            };
        }
        Ok(Nums(out, N))
    }
}

/// A link `[tail, head]`: exactly two names; the length is judged in [`check_shapes`] (as for
/// [`Nums`]), before the items' types.
#[derive(Clone, Debug)]
struct LinkNames([String; 2], usize);

impl<'de> Deserialize<'de> for LinkNames {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<toml::Value>::deserialize(d)?;
        if v.len() != 2 {
            return Ok(LinkNames([String::new(), String::new()], v.len()));
        }
        let name = |item: &toml::Value| match item {
            toml::Value::String(s) => Ok(s.clone()),
            other => Err(serde::de::Error::invalid_type(
                serde::de::Unexpected::Other(other.type_str()),
                &"a vehicle name",
            )),
        };
        Ok(LinkNames([name(&v[0])?, name(&v[1])?], 2))
    }
}

// ---------------------------------------------------------------------------------------------
// The raw file

/// `[simulation]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    dt: Option<f64>,
    duration: Option<f64>,
    integrator: Option<Name<Integrator>>,
    record_every: Option<usize>,
    stall_time: Option<f64>,
    stall_progress: Option<f64>,
    threads: Option<usize>,
}

/// `[mission]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMission {
    target: Option<Nums<2>>,
    speed: Option<f64>,
    target_gain: Option<f64>,
    target_tolerance: Option<f64>,
    stop_at_target: Option<bool>,
    form_first: Option<bool>,
    formed_threshold: Option<f64>,
    follower_headroom: Option<f64>,
}

/// `[formation]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFormation {
    kind: Option<Name<TargetKind>>,
    anchoring: Option<Name<Anchoring>>,
    gain: Option<f64>,
    positions: Vec<Nums<2>>,
    links: Option<Vec<LinkNames>>,
    incidence: Option<Vec<Vec<i32>>>,
    graph: Option<Name<GraphKind>>,
}

/// `[avoidance]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAvoidance {
    method: Option<Name<Method>>,
    activation_band: Option<f64>,
    gain: Option<f64>,
    separation: Option<f64>,
    reciprocal: Option<bool>,
    crowd_turn: Option<f64>,
    reaction_margin: Option<bool>,
    tie_break_ratio: Option<f64>,
    passing_side: Option<Name<PassingSide>>,
}

/// `[current]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCurrent {
    kind: Name<CurrentKind>,
    velocity: Option<Nums<2>>,
    time_constant: Option<f64>,
    sigma: Option<f64>,
    speed_max: Option<f64>,
    seed: Option<u64>,
}

/// `[tow]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTow {
    towfish: Option<String>,
    depth: f64,
    settle: Option<f64>,
    reach_fraction: Option<f64>,
    water_density: Option<f64>,
    ship: RawShip,
    primary: RawCable,
    #[serde(default)]
    depressor: RawDepressor,
    secondary: RawCable,
}

/// `[tow.ship]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawShip {
    route: Vec<Nums<2>>,
    speed: f64,
    turn_radius: Option<f64>,
}

/// `[tow.depressor]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDepressor {
    mass: Option<f64>,
    wet_weight: Option<f64>,
    drag_area: Option<f64>,
    initial: Option<Nums<3>>,
}

/// `[tow.primary]`, `[tow.secondary]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCable {
    model: Option<Name<SecondaryKind>>,
    length: f64,
    segments: Option<usize>,
    axial_stiffness: Option<f64>,
    mass_per_length: Option<f64>,
    diameter: Option<f64>,
    normal_drag: Option<f64>,
    tangential_drag: Option<f64>,
    added_mass: Option<f64>,
    axial_damping: Option<f64>,
    stiffness: Option<f64>,
    damping: Option<f64>,
}

/// The optional fields of a lumped-mass cable (`[tow.primary]`, a lumped `[tow.secondary]`).
const LUMPED_FIELDS: &[&str] = &[
    "segments",
    "axial_stiffness",
    "mass_per_length",
    "diameter",
    "normal_drag",
    "tangential_drag",
    "added_mass",
    "axial_damping",
];

impl RawCable {
    /// Whether each optional field is given, by name.
    fn given(&self) -> [(&'static str, bool); 10] {
        [
            ("segments", self.segments.is_some()),
            ("axial_stiffness", self.axial_stiffness.is_some()),
            ("mass_per_length", self.mass_per_length.is_some()),
            ("diameter", self.diameter.is_some()),
            ("normal_drag", self.normal_drag.is_some()),
            ("tangential_drag", self.tangential_drag.is_some()),
            ("added_mass", self.added_mass.is_some()),
            ("axial_damping", self.axial_damping.is_some()),
            ("stiffness", self.stiffness.is_some()),
            ("damping", self.damping.is_some()),
        ]
    }

    /// An error naming the first given field that the model (its fields `allowed`) lacks.
    fn refuse_others(&self, section: &str, allowed: &[&str]) -> Result<(), SimError> {
        match self
            .given()
            .into_iter()
            .find(|(key, given)| *given && !allowed.contains(key))
        {
            Some((key, _)) => Err(SimError::InvalidField {
                field: format!("tow.{section}.{key}"),
                reason: "not a field of this cable model",
            }),
            None => Ok(()),
        }
    }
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

/// Overrides of the guidance gains and thresholds (`guidance = { heading_gain = 1.5 }`): see
/// [`GuidanceParams`] for each field's meaning, unit and default.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGuidance {
    speed_threshold: Option<f64>,
    reverse_below: Option<f64>,
    hover_speed: Option<f64>,
    sideslip_min_surge: Option<f64>,
    heading_slowdown: Option<f64>,
    heading_gain: Option<f64>,
    yaw_rate_gain: Option<f64>,
    heading_integral_gain: Option<f64>,
    heading_integral_band: Option<f64>,
    surge_gain: Option<f64>,
    surge_integral_gain: Option<f64>,
    surge_integral_band: Option<f64>,
    current_observer: Option<f64>,
    sideslip_compensation: Option<bool>,
    cancel_coupling: Option<bool>,
}

impl RawGuidance {
    /// Whether any field is given.
    fn any(&self) -> bool {
        self.speed_threshold.is_some()
            || self.reverse_below.is_some()
            || self.hover_speed.is_some()
            || self.sideslip_min_surge.is_some()
            || self.heading_slowdown.is_some()
            || self.heading_gain.is_some()
            || self.yaw_rate_gain.is_some()
            || self.heading_integral_gain.is_some()
            || self.heading_integral_band.is_some()
            || self.surge_gain.is_some()
            || self.surge_integral_gain.is_some()
            || self.surge_integral_band.is_some()
            || self.current_observer.is_some()
            || self.sideslip_compensation.is_some()
            || self.cancel_coupling.is_some()
    }

    /// The defaults with the overrides applied.
    fn apply(&self) -> GuidanceParams {
        let d = GuidanceParams::default();
        GuidanceParams {
            speed_threshold: self.speed_threshold.unwrap_or(d.speed_threshold),
            reverse_below: self.reverse_below.unwrap_or(d.reverse_below),
            hover_speed: self.hover_speed.unwrap_or(d.hover_speed),
            sideslip_min_surge: self.sideslip_min_surge.unwrap_or(d.sideslip_min_surge),
            heading_slowdown: self.heading_slowdown.unwrap_or(d.heading_slowdown),
            heading_gain: self.heading_gain.unwrap_or(d.heading_gain),
            yaw_rate_gain: self.yaw_rate_gain.unwrap_or(d.yaw_rate_gain),
            heading_integral_gain: self
                .heading_integral_gain
                .unwrap_or(d.heading_integral_gain),
            heading_integral_band: self
                .heading_integral_band
                .unwrap_or(d.heading_integral_band),
            surge_gain: self.surge_gain.unwrap_or(d.surge_gain),
            surge_integral_gain: self.surge_integral_gain.unwrap_or(d.surge_integral_gain),
            surge_integral_band: self.surge_integral_band.unwrap_or(d.surge_integral_band),
            current_observer: self.current_observer.unwrap_or(d.current_observer),
            sideslip_compensation: self
                .sideslip_compensation
                .unwrap_or(d.sideslip_compensation),
            cancel_coupling: self.cancel_coupling.unwrap_or(d.cancel_coupling),
        }
    }
}

/// The preset of a marine vehicle that names none.
const DEFAULT_PRESET: Preset = Preset::PaperDefault;

/// The speed cap of a kinematic vehicle that gives none (m/s): the paper's Section 4 maximum.
pub const DEFAULT_KINEMATIC_SPEED: f64 = 1.0;

impl RawParams {
    /// Applies the overrides to `p`.
    fn apply(&self, p: &mut MarineParams) {
        let set = |x: &mut f64, o: Option<f64>| {
            if let Some(o) = o {
                *x = o;
            }
        };
        set(&mut p.m11, self.m11);
        set(&mut p.m22, self.m22);
        set(&mut p.m33, self.m33);
        set(&mut p.d11, self.d11);
        set(&mut p.d22, self.d22);
        set(&mut p.d33, self.d33);
        set(&mut p.quadratic[0], self.d_uu);
        set(&mut p.quadratic[1], self.d_vv);
        set(&mut p.quadratic[2], self.d_rr);
        set(&mut p.limits.u_max, self.u_max);
        set(&mut p.limits.v_max, self.v_max);
        set(&mut p.limits.r_max, self.r_max);
        set(&mut p.limits.tau_u_max, self.tau_u_max);
        set(&mut p.limits.tau_r_max, self.tau_r_max);
    }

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
    role: Option<Name<Role>>,
    model: Option<Name<ModelKind>>,
    preset: Option<String>,
    #[serde(default)]
    params: RawParams,
    #[serde(default)]
    guidance: RawGuidance,
    speed_max: Option<f64>,
    initial: Nums<3>,
    velocity: Option<Nums<3>>,
    radius: Option<f64>,
    target: Option<Nums<2>>,
    speed: Option<f64>,
}

/// `[[obstacles]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    centre: Nums<2>,
    radius: f64,
    safety_distance: Option<f64>,
    margin: Option<f64>,
    velocity: Option<Nums<2>>,
    path: Option<Vec<Nums<2>>>,
    speed: Option<f64>,
    #[serde(rename = "loop")]
    looping: Option<bool>,
}

/// `[[polygons]]` and `[[polylines]]`: the points inline or in a CSV file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawShape {
    name: Option<String>,
    points: Option<Vec<Nums<2>>>,
    points_file: Option<String>,
    margin: Option<f64>,
}

/// `[[stack]]`: one level.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLevel {
    name: Option<String>,
    tasks: Vec<toml::Value>,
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
    #[serde(default)]
    polygons: Vec<RawShape>,
    #[serde(default)]
    polylines: Vec<RawShape>,
    stack: Option<Vec<RawLevel>>,
    tow: Option<RawTow>,
}

// ---------------------------------------------------------------------------------------------
// Loading

/// Loads and validates a scenario file with the built-in task sources.
pub fn load_file(path: &Path) -> Result<Scenario, ConfigError> {
    load_file_with(&Registry::builtin(), path)
}

/// Loads and validates a scenario file whose `[[stack]]` may name the sources of `registry`.
pub fn load_file_with(registry: &Registry, path: &Path) -> Result<Scenario, ConfigError> {
    let file = path.display().to_string();
    let text = read_bounded(path, &file)?;
    let dir = path.parent().unwrap_or(Path::new(""));
    load_str_in(registry, &text, &file, dir)
}

/// Reads a scenario file of at most [`limits::MAX_FILE_BYTES`]: its metadata first (`stat`
/// does not open it, so a FIFO cannot block and a device is never read), then the opened
/// handle's metadata again (the path may have been replaced in between; only a FIFO swapped in
/// during that instant could still block the open), then the file through a limit, in case it
/// grew meanwhile.
pub(crate) fn read_bounded(path: &Path, file: &str) -> Result<String, ConfigError> {
    let io = |source| ConfigError::Io {
        file: file.to_string(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(ConfigError::NotAFile {
            file: file.to_string(),
            kind: file_kind(&meta.file_type()),
        });
    }
    let limit = limits::MAX_FILE_BYTES;
    let too_large = |size| ConfigError::TooLarge {
        file: file.to_string(),
        size,
        limit,
    };
    if meta.len() > limit {
        return Err(too_large(meta.len()));
    }
    let file_handle = std::fs::File::open(path).map_err(io)?;
    // The same check on the opened handle: the path may have been replaced in between.
    let opened = file_handle.metadata().map_err(io)?;
    if !opened.is_file() {
        return Err(ConfigError::NotAFile {
            file: file.to_string(),
            kind: file_kind(&opened.file_type()),
        });
    }
    let mut bytes = Vec::with_capacity(opened.len().min(limit) as usize);
    file_handle
        .take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        ))
    })
}

/// What a path that is not a regular file is, for [`ConfigError::NotAFile`].
fn file_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// Parses and validates scenario `text` with the built-in task sources; `origin` names it in
/// errors (a path or `<embedded>`).
pub fn load_str(text: &str, origin: &str) -> Result<Scenario, ConfigError> {
    load_str_with(&Registry::builtin(), text, origin)
}

/// Parses and validates scenario `text`, whose `[[stack]]` may name the sources of
/// `registry` (see [`crate::registry`] for an example); `origin` names it in errors. A
/// relative `points_file` is read from the current directory (see [`load_str_in`]).
pub fn load_str_with(
    registry: &Registry,
    text: &str,
    origin: &str,
) -> Result<Scenario, ConfigError> {
    load_str_in(registry, text, origin, Path::new(""))
}

/// As [`load_str_with`], reading a relative `points_file` of a `[[polygons]]` or
/// `[[polylines]]` table from the folder `dir` (what [`load_file`] passes: the scenario file's
/// own folder; an absolute path is read as it is).
pub fn load_str_in(
    registry: &Registry,
    text: &str,
    origin: &str,
    dir: &Path,
) -> Result<Scenario, ConfigError> {
    if text.len() as u64 > limits::MAX_FILE_BYTES {
        return Err(ConfigError::TooLarge {
            file: origin.to_string(),
            size: text.len() as u64,
            limit: limits::MAX_FILE_BYTES,
        });
    }
    let raw: RawScenario = toml::from_str(text).map_err(|e| parse_error(&e, text, origin))?;
    let graph_key = match &raw.formation {
        Some(f) if f.links.is_some() => "formation.links",
        Some(f) if f.incidence.is_some() => "formation.incidence",
        Some(f) if f.graph.is_some() => "formation.graph",
        _ => "formation",
    };
    let invalid = |source: SimError| {
        // The formation graph's errors concern the key that gave the graph.
        let field = match (&source, source.field()) {
            (SimError::Graph(_), _) => graph_key.to_string(),
            (_, Some(f)) => f.to_string(),
            (_, None) => String::new(),
        };
        ConfigError::Invalid {
            file: origin.to_string(),
            line: locate(text, &field),
            field,
            source: Box::new(source),
        }
    };
    check_counts(&raw).map_err(invalid)?;
    check_shapes(&raw).map_err(invalid)?;
    check_ranges(&raw).map_err(invalid)?;
    let scenario = build(raw, registry, dir).map_err(invalid)?;
    scenario.validate().map_err(invalid)?;
    Ok(scenario)
}

fn parse_error(e: &toml::de::Error, text: &str, origin: &str) -> ConfigError {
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
        field: e.span().and_then(|s| key_at(text, s.start)),
    }
}

/// The key path (e.g. `avoidance.gain`, `obstacles[0].radius`, `formation.positions[1]`) of
/// the deepest key or value of `text` whose span holds byte `offset`, if any: what a parser's
/// error span points at. A document with syntax errors is read as far as the parser recovers
/// (`DeTable::parse_recoverable`), so a syntax error inside a value names its key too; one
/// between keys names none.
pub fn key_at(text: &str, offset: usize) -> Option<String> {
    use toml::de::{DeTable, DeValue};
    fn holds(span: &std::ops::Range<usize>, offset: usize) -> bool {
        span.start <= offset && offset < span.end.max(span.start + 1)
    }
    fn key(k: &str) -> String {
        if !k.is_empty()
            && k.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            k.to_string()
        } else {
            format!("{k:?}")
        }
    }
    /// The deepest path below `prefix` through `value` (whose own span holds `offset`, or not).
    fn value_path(value: &DeValue<'_>, prefix: &str, offset: usize, best: &mut Option<String>) {
        match value {
            DeValue::Table(t) => table_path(t, prefix, offset, best),
            DeValue::Array(a) => {
                for (i, item) in a.iter().enumerate() {
                    let path = format!("{prefix}[{i}]");
                    if holds(&item.span(), offset)
                        && best.as_ref().is_none_or(|b| b.len() < path.len())
                    {
                        *best = Some(path.clone());
                    }
                    value_path(item.get_ref(), &path, offset, best);
                }
            }
            _ => {}
        }
    }
    fn table_path(t: &DeTable<'_>, prefix: &str, offset: usize, best: &mut Option<String>) {
        for (k, v) in t.iter() {
            let path = if prefix.is_empty() {
                key(k.get_ref())
            } else {
                format!("{prefix}.{}", key(k.get_ref()))
            };
            if (holds(&k.span(), offset) || holds(&v.span(), offset))
                && best.as_ref().is_none_or(|b| b.len() < path.len())
            {
                *best = Some(path.clone());
            }
            value_path(v.get_ref(), &path, offset, best);
        }
    }
    let (doc, _) = DeTable::parse_recoverable(text);
    let mut best = None;
    table_path(doc.get_ref(), "", offset, &mut best);
    best
}

pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The 1-based line of `field` (e.g. `vehicles[2].initial[0]`) in `text`, or of the deepest
/// part of the path that exists; 1 if nothing matches.
pub(crate) fn locate(text: &str, field: &str) -> usize {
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

// ---------------------------------------------------------------------------------------------
// Caps and ranges (config::limits), checked on the raw file before anything is built

/// The counts of the file against the caps of [`limits`], before any graph is generated.
fn check_counts(raw: &RawScenario) -> Result<(), SimError> {
    let cap = |field: &str, what: &'static str, count: usize, limit: usize| {
        if count > limit {
            Err(SimError::TooMany {
                field: field.to_string(),
                what,
                count,
                limit,
            })
        } else {
            Ok(())
        }
    };
    let n = raw.vehicles.len();
    cap("vehicles", "vehicles", n, limits::MAX_VEHICLES)?;
    cap(
        "obstacles",
        "obstacles",
        raw.obstacles.len(),
        limits::MAX_OBSTACLES,
    )?;
    if let Some(t) = &raw.tow {
        cap(
            "tow.ship.route",
            "route points",
            t.ship.route.len(),
            limits::MAX_PATH_POINTS,
        )?;
    }
    cap(
        "obstacles",
        "path points of moving obstacles",
        raw.obstacles
            .iter()
            .map(|o| o.path.as_ref().map_or(0, Vec::len))
            .sum(),
        limits::MAX_PATH_POINTS,
    )?;
    // Counted together, reported at the table that goes over (the later one, if both).
    cap(
        if raw.polylines.is_empty() {
            "polygons"
        } else {
            "polylines"
        },
        "polygons and polylines",
        raw.polygons.len() + raw.polylines.len(),
        limits::MAX_SHAPES,
    )?;
    let mut points = 0usize;
    for (table, list) in [("polygons", &raw.polygons), ("polylines", &raw.polylines)] {
        for (k, r) in list.iter().enumerate() {
            points += r.points.as_ref().map_or(0, Vec::len);
            cap(
                &format!("{table}[{k}].points"),
                "points in polygons and polylines",
                points,
                limits::MAX_SHAPE_POINTS,
            )?;
        }
    }
    if let Some(f) = &raw.formation {
        cap(
            "formation.positions",
            "formation positions",
            f.positions.len(),
            limits::MAX_VEHICLES,
        )?;
        if let Some(links) = &f.links {
            cap(
                "formation.links",
                "formation links",
                links.len(),
                limits::MAX_LINKS,
            )?;
        }
        if let Some(rows) = &f.incidence {
            let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
            cap(
                "formation.incidence",
                "incidence columns (links)",
                columns,
                limits::MAX_LINKS,
            )?;
            cap(
                "formation.incidence",
                "incidence rows",
                rows.len(),
                limits::MAX_VEHICLES,
            )?;
        }
        if matches!(f.graph, Some(Name(GraphKind::MinimallyRigid))) {
            cap(
                "formation.graph",
                "vehicles for a generated minimally rigid graph",
                n,
                limits::MAX_MINIMALLY_RIGID_VEHICLES,
            )?;
        }
        if matches!(f.graph, Some(Name(GraphKind::Complete))) {
            cap(
                "formation.graph",
                "links in the complete graph on these vehicles (N(N-1)/2)",
                n * n.saturating_sub(1) / 2,
                limits::MAX_LINKS,
            )?;
        }
    }
    if let Some(levels) = &raw.stack {
        cap(
            "stack",
            "stack levels",
            levels.len(),
            limits::MAX_STACK_ENTRIES,
        )?;
        for (l, level) in levels.iter().enumerate() {
            cap(
                &format!("stack[{l}].tasks"),
                "tasks in one level",
                level.tasks.len(),
                limits::MAX_STACK_ENTRIES,
            )?;
        }
    }
    Ok(())
}

/// Every array of the file has its exact length (before this, a wrong-length [`Nums`] holds
/// NaNs, and nothing reads it).
fn check_shapes(raw: &RawScenario) -> Result<(), SimError> {
    fn exact<const N: usize>(field: String, v: &Nums<N>) -> Result<(), SimError> {
        if v.1 == N {
            Ok(())
        } else {
            Err(SimError::ArrayLength {
                field,
                expected: N,
                found: v.1,
                what: "numbers",
            })
        }
    }
    fn opt<const N: usize>(field: String, v: &Option<Nums<N>>) -> Result<(), SimError> {
        v.as_ref().map_or(Ok(()), |v| exact(field, v))
    }
    opt("mission.target".into(), &raw.mission.target)?;
    if let Some(f) = &raw.formation {
        for (i, p) in f.positions.iter().enumerate() {
            exact(format!("formation.positions[{i}]"), p)?;
        }
        for (k, l) in f.links.iter().flatten().enumerate() {
            if l.1 != 2 {
                return Err(SimError::ArrayLength {
                    field: format!("formation.links[{k}]"),
                    expected: 2,
                    found: l.1,
                    what: "vehicle names [tail, head]",
                });
            }
        }
    }
    if let Some(c) = &raw.current {
        opt("current.velocity".into(), &c.velocity)?;
    }
    for (i, v) in raw.vehicles.iter().enumerate() {
        exact(format!("vehicles[{i}].initial"), &v.initial)?;
        opt(format!("vehicles[{i}].velocity"), &v.velocity)?;
        opt(format!("vehicles[{i}].target"), &v.target)?;
    }
    if let Some(t) = &raw.tow {
        for (j, p) in t.ship.route.iter().enumerate() {
            exact(format!("tow.ship.route[{j}]"), p)?;
        }
        opt("tow.depressor.initial".into(), &t.depressor.initial)?;
    }
    for (k, o) in raw.obstacles.iter().enumerate() {
        exact(format!("obstacles[{k}].centre"), &o.centre)?;
        opt(format!("obstacles[{k}].velocity"), &o.velocity)?;
        for (j, p) in o.path.iter().flatten().enumerate() {
            exact(format!("obstacles[{k}].path[{j}]"), p)?;
        }
    }
    for (table, list) in [("polygons", &raw.polygons), ("polylines", &raw.polylines)] {
        for (k, r) in list.iter().enumerate() {
            for (i, p) in r.points.iter().flatten().enumerate() {
                exact(format!("{table}[{k}].points[{i}]"), p)?;
            }
        }
    }
    Ok(())
}

/// Every number of the file against its [`limits::Range`] (the upper ends, and both ends of
/// the symmetric ranges; the lower ends ≥ 0 are the domain checks').
fn check_ranges(raw: &RawScenario) -> Result<(), SimError> {
    use limits::*;
    let xy = |field: &str, v: &Option<Nums<2>>, range: &Range| -> Result<(), SimError> {
        if let Some(v) = v {
            for (c, x) in v.0.iter().enumerate() {
                range.check(&format!("{field}[{c}]"), *x)?;
            }
        }
        Ok(())
    };
    let s = &raw.simulation;
    TIME_STEP.check_opt("simulation.dt", s.dt)?;
    DURATION.check_opt("simulation.duration", s.duration)?;
    RECORD_EVERY.check_opt("simulation.record_every", s.record_every.map(|k| k as f64))?;
    DURATION.check_opt("simulation.stall_time", s.stall_time)?;
    TOLERANCE.check_opt("simulation.stall_progress", s.stall_progress)?;
    THREADS.check_opt("simulation.threads", s.threads.map(|k| k as f64))?;
    let m = &raw.mission;
    xy("mission.target", &m.target, &COORDINATE)?;
    SPEED.check_opt("mission.speed", m.speed)?;
    GAIN.check_opt("mission.target_gain", m.target_gain)?;
    TOLERANCE.check_opt("mission.target_tolerance", m.target_tolerance)?;
    TOLERANCE.check_opt("mission.formed_threshold", m.formed_threshold)?;
    HEADROOM.check_opt("mission.follower_headroom", m.follower_headroom)?;
    if let Some(f) = &raw.formation {
        GAIN.check_opt("formation.gain", f.gain)?;
        for (i, p) in f.positions.iter().enumerate() {
            xy(&format!("formation.positions[{i}]"), &Some(*p), &COORDINATE)?;
        }
    }
    let a = &raw.avoidance;
    LENGTH.check_opt("avoidance.activation_band", a.activation_band)?;
    GAIN.check_opt("avoidance.gain", a.gain)?;
    LENGTH.check_opt("avoidance.separation", a.separation)?;
    TIE_BREAK_RATIO.check_opt("avoidance.tie_break_ratio", a.tie_break_ratio)?;
    if let Some(c) = &raw.current {
        xy("current.velocity", &c.velocity, &CURRENT)?;
        DURATION.check_opt("current.time_constant", c.time_constant)?;
        CURRENT.check_opt("current.sigma", c.sigma)?;
        CURRENT.check_opt("current.speed_max", c.speed_max)?;
    }
    for (i, v) in raw.vehicles.iter().enumerate() {
        let field = |leaf: &str| format!("vehicles[{i}].{leaf}");
        let p = &v.params;
        for (key, value, range) in [
            ("m11", p.m11, &MASS),
            ("m22", p.m22, &MASS),
            ("m33", p.m33, &INERTIA),
            ("d11", p.d11, &DAMPING),
            ("d22", p.d22, &DAMPING),
            ("d33", p.d33, &YAW_DAMPING),
            ("d_uu", p.d_uu, &QUADRATIC_DAMPING),
            ("d_vv", p.d_vv, &QUADRATIC_DAMPING),
            ("d_rr", p.d_rr, &QUADRATIC_DAMPING),
            ("u_max", p.u_max, &SPEED),
            ("v_max", p.v_max, &SPEED),
            ("r_max", p.r_max, &YAW_RATE),
            ("tau_u_max", p.tau_u_max, &FORCE),
            ("tau_r_max", p.tau_r_max, &MOMENT),
        ] {
            range.check_opt(&field(&format!("params.{key}")), value)?;
        }
        let g = &v.guidance;
        for (key, value, range) in [
            ("speed_threshold", g.speed_threshold, &SPEED_FRACTION),
            ("reverse_below", g.reverse_below, &SPEED_FRACTION),
            ("hover_speed", g.hover_speed, &SPEED_FRACTION),
            ("sideslip_min_surge", g.sideslip_min_surge, &SPEED_FRACTION),
            ("heading_slowdown", g.heading_slowdown, &EXPONENT),
            ("heading_gain", g.heading_gain, &GAIN),
            ("yaw_rate_gain", g.yaw_rate_gain, &GAIN),
            (
                "heading_integral_gain",
                g.heading_integral_gain,
                &INTEGRAL_GAIN,
            ),
            (
                "heading_integral_band",
                g.heading_integral_band,
                &ANGLE_BAND,
            ),
            ("surge_gain", g.surge_gain, &GAIN),
            ("surge_integral_gain", g.surge_integral_gain, &INTEGRAL_GAIN),
            ("surge_integral_band", g.surge_integral_band, &SPEED),
            ("current_observer", g.current_observer, &BANDWIDTH),
        ] {
            range.check_opt(&field(&format!("guidance.{key}")), value)?;
        }
        SPEED.check_opt(&field("speed_max"), v.speed_max)?;
        let [x, y, psi] = v.initial.0;
        COORDINATE.check(&field("initial[0]"), x)?;
        COORDINATE.check(&field("initial[1]"), y)?;
        HEADING.check(&field("initial[2]"), psi)?;
        if let Some(Nums([u, w, r], _)) = v.velocity {
            VELOCITY.check(&field("velocity[0]"), u)?;
            VELOCITY.check(&field("velocity[1]"), w)?;
            YAW_RATE.check(&field("velocity[2]"), r)?;
        }
        LENGTH.check_opt(&field("radius"), v.radius)?;
        xy(&field("target"), &v.target, &COORDINATE)?;
        SPEED.check_opt(&field("speed"), v.speed)?;
    }
    for (k, o) in raw.obstacles.iter().enumerate() {
        xy(
            &format!("obstacles[{k}].centre"),
            &Some(o.centre),
            &COORDINATE,
        )?;
        LENGTH.check(&format!("obstacles[{k}].radius"), o.radius)?;
        LENGTH.check_opt(
            &format!("obstacles[{k}].safety_distance"),
            o.safety_distance,
        )?;
        LENGTH.check_opt(&format!("obstacles[{k}].margin"), o.margin)?;
        xy(&format!("obstacles[{k}].velocity"), &o.velocity, &VELOCITY)?;
        for (j, p) in o.path.iter().flatten().enumerate() {
            xy(&format!("obstacles[{k}].path[{j}]"), &Some(*p), &COORDINATE)?;
        }
        SPEED.check_opt(&format!("obstacles[{k}].speed"), o.speed)?;
    }
    if let Some(t) = &raw.tow {
        LENGTH.check("tow.depth", t.depth)?;
        DURATION.check_opt("tow.settle", t.settle)?;
        FRACTION.check_opt("tow.reach_fraction", t.reach_fraction)?;
        DENSITY.check_opt("tow.water_density", t.water_density)?;
        for (j, p) in t.ship.route.iter().enumerate() {
            xy(&format!("tow.ship.route[{j}]"), &Some(*p), &COORDINATE)?;
        }
        SPEED.check("tow.ship.speed", t.ship.speed)?;
        LENGTH.check_opt("tow.ship.turn_radius", t.ship.turn_radius)?;
        let d = &t.depressor;
        MASS.check_opt("tow.depressor.mass", d.mass)?;
        WEIGHT.check_opt("tow.depressor.wet_weight", d.wet_weight)?;
        AREA.check_opt("tow.depressor.drag_area", d.drag_area)?;
        if let Some(Nums(p, _)) = d.initial {
            COORDINATE.check("tow.depressor.initial[0]", p[0])?;
            COORDINATE.check("tow.depressor.initial[1]", p[1])?;
            LENGTH.check("tow.depressor.initial[2]", p[2])?;
        }
        for (section, c) in [("primary", &t.primary), ("secondary", &t.secondary)] {
            let f = |key: &str| format!("tow.{section}.{key}");
            LENGTH.check(&f("length"), c.length)?;
            STIFFNESS.check_opt(&f("axial_stiffness"), c.axial_stiffness)?;
            LINE_MASS.check_opt(&f("mass_per_length"), c.mass_per_length)?;
            LENGTH.check_opt(&f("diameter"), c.diameter)?;
            COEFFICIENT.check_opt(&f("normal_drag"), c.normal_drag)?;
            COEFFICIENT.check_opt(&f("tangential_drag"), c.tangential_drag)?;
            COEFFICIENT.check_opt(&f("added_mass"), c.added_mass)?;
            LINE_DAMPING.check_opt(&f("axial_damping"), c.axial_damping)?;
            STIFFNESS.check_opt(&f("stiffness"), c.stiffness)?;
            LINE_DAMPING.check_opt(&f("damping"), c.damping)?;
        }
    }
    for (table, list) in [("polygons", &raw.polygons), ("polylines", &raw.polylines)] {
        for (k, r) in list.iter().enumerate() {
            for (i, p) in r.points.iter().flatten().enumerate() {
                xy(&format!("{table}[{k}].points[{i}]"), &Some(*p), &COORDINATE)?;
            }
            LENGTH.check_opt(&format!("{table}[{k}].margin"), r.margin)?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Conversion

fn invalid_value(field: String, value: f64, reason: &'static str) -> SimError {
    SimError::InvalidValue {
        field,
        value,
        reason,
    }
}

fn xy(v: Nums<2>) -> Vector2<f64> {
    Vector2::new(v.0[0], v.0[1])
}

fn build(raw: RawScenario, registry: &Registry, dir: &Path) -> Result<Scenario, SimError> {
    // Points from files count against the cap with the inline ones (`check_counts`).
    let mut points = inline_points(&raw);
    let names: Vec<&str> = raw.vehicles.iter().map(|v| v.name.as_str()).collect();
    // Duplicates first: a copy-pasted [[vehicles]] block would otherwise surface as a link to a
    // "missing" vehicle.
    let mut seen = std::collections::HashSet::with_capacity(names.len());
    for (i, n) in names.iter().enumerate() {
        // A name is how messages, plots and the CSV tell the vehicles apart.
        if n.trim().is_empty() {
            return Err(SimError::InvalidField {
                field: format!("vehicles[{i}].name"),
                reason: "must not be empty or blank: messages, plots and trajectory.csv name the vehicles by it",
            });
        }
        if n.trim() != *n || n.chars().any(char::is_control) {
            return Err(SimError::InvalidField {
                field: format!("vehicles[{i}].name"),
                reason: "must not start or end with a space or hold a control character (tab, line break): \
                         \"v\" and \"v \" would be two vehicles that messages, plots and trajectory.csv show alike",
            });
        }
        if !seen.insert(*n) {
            return Err(SimError::DuplicateVehicle {
                name: (*n).to_string(),
                field: format!("vehicles[{i}].name"),
            });
        }
    }
    let mut vehicles = Vec::with_capacity(raw.vehicles.len());
    for (i, v) in raw.vehicles.iter().enumerate() {
        vehicles.push(vehicle(i, v)?);
    }
    let formation = match raw.formation {
        None => None,
        Some(f) => Some(formation(f, &names)?),
    };
    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (k, o) in raw.obstacles.iter().enumerate() {
        obstacles.push(obstacle(k, o)?);
    }
    let mut shapes = Vec::with_capacity(raw.polygons.len() + raw.polylines.len());
    for (kind, table) in [
        (ShapeKind::Polygon, &raw.polygons),
        (ShapeKind::Polyline, &raw.polylines),
    ] {
        for (k, r) in table.iter().enumerate() {
            shapes.push(shape(kind, k, r, dir, &mut points)?);
        }
    }
    let current = match raw.current {
        None => Current::None,
        Some(c) => current(c)?,
    };
    let tow = match raw.tow {
        None => None,
        Some(t) => Some(tow(t, &names, &vehicles)?),
    };
    let stack = match raw.stack {
        // With a tow, the default stack has the tether in its safety level.
        None if tow.is_some() => {
            let mut s = StackSpec::default();
            s.levels[0].sources.push(crate::SourceBox::new(
                crate::sources::TetherSource::default(),
            ));
            s
        }
        None => StackSpec::default(),
        Some(levels) => stack(levels, registry)?,
    };
    let (m, a, s) = (raw.mission, raw.avoidance, raw.simulation);
    let md = Mission::default();
    let ad = Avoidance::default();
    let nd = Numerics::default();
    Ok(Scenario {
        name: raw.name,
        vehicles,
        formation,
        obstacles,
        shapes,
        mission: Mission {
            target: m.target.map(xy),
            speed: m.speed.unwrap_or(md.speed),
            target_gain: m.target_gain.unwrap_or(md.target_gain),
            target_tolerance: m.target_tolerance.unwrap_or(md.target_tolerance),
            stop_at_target: m.stop_at_target.unwrap_or(md.stop_at_target),
            form_first: m.form_first.unwrap_or(md.form_first),
            formed_threshold: m.formed_threshold.unwrap_or(md.formed_threshold),
            follower_headroom: m.follower_headroom.unwrap_or(md.follower_headroom),
        },
        avoidance: Avoidance {
            barrier: towfleet_task::BarrierParams {
                safety_distance: 0.0,
                activation_band: a.activation_band.unwrap_or(ad.barrier.activation_band),
                gain: a.gain.unwrap_or(ad.barrier.gain),
            },
            separation: a.separation.unwrap_or(ad.separation),
            reciprocal: a.reciprocal.unwrap_or(ad.reciprocal),
            crowd_turn: a.crowd_turn.unwrap_or(ad.crowd_turn),
            reaction_margin: a.reaction_margin.unwrap_or(ad.reaction_margin),
            compose: towfleet_task::ComposeOptions {
                method: a.method.map_or(ad.compose.method, |n| n.0),
                tie_break_ratio: a.tie_break_ratio.unwrap_or(ad.compose.tie_break_ratio),
                passing_side: a.passing_side.map_or(ad.compose.passing_side, |n| n.0),
                ..ad.compose
            },
        },
        numerics: Numerics {
            dt: s.dt.unwrap_or(nd.dt),
            duration: s.duration.unwrap_or(nd.duration),
            integrator: s.integrator.map_or(nd.integrator, |n| n.0),
            record_every: s.record_every.unwrap_or(nd.record_every),
            stall_time: s.stall_time.unwrap_or(nd.stall_time),
            stall_progress: s.stall_progress.unwrap_or(nd.stall_progress),
            threads: s.threads.unwrap_or(nd.threads),
        },
        current,
        stack,
        tow,
    })
}

fn vehicle(i: usize, v: &RawVehicle) -> Result<VehicleSpec, SimError> {
    let field = |leaf: &str| format!("vehicles[{i}].{leaf}");
    let model = match v.model.as_ref().map_or(ModelKind::Marine, |m| m.0) {
        ModelKind::Kinematic => {
            if v.preset.is_some() {
                // A table or a name, not a number: no value to show.
                return Err(SimError::InvalidField {
                    field: field("preset"),
                    reason: "applies to marine vehicles; a kinematic one takes only speed_max",
                });
            }
            if v.guidance.any() {
                // A table or a name, not a number: no value to show.
                return Err(SimError::InvalidField {
                    field: field("guidance"),
                    reason: "applies to marine vehicles; a kinematic one follows its command at once",
                });
            }
            if v.params.any() {
                // A table or a name, not a number: no value to show.
                return Err(SimError::InvalidField {
                    field: field("params"),
                    reason: "applies to marine vehicles; a kinematic one takes only speed_max",
                });
            }
            VehicleModel::Kinematic(KinematicParams {
                speed_max: v.speed_max.unwrap_or(DEFAULT_KINEMATIC_SPEED),
            })
        }
        ModelKind::Marine => {
            if let Some(s) = v.speed_max {
                return Err(invalid_value(
                    field("speed_max"),
                    s,
                    "applies to kinematic vehicles; set params.u_max for a marine one",
                ));
            }
            let preset = match &v.preset {
                None => DEFAULT_PRESET,
                Some(name) => name.parse().map_err(|source| SimError::Vehicle {
                    vehicle: v.name.clone(),
                    field: field("preset"),
                    source,
                })?,
            };
            let mut p = MarineParams::preset(preset);
            v.params.apply(&mut p);
            VehicleModel::Marine {
                params: p,
                guidance: v.guidance.apply(),
            }
        }
    };
    let (pose, vel) = (v.initial.0, v.velocity.map_or([0.0; 3], |n| n.0));
    Ok(VehicleSpec {
        name: v.name.clone(),
        role: v.role.as_ref().map_or(Role::Follower, |r| r.0),
        model,
        initial: VehicleState {
            eta: Vector3::new(pose[0], pose[1], pose[2]),
            nu: Vector3::new(vel[0], vel[1], vel[2]),
        },
        radius: v.radius.unwrap_or(0.0),
        target: v.target.map(xy),
        speed: v.speed,
    })
}

fn formation(f: RawFormation, names: &[&str]) -> Result<FormationSpec, SimError> {
    let n = names.len();
    let positions: Vec<Vector2<f64>> = f.positions.iter().map(|p| xy(*p)).collect();
    let given = [f.links.is_some(), f.incidence.is_some(), f.graph.is_some()]
        .iter()
        .filter(|&&b| b)
        .count();
    if given != 1 {
        return Err(invalid_value(
            "formation".into(),
            given as f64,
            "give exactly one of `links`, `incidence` or `graph`",
        ));
    }
    let graph = if let Some(links) = &f.links {
        let mut idx = Vec::with_capacity(links.len());
        for (k, LinkNames([a, b], _)) in links.iter().enumerate() {
            let find = |name: &str, end: usize| {
                names
                    .iter()
                    .position(|n| *n == name)
                    .ok_or_else(|| SimError::UnknownVehicle {
                        field: format!("formation.links[{k}][{end}]"),
                        name: name.to_string(),
                    })
            };
            idx.push((find(a, 0)?, find(b, 1)?));
        }
        Graph::from_links(n, &idx)?
    } else if let Some(rows) = &f.incidence {
        if rows.len() != n {
            return Err(invalid_value(
                "formation.incidence".into(),
                rows.len() as f64,
                "needs one row per vehicle",
            ));
        }
        Graph::from_incidence_rows(rows)?
    } else {
        match f.graph.map(|g| g.0) {
            Some(GraphKind::Complete) => Graph::complete(n),
            Some(GraphKind::Ring) => Graph::ring(n),
            Some(GraphKind::MinimallyRigid) | None => Graph::minimally_rigid(&positions),
        }
    };
    Ok(FormationSpec {
        graph,
        positions,
        kind: f.kind.map_or(TargetKind::Displacement, |k| k.0),
        anchoring: f.anchoring.map_or(Anchoring::default(), |a| a.0),
        gain: f.gain.unwrap_or(DEFAULT_FORMATION_GAIN),
    })
}

fn obstacle(k: usize, o: &RawObstacle) -> Result<Obstacle, SimError> {
    let safety = match (o.safety_distance, o.margin) {
        (Some(_), Some(m)) => {
            return Err(invalid_value(
                format!("obstacles[{k}].margin"),
                m,
                "give either safety_distance or margin, not both",
            ));
        }
        (Some(s), None) => s,
        (None, m) => {
            let m = m.unwrap_or(DEFAULT_OBSTACLE_MARGIN);
            if !(m.is_finite() && m >= 0.0) {
                return Err(invalid_value(
                    format!("obstacles[{k}].margin"),
                    m,
                    "must be a finite number ≥ 0",
                ));
            }
            o.radius + m
        }
    };
    let centre = xy(o.centre);
    let field = |key: &str| format!("obstacles[{k}].{key}");
    let motion = match (o.velocity, &o.path) {
        (Some(_), Some(_)) => {
            return Err(SimError::InvalidField {
                field: field("path"),
                reason: "give either velocity or path, not both",
            });
        }
        (Some(v), None) => {
            if let Some((key, _)) = [("speed", o.speed.is_some()), ("loop", o.looping.is_some())]
                .into_iter()
                .find(|(_, given)| *given)
            {
                return Err(SimError::InvalidField {
                    field: field(key),
                    reason: "speed and loop belong to a path, not to a constant velocity",
                });
            }
            ObstacleMotion::Velocity(xy(v))
        }
        (None, Some(points)) => {
            // The path starts at the centre.
            let mut all = Vec::with_capacity(points.len() + 1);
            all.push(centre);
            all.extend(points.iter().map(|p| xy(*p)));
            let speed = o.speed.ok_or_else(|| SimError::InvalidField {
                field: field("path"),
                reason: "a path needs a speed (m/s): add `speed`",
            })?;
            let last = points.len();
            let path = ObstaclePath::new(all, speed, o.looping.unwrap_or(false)).map_err(|e| {
                match e {
                    PathError::TooFewPoints => SimError::InvalidField {
                        field: field("path"),
                        reason: "a path needs at least one point after the centre",
                    },
                    PathError::NonFinite(j) => SimError::InvalidField {
                        field: field(&format!("path[{}]", j.saturating_sub(1))),
                        reason: "must be finite",
                    },
                    // Segment j ends at path[j] (the centre is point 0), the closing one
                    // of a loop at the centre: its last point repeats the centre.
                    PathError::ZeroLength(j) => SimError::InvalidField {
                        field: field(&format!("path[{}]", j.min(last.saturating_sub(1)))),
                        reason: "repeats the point before it (a path segment of length 0; looping, the last point may not be the centre)",
                    },
                    PathError::Speed => SimError::InvalidField {
                        field: field("speed"),
                        reason: "must be a finite number > 0",
                    },
                }
            })?;
            ObstacleMotion::Path(path)
        }
        (None, None) => {
            if let Some((key, _)) = [("speed", o.speed.is_some()), ("loop", o.looping.is_some())]
                .into_iter()
                .find(|(_, given)| *given)
            {
                return Err(SimError::InvalidField {
                    field: field(key),
                    reason: "speed and loop belong to a path; this obstacle has none",
                });
            }
            ObstacleMotion::Fixed
        }
    };
    Ok(Obstacle {
        centre,
        radius: o.radius,
        safety_distance: safety,
        motion,
    })
}

/// `[tow]`: the towfish by name (default: the leader), the route, the cables, the depressor.
fn tow(t: RawTow, names: &[&str], vehicles: &[VehicleSpec]) -> Result<TowSpec, SimError> {
    use crate::tow::{Route, RouteError, SecondaryCable};
    use towfleet_dynamics::{CableParams, EndBody};
    let towfish = match &t.towfish {
        Some(n) => names
            .iter()
            .position(|m| m == n)
            .ok_or_else(|| SimError::UnknownVehicle {
                field: "tow.towfish".into(),
                name: n.clone(),
            })?,
        None => {
            vehicles
                .iter()
                .position(|v| v.role == Role::Leader)
                .ok_or(SimError::InvalidField {
                    field: "tow.towfish".into(),
                    reason: "no vehicle has role 'leader': name the towfish",
                })?
        }
    };
    let rho = t
        .water_density
        .unwrap_or(towfleet_dynamics::SEA_WATER_DENSITY);
    let route = Route::new(
        t.ship.route.iter().map(|p| xy(*p)).collect(),
        t.ship.speed,
        t.ship.turn_radius.unwrap_or(0.0),
    )
    .map_err(|e| match e {
        RouteError::TooFewPoints => SimError::InvalidField {
            field: "tow.ship.route".into(),
            reason: "a route needs at least two points",
        },
        RouteError::NonFinite(k) => SimError::InvalidField {
            field: format!("tow.ship.route[{k}]"),
            reason: "must be finite",
        },
        RouteError::ZeroLength(k) => SimError::InvalidField {
            field: format!("tow.ship.route[{}]", k + 1),
            reason: "repeats the point before it",
        },
        RouteError::Speed => invalid_value(
            "tow.ship.speed".into(),
            t.ship.speed,
            "must be a finite number > 0",
        ),
        RouteError::TurnRadius => invalid_value(
            "tow.ship.turn_radius".into(),
            t.ship.turn_radius.unwrap_or(f64::NAN),
            "must be a finite number ≥ 0",
        ),
    })?;
    let d = CableParams::default();
    let params = |c: &RawCable| CableParams {
        length: c.length,
        axial_stiffness: c.axial_stiffness.unwrap_or(d.axial_stiffness),
        mass_per_length: c.mass_per_length.unwrap_or(d.mass_per_length),
        diameter: c.diameter.unwrap_or(d.diameter),
        normal_drag: c.normal_drag.unwrap_or(d.normal_drag),
        tangential_drag: c.tangential_drag.unwrap_or(d.tangential_drag),
        added_mass: c.added_mass.unwrap_or(d.added_mass),
        axial_damping: c.axial_damping.unwrap_or(d.axial_damping),
        water_density: rho,
        gravity: d.gravity,
    };
    let checked = |section: &str, c: &RawCable| -> Result<CableParams, SimError> {
        let p = params(c);
        p.validate().map_err(|source| SimError::Vehicle {
            vehicle: "tow".into(),
            field: format!("tow.{section}"),
            source,
        })?;
        Ok(p)
    };
    let segments = |section: &str, c: &RawCable| -> Result<usize, SimError> {
        let n = c.segments.unwrap_or(DEFAULT_CABLE_SEGMENTS);
        if n == 0 || n > limits::MAX_CABLE_SEGMENTS {
            return Err(invalid_value(
                format!("tow.{section}.segments"),
                n as f64,
                "must be between 1 and MAX_CABLE_SEGMENTS (10000)",
            ));
        }
        Ok(n)
    };
    if let Some(m) = &t.primary.model
        && m.0 != SecondaryKind::Lumped
    {
        return Err(SimError::InvalidField {
            field: "tow.primary.model".into(),
            reason: "the primary cable is a lumped-mass cable (model = \"lumped\")",
        });
    }
    t.primary.refuse_others("primary", LUMPED_FIELDS)?;
    let primary = checked("primary", &t.primary)?;
    let primary_segments = segments("primary", &t.primary)?;
    let sc = &t.secondary;
    let secondary = match sc.model.as_ref().map_or(SecondaryKind::Lumped, |m| m.0) {
        SecondaryKind::Lumped => {
            sc.refuse_others("secondary", LUMPED_FIELDS)?;
            SecondaryCable::Lumped {
                params: checked("secondary", sc)?,
                segments: segments("secondary", sc)?,
            }
        }
        SecondaryKind::Spring => {
            sc.refuse_others("secondary", &["stiffness", "damping"])?;
            let stiffness = sc.stiffness.ok_or(SimError::InvalidField {
                field: "tow.secondary".into(),
                reason: "a spring cable needs `stiffness` (N/m)",
            })?;
            let damping = sc.damping.unwrap_or(0.0);
            if !(stiffness.is_finite() && stiffness > 0.0) {
                return Err(invalid_value(
                    "tow.secondary.stiffness".into(),
                    stiffness,
                    "must be a finite number > 0",
                ));
            }
            if !(damping.is_finite() && damping >= 0.0) {
                return Err(invalid_value(
                    "tow.secondary.damping".into(),
                    damping,
                    "must be a finite number ≥ 0",
                ));
            }
            SecondaryCable::SpringDamper {
                length: sc.length,
                stiffness,
                damping,
            }
        }
        SecondaryKind::Inextensible => {
            sc.refuse_others("secondary", &["diameter", "normal_drag"])?;
            let p = params(sc);
            SecondaryCable::Inextensible {
                length: sc.length,
                diameter: p.diameter,
                normal_drag: p.normal_drag,
                water_density: rho,
            }
        }
    };
    if !(sc.length.is_finite() && sc.length > 0.0) {
        return Err(invalid_value(
            "tow.secondary.length".into(),
            sc.length,
            "must be a finite number > 0",
        ));
    }
    let dep = &t.depressor;
    let depressor = EndBody {
        mass: dep.mass.unwrap_or(DEFAULT_DEPRESSOR_MASS),
        wet_weight: dep.wet_weight.unwrap_or(DEFAULT_DEPRESSOR_WET_WEIGHT),
        drag_area: dep.drag_area.unwrap_or(DEFAULT_DEPRESSOR_DRAG_AREA),
    };
    let (ship0, _) = route.state_at(0.0);
    let depressor_start = match dep.initial {
        Some(Nums(p, _)) => nalgebra::Vector3::new(p[0], p[1], p[2]),
        // Hanging below the ship at 0.9 of the primary cable's length.
        None => nalgebra::Vector3::new(ship0.x, ship0.y, 0.9 * primary.length),
    };
    Ok(TowSpec {
        towfish,
        depth: t.depth,
        route,
        primary,
        primary_segments,
        depressor,
        depressor_start,
        secondary,
        settle: t.settle.unwrap_or(DEFAULT_TOW_SETTLE),
        reach_fraction: t.reach_fraction.unwrap_or(DEFAULT_REACH_FRACTION),
    })
}

/// Segments of a lumped-mass cable when `segments` is left out (20).
pub const DEFAULT_CABLE_SEGMENTS: usize = 20;
/// The depressor's mass with added mass when left out (500 kg).
pub const DEFAULT_DEPRESSOR_MASS: f64 = 500.0;
/// The depressor's wet weight when left out (3000 N).
pub const DEFAULT_DEPRESSOR_WET_WEIGHT: f64 = 3000.0;
/// The depressor's drag area C_d·A when left out (0.3 m²).
pub const DEFAULT_DEPRESSOR_DRAG_AREA: f64 = 0.3;
/// The cables' settling time before the run when left out (60 s).
pub const DEFAULT_TOW_SETTLE: f64 = 60.0;
/// The fraction of the secondary cable's horizontal reach the tether keeps when left out (0.95).
pub const DEFAULT_REACH_FRACTION: f64 = 0.95;

/// Which table a raw shape comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ShapeKind {
    Polygon,
    Polyline,
}

impl ShapeKind {
    fn table(self) -> &'static str {
        match self {
            ShapeKind::Polygon => "polygons",
            ShapeKind::Polyline => "polylines",
        }
    }
}

/// The inline points of every polygon and polyline (already capped by `check_counts`).
fn inline_points(raw: &RawScenario) -> usize {
    raw.polygons
        .iter()
        .chain(&raw.polylines)
        .map(|r| r.points.as_ref().map_or(0, Vec::len))
        .sum()
}

/// The points of a `points_file` (m) and the 1-based line of each: rows `x,y`, blank lines
/// skipped, and a first non-blank line that is not two numbers taken as a header.
fn read_points(path: &Path, field: &str) -> Result<(Vec<Vector2<f64>>, Vec<usize>), SimError> {
    let shown = path.display().to_string();
    let failed = |line: Option<usize>, reason: String| SimError::PointsFile {
        field: field.to_string(),
        path: shown.clone(),
        line,
        reason,
    };
    let text = read_bounded(path, &shown).map_err(|e| {
        failed(
            None,
            match e {
                ConfigError::Io { source, .. } => format!("cannot read: {source}"),
                ConfigError::NotAFile { kind, .. } => {
                    format!("cannot read: not a regular file ({kind})")
                }
                ConfigError::TooLarge { size, limit, .. } => format!(
                    "cannot read: {size} bytes or more, above the {limit}-byte limit of a points file"
                ),
                other => other.to_string(),
            },
        )
    })?;
    let mut points = Vec::new();
    let mut lines = Vec::new();
    let mut header_allowed = true;
    for (l, raw_line) in text.lines().enumerate() {
        let line = raw_line.trim_start_matches('\u{feff}').trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed = match fields.as_slice() {
            [x, y] => x.parse::<f64>().ok().zip(y.parse::<f64>().ok()),
            _ => None,
        };
        let Some((x, y)) = parsed else {
            if header_allowed {
                header_allowed = false;
                continue;
            }
            return Err(failed(
                Some(l + 1),
                format!("`{line}` is not a point: expected two numbers `x,y` (m)"),
            ));
        };
        header_allowed = false;
        for (axis, v) in [("x", x), ("y", y)] {
            limits::COORDINATE
                .check(axis, v)
                .map_err(|e| failed(Some(l + 1), e.to_string()))?;
        }
        points.push(Vector2::new(x, y));
        lines.push(l + 1);
    }
    Ok((points, lines))
}

/// A `[[polygons]]` or `[[polylines]]` table as a shape; `points` counts the points read so
/// far against [`limits::MAX_SHAPE_POINTS`].
fn shape(
    kind: ShapeKind,
    k: usize,
    r: &RawShape,
    dir: &Path,
    points: &mut usize,
) -> Result<ShapeObstacle, SimError> {
    let base = format!("{}[{k}]", kind.table());
    let (list, file) = match (&r.points, &r.points_file) {
        (Some(_), Some(_)) => {
            return Err(invalid_value(
                format!("{base}.points_file"),
                f64::NAN,
                "give either points or points_file, not both",
            ));
        }
        (None, None) => {
            return Err(invalid_value(
                base,
                f64::NAN,
                "needs its points: `points = [[x, y], ...]` (m) or `points_file` (a CSV of x,y rows, m)",
            ));
        }
        (Some(p), None) => (p.iter().map(|v| xy(*v)).collect::<Vec<_>>(), None),
        (None, Some(f)) => {
            let path = dir.join(f);
            let field = format!("{base}.points_file");
            let (list, lines) = read_points(&path, &field)?;
            *points += list.len();
            if *points > limits::MAX_SHAPE_POINTS {
                return Err(SimError::TooMany {
                    field,
                    what: "points in polygons and polylines",
                    count: *points,
                    limit: limits::MAX_SHAPE_POINTS,
                });
            }
            (list, Some((path.display().to_string(), lines)))
        }
    };
    let margin = r.margin.unwrap_or(DEFAULT_OBSTACLE_MARGIN);
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(invalid_value(
            format!("{base}.margin"),
            margin,
            "must be a finite number ≥ 0",
        ));
    }
    let built = match kind {
        ShapeKind::Polygon => Polygon::new(list).map(Shape::Polygon),
        ShapeKind::Polyline => Polyline::new(list).map(Shape::Polyline),
    };
    let label = match &r.name {
        Some(n) => format!("{} '{n}'", kind_name(kind)),
        None => kind_name(kind).to_string(),
    };
    let shape = built.map_err(|source| {
        // The point the error is about: a non-finite one, or the second of two equal ones (the
        // last, when it repeats the first of a polygon).
        let point = match source {
            ShapeError::NonFinite { index } => Some(index),
            ShapeError::ZeroLengthEdge { index, next } => {
                Some(if next == 0 { index } else { next })
            }
            _ => None,
        };
        match (&file, point) {
            (None, Some(i)) => SimError::Shape {
                field: format!("{base}.points[{i}]"),
                shape: label.clone(),
                source,
                at: None,
            },
            (None, None) => SimError::Shape {
                field: format!("{base}.points"),
                shape: label.clone(),
                source,
                at: None,
            },
            (Some((path, lines)), point) => SimError::Shape {
                field: format!("{base}.points_file"),
                shape: label.clone(),
                source,
                at: Some(match point.and_then(|i| lines.get(i).map(|l| (i, l))) {
                    Some((i, l)) => format!("point {i} is line {l} of {path}"),
                    None => path.clone(),
                }),
            },
        }
    })?;
    Ok(ShapeObstacle {
        name: r.name.clone(),
        shape,
        margin,
    })
}

fn kind_name(kind: ShapeKind) -> &'static str {
    match kind {
        ShapeKind::Polygon => "polygon",
        ShapeKind::Polyline => "polyline",
    }
}

fn current(c: RawCurrent) -> Result<Current, SimError> {
    let velocity = c.velocity.map_or([0.0; 2], |v| v.0);
    if c.kind.0 != CurrentKind::GaussMarkov {
        let only = [
            ("time_constant", c.time_constant),
            ("sigma", c.sigma),
            ("speed_max", c.speed_max),
        ];
        if let Some((key, v)) = only.iter().find(|(_, v)| v.is_some()) {
            return Err(invalid_value(
                format!("current.{key}"),
                v.unwrap_or(f64::NAN),
                "applies to a gauss-markov current only",
            ));
        }
        if c.seed.is_some() {
            return Err(invalid_value(
                "current.seed".into(),
                f64::NAN,
                "applies to a gauss-markov current only",
            ));
        }
    }
    Ok(match c.kind.0 {
        CurrentKind::None => Current::None,
        CurrentKind::Constant => {
            for (i, x) in velocity.iter().enumerate() {
                if !x.is_finite() {
                    return Err(invalid_value(
                        format!("current.velocity[{i}]"),
                        *x,
                        "must be finite",
                    ));
                }
            }
            Current::Constant(Vector2::new(velocity[0], velocity[1]))
        }
        CurrentKind::GaussMarkov => {
            let d = GaussMarkovCurrent::DEFAULTS;
            Current::GaussMarkov(
                GaussMarkovCurrent::new(
                    Vector2::new(velocity[0], velocity[1]),
                    c.time_constant.unwrap_or(d.time_constant),
                    c.sigma.unwrap_or(d.sigma),
                    c.speed_max.unwrap_or(d.speed_max),
                    c.seed.unwrap_or(d.seed),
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
                    _ => SimError::InvalidValue {
                        field: "current".into(),
                        value: f64::NAN,
                        reason: "invalid",
                    },
                })?,
            )
        }
    })
}

fn stack(levels: Vec<RawLevel>, registry: &Registry) -> Result<StackSpec, SimError> {
    let known = || registry.names().collect::<Vec<_>>().join(", ");
    let mut spec = StackSpec::new();
    for (l, level) in levels.iter().enumerate() {
        if level.tasks.is_empty() {
            return Err(SimError::EmptyLevel {
                field: format!("stack[{l}].tasks"),
                level: l,
            });
        }
        let mut sources = Vec::with_capacity(level.tasks.len());
        for (t, task) in level.tasks.iter().enumerate() {
            let at = format!("stack[{l}].tasks[{t}]");
            let (name, table) = match task {
                toml::Value::String(s) => (s.as_str(), None),
                toml::Value::Table(tab) => match tab.get("type") {
                    Some(toml::Value::String(s)) => (s.as_str(), Some(tab)),
                    Some(_) => {
                        return Err(SimError::TaskParameter {
                            field: format!("{at}.type"),
                            message: "the task's `type` must be a string".into(),
                        });
                    }
                    None => {
                        return Err(SimError::TaskParameter {
                            field: at,
                            message: "a task table needs a `type` naming the task".into(),
                        });
                    }
                },
                other => {
                    return Err(SimError::TaskParameter {
                        field: at,
                        message: format!(
                            "invalid type: {}, expected a task name or a table with `type`",
                            other.type_str()
                        ),
                    });
                }
            };
            let Some(factory) = registry.factory(name) else {
                return Err(SimError::UnknownTask {
                    field: if table.is_some() {
                        format!("{at}.type")
                    } else {
                        at
                    },
                    name: name.to_string(),
                    known: known(),
                });
            };
            let params = TaskParams::new(table);
            let source = factory(&params).map_err(|e| SimError::TaskParameter {
                field: format!("{at}.{}", e.key),
                message: format!("task `{name}`: {}", e.message),
            })?;
            if let Some((key, read)) = params.unread() {
                let expected = if read.is_empty() {
                    "it takes none".to_string()
                } else {
                    format!("expected one of {}", read.join(", "))
                };
                return Err(SimError::TaskParameter {
                    field: format!("{at}.{key}"),
                    message: format!("task `{name}` has no parameter `{key}` ({expected})"),
                });
            }
            sources.push(source);
        }
        spec.levels.push(LevelSpec {
            name: level.name.clone().unwrap_or_else(|| format!("level {l}")),
            sources,
        });
    }
    Ok(spec)
}
