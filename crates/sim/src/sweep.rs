//! Parameter sweeps and Monte Carlo repetitions over a base scenario (issue 16).
//!
//! A sweep spec (TOML, `docs/sweeps.md`) names a base scenario, values put into it for every
//! run (`[set]`), the axes to vary (any numeric field by its path: grid values, ranges, or
//! draws from a distribution) and the number of Monte Carlo repetitions of each grid point,
//! with random perturbations of the initial poses, the obstacle centres and the current.
//! [`SweepSpec`] expands it into runs; run K's scenario is the base document with K's values
//! written into it, loaded by [`config::load_str_with`] like any file, so every check and
//! error of the configuration applies.
//!
//! **Order.** Runs are numbered 0 … N−1, the Cartesian product of the axes with the first axis
//! slowest and the repetitions fastest: run K is grid point ⌊K / R⌋, repetition K mod R, and
//! the grid point's index is written in the axes' sizes with the last axis fastest.
//!
//! **Seeds.** Run K's seed is the (K+1)-th output of SplitMix64 seeded with the sweep seed s:
//! [`run_seed`]`(s, K) = mix(s + (K+1)·γ)` with γ = 0x9E3779B97F4A7C15 and `mix` SplitMix64's
//! finaliser. Each perturbation draws from its own SplitMix64 stream seeded with
//! `mix(seed_K ⊕ tag)` (tags in [`Stream`]), so turning one perturbation on or off leaves the
//! others' draws alone, and run K's draws depend on K and the sweep seed only: a run
//! computed alone (`--only K`) is bit-identical to the same run in the whole sweep.
//!
//! **Execution.** [`SweepSpec::run`] builds, runs and flattens one run into a [`Row`]; a run
//! whose scenario is rejected (a perturbation put a vehicle inside an obstacle) is a row with
//! status `invalid`, one that failed during the run (a non-finite state) `failed`: data, not
//! an error that stops the sweep. [`SweepSpec::run_chunks`] runs chunks of runs on a rayon
//! pool, each run on one thread (`simulation.threads = 1` is written into every run's scenario),
//! and hands each finished chunk to a callback (the command line writes it to a file).
//! Nothing here writes files.

use std::ops::Range;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use serde::Deserialize;

use crate::config::{self, ConfigError};
use crate::registry::Registry;
use crate::{Scenario, SimError, Summary};

mod aggregate;
mod columns;

pub use aggregate::{
    AggregateError, Aggregator, Group, Stats, aggregate, aggregate_csv, wilson_interval,
};
pub use columns::{
    Cell, CsvError, CsvTable, FlattenError, csv_field, csv_header, csv_line, flatten, to_json,
};

/// Runs per chunk when the spec gives no `chunk` (default 64).
pub const DEFAULT_CHUNK_RUNS: u64 = 64;
/// The largest number of runs a sweep may have (2⁴⁸).
pub const MAX_RUNS: u64 = 1 << 48;
/// Most values a `range` or `random` axis may generate (10⁶): an axis's values are held in
/// memory (8 bytes per component and a vector's 24 each), so a count near `MAX_RUNS` asked
/// for terabytes and aborted the process; a larger study is several sweeps, or a product of
/// axes (up to `MAX_RUNS` runs).
pub const MAX_AXIS_VALUES: u64 = 1_000_000;
/// Values of each axis whose scenario is built and validated before the sweep starts
/// (default 1,000; later values are checked when their runs are built).
pub const PREFLIGHT_VALUES: usize = 1000;
/// The default success criterion's smallest safety margin (m): −5 mm, the rounding of a
/// barrier held at its boundary by a discrete step.
pub const DEFAULT_MIN_SAFETY_MARGIN: f64 = -0.005;
/// SplitMix64's increment γ (the golden ratio's fraction in 64 bits).
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The summary fields left out of a row: `wall_time_s` depends on the machine's load, and a
/// row must be the same bits however and wherever its run is computed.
pub const SKIPPED_SUMMARY_FIELDS: &[&str] = &["wall_time_s"];

/// The columns every row starts with, before the axes.
pub const LEAD_COLUMNS: [&str; 2] = ["run", "seed"];
/// The columns after the axes, before the offsets and the summary.
pub const STATUS_COLUMNS: [&str; 2] = ["status", "success"];
/// The last column: why a run is `invalid` or `failed` (empty when `ok`).
pub const ERROR_COLUMN: &str = "error";

// ---------------------------------------------------------------------------------------------
// Seeds and random numbers

/// SplitMix64's finaliser (Steele, Lea, Flood 2014).
pub fn mix(z: u64) -> u64 {
    let mut z = z;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Run `run`'s seed in a sweep of seed `sweep_seed`: the (run+1)-th output of SplitMix64
/// seeded with `sweep_seed`.
///
/// ```
/// use towfleet_sim::sweep::{SplitMix64, run_seed};
/// let mut g = SplitMix64::new(7);
/// let third = { g.next_u64(); g.next_u64(); g.next_u64() };
/// assert_eq!(run_seed(7, 2), third);
/// ```
pub fn run_seed(sweep_seed: u64, run: u64) -> u64 {
    mix(sweep_seed.wrapping_add(run.wrapping_add(1).wrapping_mul(GOLDEN_GAMMA)))
}

/// The SplitMix64 generator (state += γ, output = mix(state)).
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix(self.state)
    }

    /// A uniform number in [0, 1): the top 53 bits of [`SplitMix64::next_u64`] · 2⁻⁵³.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The random streams of a run: each perturbation draws from its own (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Initial positions: x then y of each vehicle, in scenario order.
    Position = 1,
    /// Initial headings: one per vehicle, in scenario order.
    Heading = 2,
    /// Obstacle centres: x then y of each obstacle, in scenario order.
    Obstacle = 3,
    /// The added current's speed.
    CurrentSpeed = 4,
    /// The added current's direction.
    CurrentDirection = 5,
}

impl Stream {
    /// The generator of this stream for the run of seed `run_seed`: SplitMix64 seeded with
    /// `mix(run_seed ⊕ tag)`.
    pub fn rng(self, run_seed: u64) -> SplitMix64 {
        SplitMix64::new(mix(run_seed ^ self as u64))
    }
}

/// The tag of the sweep-level stream that draws a `random` axis's values: axis a's values are
/// SplitMix64 seeded with `mix(sweep_seed ⊕ AXIS_STREAM_TAG ⊕ a)`.
pub const AXIS_STREAM_TAG: u64 = 0xA7E5_0000_0000_0000;

/// A distribution of a random draw.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Distribution {
    /// Uniform on [low, high).
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end (> low).
        high: f64,
    },
    /// Normal with mean and standard deviation σ > 0 (Box–Muller, the cosine branch: two
    /// uniform draws per sample).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sigma: f64,
    },
}

impl Distribution {
    /// The names of the spec's `distribution` field.
    pub const NAMES: &'static [&'static str] = &["uniform", "normal"];

    /// One draw from `rng`.
    pub fn sample(&self, rng: &mut SplitMix64) -> f64 {
        match *self {
            Distribution::Uniform { low, high } => low + (high - low) * rng.next_f64(),
            Distribution::Normal { mean, sigma } => {
                let u1 = 1.0 - rng.next_f64(); // (0, 1]: ln is finite
                let u2 = rng.next_f64();
                mean + sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Errors

/// Why a sweep spec cannot be used. Every variant names the file, the line and the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// The spec or its base scenario could not be read (the message names the file).
    #[error("{0}")]
    Read(Box<ConfigError>),
    /// TOML syntax, an unknown field or a wrong type in the spec.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The spec file.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        message: String,
        /// The key path the parser's span falls on, if any ([`config::key_at`]).
        field: Option<String>,
    },
    /// A value of the spec is wrong: an unknown or non-numeric path, bad distribution
    /// parameters, an empty axis, …
    #[error("{file}:{line}: {field}: {reason}")]
    Invalid {
        /// The spec file.
        file: String,
        /// 1-based line of the field.
        line: usize,
        /// The spec's field, e.g. `axes[1].field`.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The base scenario (with `[set]` applied) does not load; the source names the base
    /// file's line and field.
    #[error("{file}:{line}: {field}: the base scenario does not load: {source}")]
    Base {
        /// The spec file.
        file: String,
        /// The line of `base` (or of the `[set]` key that caused it).
        line: usize,
        /// `base`, or the `[set]` key, e.g. `set.current.velocity`.
        field: String,
        /// The configuration's error.
        source: Box<ConfigError>,
    },
    /// A value of an axis makes an invalid scenario (found before the sweep starts).
    #[error("{file}:{line}: {field} = {value}: the scenario is invalid: {source}")]
    Axis {
        /// The spec file.
        file: String,
        /// The line of the axis's value list (`values`, `range` or `random`).
        line: usize,
        /// The axis and its target, e.g. `axes[0] (avoidance.gain)`.
        field: String,
        /// The value, as written in a row.
        value: String,
        /// The configuration's error (its file and line are the base scenario's).
        source: Box<ConfigError>,
    },
    /// A run index beyond the sweep.
    #[error("run {run} does not exist: the sweep has {runs} runs (0 to {})", runs.saturating_sub(1))]
    NoSuchRun {
        /// The index asked for.
        run: u64,
        /// The sweep's number of runs.
        runs: u64,
    },
}

impl SweepError {
    /// The spec's field the error concerns, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            SweepError::Invalid { field, .. }
            | SweepError::Base { field, .. }
            | SweepError::Axis { field, .. } => Some(field),
            SweepError::Parse { field, .. } => field.as_deref(),
            _ => None,
        }
    }

    /// The 1-based line of the spec the error points at, if any.
    pub fn line(&self) -> Option<usize> {
        match self {
            SweepError::Parse { line, .. }
            | SweepError::Invalid { line, .. }
            | SweepError::Base { line, .. }
            | SweepError::Axis { line, .. } => Some(*line),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Paths in a TOML document

/// One step of a field path: a key or an array index.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// `a.b[2].c` into its steps; `None` if malformed.
fn parse_path(path: &str) -> Option<Vec<Seg>> {
    let mut segs = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(b) => (&part[..b], &part[b..]),
            None => (part, ""),
        };
        if key.is_empty()
            || !key
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return None;
        }
        segs.push(Seg::Key(key.to_string()));
        while !rest.is_empty() {
            let close = rest.find(']')?;
            let idx = rest.get(1..close)?.parse::<usize>().ok()?;
            if !rest.starts_with('[') {
                return None;
            }
            segs.push(Seg::Index(idx));
            rest = &rest[close + 1..];
        }
    }
    Some(segs)
}

fn path_text(segs: &[Seg]) -> String {
    let mut s = String::new();
    for seg in segs {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Why a path does not lead to a value.
fn walk_error(segs: &[Seg], at: usize, v: Option<&toml::Value>) -> String {
    let prefix = path_text(&segs[..=at]);
    match (&segs[at], v) {
        (Seg::Index(i), Some(toml::Value::Array(a))) => format!(
            "{prefix} does not exist in the base scenario (the array has {} items, index {i})",
            a.len()
        ),
        (Seg::Index(_), Some(other)) => format!(
            "{} is {}, not an array",
            path_text(&segs[..at]),
            type_name(other)
        ),
        (Seg::Key(_), Some(other)) if !matches!(other, toml::Value::Table(_)) => format!(
            "{} is {}, not a table",
            path_text(&segs[..at]),
            type_name(other)
        ),
        _ => format!(
            "{prefix} does not exist in the base scenario (give it a value there or in [set])"
        ),
    }
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

fn lookup<'a>(doc: &'a toml::Table, segs: &[Seg]) -> Result<&'a toml::Value, String> {
    let Some(Seg::Key(first)) = segs.first() else {
        return Err("a path starts with a key".into());
    };
    let mut v = doc.get(first).ok_or_else(|| walk_error(segs, 0, None))?;
    for (i, seg) in segs.iter().enumerate().skip(1) {
        let next = match (seg, v) {
            (Seg::Key(k), toml::Value::Table(t)) => t.get(k),
            (Seg::Index(j), toml::Value::Array(a)) => a.get(*j),
            _ => None,
        };
        v = next.ok_or_else(|| walk_error(segs, i, Some(v)))?;
    }
    Ok(v)
}

fn lookup_mut<'a>(doc: &'a mut toml::Table, segs: &[Seg]) -> Option<&'a mut toml::Value> {
    let Some(Seg::Key(first)) = segs.first() else {
        return None;
    };
    let mut v = doc.get_mut(first)?;
    for seg in &segs[1..] {
        v = match (seg, v) {
            (Seg::Key(k), toml::Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(j), toml::Value::Array(a)) => a.get_mut(*j)?,
            _ => return None,
        };
    }
    Some(v)
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Writes `x` into `slot`, as an integer if the slot holds one and `x` is integral.
fn put_number(slot: &mut toml::Value, x: f64) {
    *slot = match slot {
        toml::Value::Integer(_) if x.fract() == 0.0 && x.abs() < 9.0e15 => {
            toml::Value::Integer(x as i64)
        }
        _ => toml::Value::Float(x),
    };
}

/// How many numbers a path leads to: 1 for a number, n for an array of n numbers.
fn numeric_width(v: &toml::Value, path: &str) -> Result<usize, String> {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => Ok(1),
        toml::Value::Array(a) if !a.is_empty() && a.iter().all(|x| number(x).is_some()) => {
            Ok(a.len())
        }
        toml::Value::Array(_) => Err(format!(
            "{path} is an array that is not all numbers, not a numeric field"
        )),
        other => Err(format!(
            "{path} is {} in the base scenario, not a numeric field",
            type_name(other)
        )),
    }
}

/// `(cos θ, sin θ)` of θ in degrees, exact at multiples of 90°.
fn cos_sin_deg(deg: f64) -> (f64, f64) {
    let r = deg.rem_euclid(360.0);
    match r {
        0.0 => (1.0, 0.0),
        90.0 => (0.0, 1.0),
        180.0 => (-1.0, 0.0),
        270.0 => (0.0, -1.0),
        _ => {
            let (s, c) = deg.to_radians().sin_cos();
            (c, s)
        }
    }
}

/// Deep merge: tables merged key by key, anything else replaced.
fn merge(into: &mut toml::Table, from: &toml::Table) {
    for (k, v) in from {
        match (into.get_mut(k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            _ => {
                into.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The dotted paths of the leaves of a `[set]` table (`set.current.kind`, …).
fn leaves(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in t {
        let p = format!("{prefix}.{k}");
        match v {
            toml::Value::Table(inner) if !inner.is_empty() => leaves(&p, inner, out),
            _ => out.push(p),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The raw spec

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    name: Option<String>,
    #[serde(default)]
    #[allow(
        dead_code,
        reason = "documentation field, kept so that specs may carry it"
    )]
    description: String,
    base: String,
    seed: Option<u64>,
    repetitions: Option<u64>,
    chunk: Option<u64>,
    set: Option<toml::Table>,
    #[serde(default)]
    axes: Vec<RawAxis>,
    perturb: Option<RawPerturb>,
    success: Option<RawSuccess>,
    plot: Option<RawPlot>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    field: String,
    name: Option<String>,
    polar: Option<String>,
    values: Option<Vec<toml::Value>>,
    range: Option<RawRange>,
    random: Option<RawRandom>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRange {
    from: toml::Value,
    to: toml::Value,
    count: u64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRandom {
    distribution: String,
    low: Option<toml::Value>,
    high: Option<toml::Value>,
    mean: Option<toml::Value>,
    sigma: Option<toml::Value>,
    count: u64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDist {
    distribution: String,
    low: Option<f64>,
    high: Option<f64>,
    mean: Option<f64>,
    sigma: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPerturb {
    initial_position: Option<RawDist>,
    initial_heading: Option<RawDist>,
    obstacle_centre: Option<RawDist>,
    current_speed: Option<RawDist>,
    current_direction: Option<RawDist>,
    current_seed: Option<bool>,
    vehicles: Option<Vec<String>>,
    obstacles: Option<Vec<usize>>,
    record: Option<bool>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSuccess {
    min_safety_margin: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlot {
    axes: Option<Vec<String>>,
}

// ---------------------------------------------------------------------------------------------
// The validated spec

/// Which part of a two-number field (a velocity, a position) a polar axis sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Polar {
    /// Its length (the field's unit: m/s for a velocity), keeping its direction (+x if zero).
    Length,
    /// Its direction in degrees counter-clockwise from +x, keeping its length.
    Angle,
}

impl Polar {
    /// The spec's names of the `polar` field.
    pub const NAMES: &'static [&'static str] = &["length", "angle"];

    /// The spec's name.
    pub fn name(self) -> &'static str {
        match self {
            Polar::Length => "length",
            Polar::Angle => "angle",
        }
    }
}

/// One axis of the sweep: a field and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Its name (the column of a scalar axis; default the field path, with `.length` or
    /// `.angle` for a polar axis).
    pub name: String,
    /// The field path in the scenario, e.g. `obstacles[1].centre`.
    pub field: String,
    /// For a two-number field set in polar form, which part.
    pub polar: Option<Polar>,
    /// The values; each as many numbers as the axis is wide (1, or the array's length).
    pub values: Vec<Vec<f64>>,
    segs: Vec<Seg>,
    /// Line of the values' key in the spec.
    line: usize,
}

impl Axis {
    /// How many numbers one value has: 1 for a scalar or polar axis, n for an array field.
    pub fn width(&self) -> usize {
        self.values.first().map_or(1, Vec::len)
    }

    /// The row columns of this axis: its name, or `name[i]` for each number of a wider one.
    pub fn columns(&self) -> Vec<String> {
        if self.width() == 1 {
            vec![self.name.clone()]
        } else {
            (0..self.width())
                .map(|i| format!("{}[{i}]", self.name))
                .collect()
        }
    }
}

/// The random perturbations of every run (each drawn from the run's own seed).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Perturbations {
    /// Added to each selected vehicle's initial x and y (m), independently.
    pub initial_position: Option<Distribution>,
    /// Added to each selected vehicle's initial heading (rad; the result wrapped to (−π, π]).
    pub initial_heading: Option<Distribution>,
    /// Added to each selected obstacle's centre x and y (m), independently; a moving
    /// obstacle's whole path moves with it.
    pub obstacle_centre: Option<Distribution>,
    /// The speed of a current added to `current.velocity` (m/s).
    pub current_speed: Option<Distribution>,
    /// Its direction (degrees counter-clockwise from +x; default uniform on [0, 360)).
    pub current_direction: Option<Distribution>,
    /// Whether a Gauss–Markov current's `seed` is the run's seed.
    pub current_seed: bool,
    /// The vehicles perturbed (indices, scenario order): default all.
    pub vehicles: Vec<usize>,
    /// The obstacles perturbed (indices): default all.
    pub obstacles: Vec<usize>,
    /// Whether the drawn offsets are columns of the rows (`offset.<field>`; default true).
    pub record: bool,
}

/// When a run counts as a success.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Success {
    /// The smallest safety margin allowed (m, default [`DEFAULT_MIN_SAFETY_MARGIN`]).
    pub min_safety_margin: f64,
}

impl Default for Success {
    fn default() -> Self {
        Success {
            min_safety_margin: DEFAULT_MIN_SAFETY_MARGIN,
        }
    }
}

impl Success {
    /// A run's verdict: it ran (`ok`), its leader reached the target, and no vehicle came
    /// closer to an obstacle than its safety distance less `min_safety_margin` (a scene
    /// without obstacles has no margin, and passes that part).
    pub fn judge(&self, s: &Summary) -> bool {
        s.reached_target
            && s.min_safety_margin_m
                .is_none_or(|m| m >= self.min_safety_margin)
    }
}

/// One run of a sweep: where it sits in the grid, its seed and its axis values.
#[derive(Clone, Debug, PartialEq)]
pub struct RunPlan {
    /// The run's index K.
    pub run: u64,
    /// Its grid point ⌊K / R⌋.
    pub point: u64,
    /// Its repetition K mod R.
    pub repetition: u64,
    /// Its seed ([`run_seed`]).
    pub seed: u64,
    /// Each axis's value index.
    pub indices: Vec<usize>,
}

/// A run's status in its row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// It ran to the end.
    Ok,
    /// Its scenario was rejected (the `error` column says why).
    Invalid,
    /// It stopped with an error during the run (a non-finite state).
    Failed,
}

impl Status {
    /// `ok`, `invalid` or `failed`.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Invalid => "invalid",
            Status::Failed => "failed",
        }
    }
}

/// One run's row: its cells in the order of [`SweepSpec::header`].
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The run's index.
    pub run: u64,
    /// How it ended.
    pub status: Status,
    /// The cells.
    pub cells: Vec<Cell>,
}

impl Row {
    /// The CSV line (with its `\n`).
    pub fn csv(&self) -> String {
        csv_line(&self.cells)
    }
}

/// Counters shared with a running [`SweepSpec::run_chunks`]: set `stop` to stop after the
/// chunks under way; `runs_done` counts finished runs.
#[derive(Debug, Default)]
pub struct Control {
    /// Stop starting chunks.
    pub stop: AtomicBool,
    /// Runs finished so far.
    pub runs_done: AtomicU64,
}

/// A parsed and checked sweep spec: see the module docs.
#[derive(Clone, Debug)]
pub struct SweepSpec {
    /// The sweep's name (default: the spec file's stem).
    pub name: String,
    /// The spec file, as errors name it.
    pub origin: String,
    /// The base scenario file, as errors name it.
    pub base_origin: String,
    /// The sweep seed.
    pub seed: u64,
    /// Monte Carlo repetitions of each grid point.
    pub repetitions: u64,
    /// Runs per chunk.
    pub chunk_runs: u64,
    /// The axes, first slowest.
    pub axes: Vec<Axis>,
    /// The perturbations.
    pub perturb: Perturbations,
    /// The success criterion.
    pub success: Success,
    /// The axes of the plot (indices into `axes`; one or two scalar axes).
    pub plot_axes: Vec<usize>,
    text: String,
    base_text: String,
    /// The base document with `[set]` and `simulation.threads = 1`.
    doc: toml::Table,
    /// `[set]` leaves and their spec lines.
    set_keys: Vec<(String, usize)>,
    registry: Registry,
    header: Vec<String>,
    /// The summary's column names, in the header's order.
    summary_columns: Vec<String>,
    offset_columns: Vec<String>,
    warnings: Vec<String>,
    hash: u64,
}

/// A relative `points_file` of the base's `[[polygons]]` and `[[polylines]]` made absolute
/// from the base scenario's folder (`base_origin`'s parent), where `towfleet run` of the base
/// reads it: a sweep's runs, and the scenarios `--write-scenario` prints, then read the same
/// file from any directory.
/// Returns the files, in the base's order.
fn anchor_points_files(doc: &mut toml::Table, base_origin: &str) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    let dir = Path::new(base_origin)
        .parent()
        .unwrap_or_else(|| Path::new(""));
    for key in ["polygons", "polylines"] {
        let Some(toml::Value::Array(items)) = doc.get_mut(key) else {
            continue;
        };
        for item in items {
            if let toml::Value::Table(t) = item
                && let Some(toml::Value::String(file)) = t.get_mut("points_file")
                && Path::new(file.as_str()).is_relative()
            {
                let joined = dir.join(file.as_str());
                let full = std::path::absolute(&joined).unwrap_or(joined);
                *file = full.to_string_lossy().into_owned();
            }
            if let toml::Value::Table(t) = item
                && let Some(toml::Value::String(file)) = t.get("points_file")
            {
                files.push(std::path::PathBuf::from(file));
            }
        }
    }
    files
}

/// FNV-1a, 64 bits.
fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01B3);
        }
        // A separator, so that ("ab", "c") and ("a", "bc") differ.
        h ^= 0xFF;
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

impl SweepSpec {
    /// Loads a spec file and its base scenario (`base`, relative to the spec's folder) with
    /// the built-in task sources.
    ///
    /// # Errors
    ///
    /// See [`SweepError`]: every error names the spec file, line and field.
    pub fn load_file(path: &Path) -> Result<SweepSpec, SweepError> {
        Self::load_file_with(&Registry::builtin(), path)
    }

    /// As [`SweepSpec::load_file`], with the task sources of `registry`.
    ///
    /// # Errors
    ///
    /// See [`SweepError`].
    pub fn load_file_with(registry: &Registry, path: &Path) -> Result<SweepSpec, SweepError> {
        let origin = path.display().to_string();
        let text =
            config::read_bounded(path, &origin).map_err(|e| SweepError::Read(Box::new(e)))?;
        let raw = Self::raw(&text, &origin)?;
        let base_path = path
            .parent()
            .unwrap_or_else(|| Path::new(""))
            .join(&raw.base);
        let base_origin = base_path.display().to_string();
        let base_text = config::read_bounded(&base_path, &base_origin).map_err(|e| {
            let line = config::locate(&text, "base");
            SweepError::Invalid {
                file: origin.clone(),
                line,
                field: "base".into(),
                reason: e.to_string(),
            }
        })?;
        let name = raw.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned())
        });
        Self::build(registry, raw, name, text, origin, base_text, base_origin)
    }

    /// A spec from its text and its base scenario's text (`origin` and `base_origin` name them
    /// in errors; the spec's `base` is not read). The name defaults to `sweep`.
    ///
    /// # Errors
    ///
    /// See [`SweepError`].
    pub fn from_texts(
        registry: &Registry,
        text: &str,
        origin: &str,
        base_text: &str,
        base_origin: &str,
    ) -> Result<SweepSpec, SweepError> {
        let raw = Self::raw(text, origin)?;
        let name = raw.name.clone().unwrap_or_else(|| "sweep".into());
        Self::build(
            registry,
            raw,
            name,
            text.to_string(),
            origin.to_string(),
            base_text.to_string(),
            base_origin.to_string(),
        )
    }

    fn raw(text: &str, origin: &str) -> Result<RawSpec, SweepError> {
        toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| config::line_col(text, s.start));
            SweepError::Parse {
                file: origin.to_string(),
                line,
                column,
                message: e.message().trim().to_string(),
                field: e.span().and_then(|s| config::key_at(text, s.start)),
            }
        })
    }

    fn invalid(&self, field: &str, reason: impl Into<String>) -> SweepError {
        SweepError::Invalid {
            file: self.origin.clone(),
            line: config::locate(&self.text, field),
            field: field.to_string(),
            reason: reason.into(),
        }
    }

    #[allow(
        clippy::too_many_lines,
        reason = "one pass over the spec's sections, in order"
    )]
    fn build(
        registry: &Registry,
        raw: RawSpec,
        name: String,
        text: String,
        origin: String,
        base_text: String,
        base_origin: String,
    ) -> Result<SweepSpec, SweepError> {
        let mut spec = SweepSpec {
            name,
            origin,
            base_origin,
            seed: raw.seed.unwrap_or(0),
            repetitions: raw.repetitions.unwrap_or(1),
            chunk_runs: raw.chunk.unwrap_or(DEFAULT_CHUNK_RUNS),
            axes: Vec::new(),
            perturb: Perturbations {
                record: true,
                ..Perturbations::default()
            },
            success: Success::default(),
            plot_axes: Vec::new(),
            text,
            base_text,
            doc: toml::Table::new(),
            set_keys: Vec::new(),
            registry: registry.clone(),
            header: Vec::new(),
            summary_columns: Vec::new(),
            offset_columns: Vec::new(),
            warnings: Vec::new(),
            hash: 0,
        };
        spec.hash = fnv1a(&[
            b"towfleet-sweep-1",
            env!("CARGO_PKG_VERSION").as_bytes(),
            spec.text.as_bytes(),
            spec.base_text.as_bytes(),
        ]);
        if spec.repetitions == 0 {
            return Err(spec.invalid("repetitions", "must be at least 1"));
        }
        if spec.chunk_runs == 0 {
            return Err(spec.invalid("chunk", "must be at least 1 run"));
        }
        // The base document, with `[set]` and one thread per run.
        let mut doc: toml::Table = match spec.base_text.parse() {
            Ok(d) => d,
            Err(_) => {
                let e = config::load_str_with(registry, &spec.base_text, &spec.base_origin)
                    .err()
                    .unwrap_or(ConfigError::Parse {
                        file: spec.base_origin.clone(),
                        line: 1,
                        column: 1,
                        message: "not a TOML document".into(),
                        field: None,
                    });
                return Err(spec.base_error("base", e));
            }
        };
        if let Some(set) = &raw.set {
            let mut keys = Vec::new();
            leaves("set", set, &mut keys);
            spec.set_keys = keys
                .into_iter()
                .map(|k| {
                    let line = config::locate(&spec.text, &k);
                    (k, line)
                })
                .collect();
            merge(&mut doc, set);
        }
        let files = anchor_points_files(&mut doc, &spec.base_origin);
        if !files.is_empty() {
            // The points files are part of the base: a folder computed with other contents
            // is another sweep's (a restart must not mix the two).
            // Read as the scenario reads them (a regular file, bounded): `fs::read` of a FIFO
            // blocked the sweep for good. A file that cannot be read hashes as empty; the
            // base's load just below reports it.
            let contents: Vec<Vec<u8>> = files
                .iter()
                .map(|f| {
                    config::read_bounded(f, &f.display().to_string())
                        .map(String::into_bytes)
                        .unwrap_or_default()
                })
                .collect();
            let before = spec.hash.to_le_bytes();
            let mut parts: Vec<&[u8]> = vec![&before];
            parts.extend(contents.iter().map(Vec::as_slice));
            spec.hash = fnv1a(&parts);
        }
        let simulation = doc
            .entry("simulation")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = simulation {
            t.insert("threads".into(), toml::Value::Integer(1));
        }
        spec.doc = doc;
        // The base with `[set]` must load before anything else is judged.
        let base = spec.load_doc(&spec.doc).map_err(|e| {
            let (field, _) = spec.attribute(&e);
            spec.base_error(&field, e)
        })?;
        spec.warnings = base.warnings();
        for (a, ra) in raw.axes.iter().enumerate() {
            let axis = spec.axis(a, ra)?;
            spec.axes.push(axis);
        }
        spec.check_overlaps()?;
        let runs = spec
            .axes
            .iter()
            .try_fold(spec.repetitions, |n, a| {
                n.checked_mul(a.values.len() as u64)
            })
            .filter(|&n| n <= MAX_RUNS);
        if runs.is_none() {
            // Name what makes it too large: the repetitions alone, or the axes' product.
            let field = if spec.repetitions > MAX_RUNS || spec.axes.is_empty() {
                "repetitions"
            } else {
                "axes"
            };
            return Err(spec.invalid(
                field,
                format!(
                    "the sweep has more than {MAX_RUNS} runs (2^48: repetitions {} times the axes' values)",
                    spec.repetitions
                ),
            ));
        }
        spec.perturb = spec.perturbations(raw.perturb.unwrap_or_default(), &base)?;
        if let Some(s) = raw.success.and_then(|s| s.min_safety_margin) {
            if !s.is_finite() {
                return Err(spec.invalid("success.min_safety_margin", "must be finite (m)"));
            }
            spec.success.min_safety_margin = s;
        }
        spec.plot_axes = spec.plot(raw.plot.unwrap_or_default())?;
        spec.header = spec.make_header();
        spec.preflight()?;
        Ok(spec)
    }

    fn base_error(&self, field: &str, e: ConfigError) -> SweepError {
        let line = config::locate(&self.text, field);
        SweepError::Base {
            file: self.origin.clone(),
            line,
            field: field.to_string(),
            source: Box::new(e),
        }
    }

    /// Loads a document as a run's scenario would be loaded, with errors pointing at the base
    /// file's lines.
    fn load_doc(&self, doc: &toml::Table) -> Result<Scenario, ConfigError> {
        let text = toml::to_string(doc).map_err(|e| ConfigError::Parse {
            file: self.base_origin.clone(),
            line: 1,
            column: 1,
            message: e.to_string(),
            field: None,
        })?;
        self.load_text(&text)
    }

    fn load_text(&self, text: &str) -> Result<Scenario, ConfigError> {
        config::load_str_with(&self.registry, text, &self.base_origin).map_err(|e| match e {
            ConfigError::Invalid {
                file,
                field,
                source,
                ..
            } => ConfigError::Invalid {
                line: config::locate(&self.base_text, &field),
                file,
                field,
                source,
            },
            other => other,
        })
    }

    /// Which spec key set the field of a configuration error: `(spec field, description)`.
    fn attribute(&self, e: &ConfigError) -> (String, String) {
        let ConfigError::Invalid { field, .. } = e else {
            return ("base".into(), String::new());
        };
        let touches = |a: &str, b: &str| {
            a == b
                || b.strip_prefix(a).is_some_and(|r| r.starts_with(['.', '[']))
                || a.strip_prefix(b).is_some_and(|r| r.starts_with(['.', '[']))
        };
        for (a, axis) in self.axes.iter().enumerate() {
            if touches(&axis.field, field) {
                return (
                    format!("axes[{a}]"),
                    format!("set by axes[{a}] '{}'", axis.name),
                );
            }
        }
        for (k, _) in &self.set_keys {
            if touches(k.trim_start_matches("set."), field) {
                return (k.clone(), format!("set by {k}"));
            }
        }
        ("base".into(), String::new())
    }

    fn axis(&self, a: usize, ra: &RawAxis) -> Result<Axis, SweepError> {
        let at = |leaf: &str| format!("axes[{a}].{leaf}");
        let segs = parse_path(&ra.field).ok_or_else(|| {
            self.invalid(
                &at("field"),
                format!(
                    "'{}' is not a field path (keys and [index], e.g. obstacles[1].centre)",
                    ra.field
                ),
            )
        })?;
        if path_text(&segs) == "simulation.threads" {
            return Err(self.invalid(
                &at("field"),
                "a sweep runs each run on one thread (the runs in parallel): simulation.threads cannot vary",
            ));
        }
        let target = lookup(&self.doc, &segs).map_err(|r| self.invalid(&at("field"), r))?;
        let mut width =
            numeric_width(target, &ra.field).map_err(|r| self.invalid(&at("field"), r))?;
        let polar = match &ra.polar {
            None => None,
            Some(p) => {
                let polar = match p.as_str() {
                    "length" => Polar::Length,
                    "angle" => Polar::Angle,
                    _ => {
                        return Err(self.invalid(
                            &at("polar"),
                            format!("unknown '{p}' (expected one of length, angle)"),
                        ));
                    }
                };
                if width != 2 {
                    return Err(self.invalid(
                        &at("polar"),
                        format!(
                            "a polar axis sets a field of two numbers; {} has {width}",
                            ra.field
                        ),
                    ));
                }
                width = 1;
                Some(polar)
            }
        };
        let given = [ra.values.is_some(), ra.range.is_some(), ra.random.is_some()];
        let (key, values) = match (&ra.values, &ra.range, &ra.random) {
            (Some(v), None, None) => ("values", self.axis_values(a, v, width)?),
            (None, Some(r), None) => ("range", self.axis_range(a, r, width)?),
            (None, None, Some(r)) => ("random", self.axis_random(a, r, width)?),
            _ => {
                let n = given.iter().filter(|&&g| g).count();
                return Err(self.invalid(
                    &format!("axes[{a}]"),
                    format!("give exactly one of values, range or random ({n} given)"),
                ));
            }
        };
        let name = ra.name.clone().unwrap_or_else(|| match polar {
            Some(p) => format!("{}.{}", ra.field, p.name()),
            None => ra.field.clone(),
        });
        if name.is_empty() {
            return Err(self.invalid(&at("name"), "must not be empty"));
        }
        if let Some(b) = self.axes.iter().position(|o| o.name == name) {
            return Err(self.invalid(&at("name"), format!("axes[{b}] has the same name '{name}'")));
        }
        Ok(Axis {
            name,
            field: path_text(&segs),
            polar,
            values,
            segs,
            line: config::locate(&self.text, &at(key)),
        })
    }

    /// One number or an array of `width` numbers.
    fn vector(&self, field: &str, v: &toml::Value, width: usize) -> Result<Vec<f64>, SweepError> {
        let out = match v {
            toml::Value::Array(items) if width > 1 => {
                if items.len() != width {
                    return Err(self.invalid(
                        field,
                        format!("has {} numbers; the field has {width}", items.len()),
                    ));
                }
                let nums: Option<Vec<f64>> = items.iter().map(number).collect();
                nums.ok_or_else(|| self.invalid(field, "must be numbers"))?
            }
            other => match number(other) {
                Some(x) if width == 1 => vec![x],
                Some(_) => {
                    return Err(self.invalid(
                        field,
                        format!("the field has {width} numbers: give an array of {width}"),
                    ));
                }
                None => {
                    return Err(
                        self.invalid(field, format!("must be a number, not {}", type_name(other)))
                    );
                }
            },
        };
        if let Some(x) = out.iter().find(|x| !x.is_finite()) {
            return Err(self.invalid(field, format!("{x} is not finite")));
        }
        Ok(out)
    }

    /// A parameter that is one number for every component or one per component.
    fn broadcast(
        &self,
        field: &str,
        v: &toml::Value,
        width: usize,
    ) -> Result<Vec<f64>, SweepError> {
        match number(v) {
            Some(x) if x.is_finite() => Ok(vec![x; width]),
            _ => self.vector(field, v, width),
        }
    }

    fn axis_values(
        &self,
        a: usize,
        values: &[toml::Value],
        width: usize,
    ) -> Result<Vec<Vec<f64>>, SweepError> {
        if values.is_empty() {
            return Err(self.invalid(
                &format!("axes[{a}].values"),
                "is empty: give at least one value",
            ));
        }
        values
            .iter()
            .enumerate()
            .map(|(j, v)| self.vector(&format!("axes[{a}].values[{j}]"), v, width))
            .collect()
    }

    /// A generated axis's `count` (at `field`): at least 1, at most [`MAX_AXIS_VALUES`].
    fn check_count(&self, field: &str, count: u64) -> Result<(), SweepError> {
        if count == 0 {
            return Err(self.invalid(field, "is 0: an axis needs at least one value"));
        }
        if count > MAX_AXIS_VALUES {
            return Err(self.invalid(
                field,
                format!(
                    "{count} values, more than an axis may have ({MAX_AXIS_VALUES}, MAX_AXIS_VALUES: its values are held in memory); split the study, or make it a product of axes"
                ),
            ));
        }
        Ok(())
    }

    fn axis_range(
        &self,
        a: usize,
        r: &RawRange,
        width: usize,
    ) -> Result<Vec<Vec<f64>>, SweepError> {
        let at = |leaf: &str| format!("axes[{a}].range.{leaf}");
        self.check_count(&at("count"), r.count)?;
        let from = self.vector(&at("from"), &r.from, width)?;
        let to = self.vector(&at("to"), &r.to, width)?;
        let n = r.count;
        Ok((0..n)
            .map(|i| {
                from.iter()
                    .zip(&to)
                    .map(|(&f, &t)| {
                        if i == 0 {
                            f
                        } else if i == n - 1 {
                            t
                        } else {
                            f + (t - f) * (i as f64 / (n - 1) as f64)
                        }
                    })
                    .collect()
            })
            .collect())
    }

    fn axis_random(
        &self,
        a: usize,
        r: &RawRandom,
        width: usize,
    ) -> Result<Vec<Vec<f64>>, SweepError> {
        let at = |leaf: &str| format!("axes[{a}].random.{leaf}");
        self.check_count(&at("count"), r.count)?;
        let param = |key: &str, v: &Option<toml::Value>| -> Result<Option<Vec<f64>>, SweepError> {
            v.as_ref()
                .map(|v| self.broadcast(&at(key), v, width))
                .transpose()
        };
        let (low, high, mean, sigma) = (
            param("low", &r.low)?,
            param("high", &r.high)?,
            param("mean", &r.mean)?,
            param("sigma", &r.sigma)?,
        );
        let dists: Vec<Distribution> = (0..width)
            .map(|c| {
                let pick = |p: &Option<Vec<f64>>| p.as_ref().map(|v| v[c]);
                self.distribution(
                    &format!("axes[{a}].random"),
                    &r.distribution,
                    pick(&low),
                    pick(&high),
                    pick(&mean),
                    pick(&sigma),
                )
            })
            .collect::<Result<_, _>>()?;
        let mut rng = SplitMix64::new(mix(self.seed ^ AXIS_STREAM_TAG ^ a as u64));
        Ok((0..r.count)
            .map(|_| dists.iter().map(|d| d.sample(&mut rng)).collect())
            .collect())
    }

    /// A distribution from its name and parameters, with errors at `at.<param>`.
    fn distribution(
        &self,
        at: &str,
        name: &str,
        low: Option<f64>,
        high: Option<f64>,
        mean: Option<f64>,
        sigma: Option<f64>,
    ) -> Result<Distribution, SweepError> {
        let field = |leaf: &str| format!("{at}.{leaf}");
        let finite = |leaf: &str, x: f64| {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(self.invalid(&field(leaf), format!("{x} is not finite")))
            }
        };
        let unused = |leaf: &str, v: Option<f64>, kind: &str| match v {
            Some(_) => Err(self.invalid(
                &field(leaf),
                format!("is not a parameter of the {kind} distribution"),
            )),
            None => Ok(()),
        };
        match name {
            "uniform" => {
                unused("mean", mean, "uniform")?;
                unused("sigma", sigma, "uniform")?;
                let low = finite(
                    "low",
                    low.ok_or_else(|| self.invalid(at, "a uniform distribution needs low"))?,
                )?;
                let high = finite(
                    "high",
                    high.ok_or_else(|| self.invalid(at, "a uniform distribution needs high"))?,
                )?;
                if low >= high {
                    return Err(self.invalid(
                        &field("high"),
                        format!("must be above low ({high} ≤ {low})"),
                    ));
                }
                Ok(Distribution::Uniform { low, high })
            }
            "normal" => {
                unused("low", low, "normal")?;
                unused("high", high, "normal")?;
                let mean = finite("mean", mean.unwrap_or(0.0))?;
                let sigma = finite(
                    "sigma",
                    sigma.ok_or_else(|| self.invalid(at, "a normal distribution needs sigma"))?,
                )?;
                if sigma <= 0.0 {
                    return Err(self.invalid(&field("sigma"), format!("must be > 0 ({sigma})")));
                }
                Ok(Distribution::Normal { mean, sigma })
            }
            other => Err(self.invalid(
                &field("distribution"),
                format!(
                    "unknown '{other}' (expected one of {})",
                    Distribution::NAMES.join(", ")
                ),
            )),
        }
    }

    fn raw_dist(&self, at: &str, d: &Option<RawDist>) -> Result<Option<Distribution>, SweepError> {
        d.as_ref()
            .map(|d| self.distribution(at, &d.distribution, d.low, d.high, d.mean, d.sigma))
            .transpose()
    }

    fn check_overlaps(&self) -> Result<(), SweepError> {
        for (b, y) in self.axes.iter().enumerate() {
            for (a, x) in self.axes[..b].iter().enumerate() {
                let overlap = x.field == y.field
                    || y.field
                        .strip_prefix(&x.field)
                        .is_some_and(|r| r.starts_with(['.', '[']))
                    || x.field
                        .strip_prefix(&y.field)
                        .is_some_and(|r| r.starts_with(['.', '[']));
                let polar_pair = x.field == y.field
                    && matches!((x.polar, y.polar), (Some(p), Some(q)) if p != q);
                if overlap && !polar_pair {
                    return Err(self.invalid(
                        &format!("axes[{b}].field"),
                        format!(
                            "axes[{a}] already sets {} (only a length and an angle axis may share a field)",
                            x.field
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn perturbations(&self, p: RawPerturb, base: &Scenario) -> Result<Perturbations, SweepError> {
        let initial_position = self.raw_dist("perturb.initial_position", &p.initial_position)?;
        let initial_heading = self.raw_dist("perturb.initial_heading", &p.initial_heading)?;
        let obstacle_centre = self.raw_dist("perturb.obstacle_centre", &p.obstacle_centre)?;
        let current_speed = self.raw_dist("perturb.current_speed", &p.current_speed)?;
        let mut current_direction =
            self.raw_dist("perturb.current_direction", &p.current_direction)?;
        if current_direction.is_some() && current_speed.is_none() {
            return Err(self.invalid(
                "perturb.current_direction",
                "is the direction of the added current: give current_speed too",
            ));
        }
        if current_speed.is_some() {
            current_direction.get_or_insert(Distribution::Uniform {
                low: 0.0,
                high: 360.0,
            });
            let kind = lookup(&self.doc, &parse_path("current.kind").unwrap_or_default());
            match kind {
                Ok(toml::Value::String(k)) if k != "none" => {}
                _ => {
                    return Err(self.invalid(
                        "perturb.current_speed",
                        "the base scenario has no constant or gauss-markov current: add one, \
                         e.g. set.current = { kind = \"constant\", velocity = [0.0, 0.0] }",
                    ));
                }
            }
        }
        let current_seed = p.current_seed.unwrap_or(false);
        if current_seed {
            let kind = lookup(&self.doc, &parse_path("current.kind").unwrap_or_default());
            if !matches!(kind, Ok(toml::Value::String(k)) if k == "gauss-markov") {
                return Err(self.invalid(
                    "perturb.current_seed",
                    "the base scenario's current is not gauss-markov: it has no seed",
                ));
            }
        }
        let vehicles = match &p.vehicles {
            None => (0..base.vehicles.len()).collect(),
            Some(names) => names
                .iter()
                .enumerate()
                .map(|(j, n)| {
                    base.vehicles
                        .iter()
                        .position(|v| &v.name == n)
                        .ok_or_else(|| {
                            self.invalid(
                                &format!("perturb.vehicles[{j}]"),
                                format!("the base scenario has no vehicle '{n}'"),
                            )
                        })
                })
                .collect::<Result<Vec<_>, _>>()?,
        };
        let obstacles = match &p.obstacles {
            None => (0..base.obstacles.len()).collect(),
            Some(ks) => {
                for (j, &k) in ks.iter().enumerate() {
                    if k >= base.obstacles.len() {
                        return Err(self.invalid(
                            &format!("perturb.obstacles[{j}]"),
                            format!(
                                "the base scenario has {} obstacles (0 to {})",
                                base.obstacles.len(),
                                base.obstacles.len().saturating_sub(1)
                            ),
                        ));
                    }
                }
                ks.clone()
            }
        };
        Ok(Perturbations {
            initial_position,
            initial_heading,
            obstacle_centre,
            current_speed,
            current_direction,
            current_seed,
            vehicles,
            obstacles,
            record: p.record.unwrap_or(true),
        })
    }

    fn plot(&self, p: RawPlot) -> Result<Vec<usize>, SweepError> {
        let scalar = |a: &Axis| a.width() == 1;
        match p.axes {
            None => Ok(self
                .axes
                .iter()
                .enumerate()
                .filter(|(_, a)| scalar(a))
                .map(|(i, _)| i)
                .take(2)
                .collect()),
            Some(names) => {
                if names.len() > 2 {
                    return Err(self.invalid(
                        "plot.axes",
                        "a plot has one axis (success rate against it) or two (a heat map)",
                    ));
                }
                names
                    .iter()
                    .enumerate()
                    .map(|(j, n)| {
                        let at = format!("plot.axes[{j}]");
                        let i =
                            self.axes.iter().position(|a| &a.name == n).ok_or_else(|| {
                                self.invalid(&at, format!("no axis is named '{n}'"))
                            })?;
                        if !scalar(&self.axes[i]) {
                            return Err(self.invalid(&at, format!("axis '{n}' is not scalar")));
                        }
                        Ok(i)
                    })
                    .collect()
            }
        }
    }

    fn make_header(&mut self) -> Vec<String> {
        let mut h: Vec<String> = LEAD_COLUMNS.iter().map(|s| s.to_string()).collect();
        for a in &self.axes {
            h.extend(a.columns());
        }
        h.extend(STATUS_COLUMNS.iter().map(|s| s.to_string()));
        let p = &self.perturb;
        let mut offsets = Vec::new();
        if p.record {
            for &i in &p.vehicles {
                if p.initial_position.is_some() {
                    offsets.push(format!("offset.vehicles[{i}].initial[0]"));
                    offsets.push(format!("offset.vehicles[{i}].initial[1]"));
                }
                if p.initial_heading.is_some() {
                    offsets.push(format!("offset.vehicles[{i}].initial[2]"));
                }
            }
            if p.obstacle_centre.is_some() {
                for &k in &p.obstacles {
                    offsets.push(format!("offset.obstacles[{k}].centre[0]"));
                    offsets.push(format!("offset.obstacles[{k}].centre[1]"));
                }
            }
            if p.current_speed.is_some() {
                offsets.push("offset.current.velocity[0]".into());
                offsets.push("offset.current.velocity[1]".into());
            }
        }
        h.extend(offsets.iter().cloned());
        self.offset_columns = offsets;
        // The summary's columns depend on its type (columns.rs), and on whether the runs have a
        // tow (its block is absent otherwise): take them from a default with the parts the
        // base scenario's runs can have.
        let mut sample = Summary::default();
        let axis_on_tow = self
            .axes
            .iter()
            .any(|a| a.columns().iter().any(|c| c.starts_with("tow.")));
        if self.doc.contains_key("tow") || axis_on_tow {
            sample.tow = Some(crate::tow::TowSummary::default());
        }
        let summary: Vec<String> = flatten(&sample, SKIPPED_SUMMARY_FIELDS)
            .map(|c| c.into_iter().map(|(n, _)| n).collect())
            .unwrap_or_default();
        self.summary_columns = summary.clone();
        h.extend(summary);
        h.push(ERROR_COLUMN.into());
        h
    }

    /// Each axis value's scenario (others at their first value, no perturbation) must load.
    fn preflight(&self) -> Result<(), SweepError> {
        for (a, axis) in self.axes.iter().enumerate() {
            for (j, v) in axis.values.iter().enumerate().take(PREFLIGHT_VALUES) {
                let mut indices = vec![0; self.axes.len()];
                indices[a] = j;
                let mut doc = self.doc.clone();
                self.apply_axes(&mut doc, &indices);
                if let Err(e) = self.load_doc(&doc) {
                    let value = if v.len() == 1 {
                        format!("{}", v[0])
                    } else {
                        format!("{v:?}")
                    };
                    return Err(SweepError::Axis {
                        file: self.origin.clone(),
                        line: axis.line,
                        field: format!("axes[{a}] ({})", axis.field),
                        value,
                        source: Box::new(e),
                    });
                }
            }
        }
        Ok(())
    }

    // -----------------------------------------------------------------------------------------
    // Expansion

    /// The number of runs: the product of the axes' sizes times the repetitions.
    pub fn runs(&self) -> u64 {
        self.points() * self.repetitions
    }

    /// The number of grid points: the product of the axes' sizes (1 without axes).
    pub fn points(&self) -> u64 {
        self.axes.iter().map(|a| a.values.len() as u64).product()
    }

    /// The number of chunks: ⌈runs / chunk_runs⌉.
    pub fn chunks(&self) -> u64 {
        self.runs().div_ceil(self.chunk_runs)
    }

    /// The runs of chunk `c`.
    pub fn chunk_range(&self, c: u64) -> Range<u64> {
        let start = c.saturating_mul(self.chunk_runs).min(self.runs());
        start..(start + self.chunk_runs).min(self.runs())
    }

    /// The chunks of shard `k` of `n` (1-based `k`): every chunk c with c mod n = k − 1.
    pub fn shard_chunks(&self, k: u64, n: u64) -> Vec<u64> {
        if n == 0 || k == 0 || k > n {
            return Vec::new();
        }
        (k - 1..self.chunks()).step_by(n as usize).collect()
    }

    /// Where run `run` sits, and its seed.
    ///
    /// # Errors
    ///
    /// [`SweepError::NoSuchRun`] beyond the sweep.
    pub fn plan(&self, run: u64) -> Result<RunPlan, SweepError> {
        if run >= self.runs() {
            return Err(SweepError::NoSuchRun {
                run,
                runs: self.runs(),
            });
        }
        let point = run / self.repetitions;
        let mut rest = point;
        let mut indices = vec![0; self.axes.len()];
        for (i, a) in self.axes.iter().enumerate().rev() {
            let n = a.values.len() as u64;
            indices[i] = (rest % n) as usize;
            rest /= n;
        }
        Ok(RunPlan {
            run,
            point,
            repetition: run % self.repetitions,
            seed: run_seed(self.seed, run),
            indices,
        })
    }

    fn apply_axes(&self, doc: &mut toml::Table, indices: &[usize]) {
        // Polar pairs: the field's (length, angle) from its value, then the axes' overrides.
        let mut polar: Vec<(&Axis, Option<f64>, Option<f64>)> = Vec::new();
        for (axis, &j) in self.axes.iter().zip(indices) {
            let v = &axis.values[j];
            match axis.polar {
                None => {
                    let Some(slot) = lookup_mut(doc, &axis.segs) else {
                        continue;
                    };
                    match slot {
                        toml::Value::Array(items) => {
                            for (item, &x) in items.iter_mut().zip(v) {
                                put_number(item, x);
                            }
                        }
                        other => put_number(other, v[0]),
                    }
                }
                Some(p) => {
                    let entry = match polar.iter_mut().find(|(a, _, _)| a.field == axis.field) {
                        Some(e) => e,
                        None => {
                            polar.push((axis, None, None));
                            let last = polar.len() - 1;
                            &mut polar[last]
                        }
                    };
                    match p {
                        Polar::Length => entry.1 = Some(v[0]),
                        Polar::Angle => entry.2 = Some(v[0]),
                    }
                }
            }
        }
        for (axis, length, angle) in polar {
            let Some(toml::Value::Array(items)) = lookup_mut(doc, &axis.segs) else {
                continue;
            };
            let x = items.first().and_then(number).unwrap_or(0.0);
            let y = items.get(1).and_then(number).unwrap_or(0.0);
            let r = length.unwrap_or_else(|| x.hypot(y));
            let (c, s) = match angle {
                Some(deg) => cos_sin_deg(deg),
                None if x == 0.0 && y == 0.0 => (1.0, 0.0),
                None => {
                    let h = x.hypot(y);
                    (x / h, y / h)
                }
            };
            let (nx, ny) = (r * c, r * s);
            if let Some(i) = items.get_mut(0) {
                put_number(i, nx);
            }
            if let Some(i) = items.get_mut(1) {
                put_number(i, ny);
            }
        }
    }

    /// Adds `d` to the number at `segs` (if it is one).
    fn add(doc: &mut toml::Table, segs: &[Seg], d: f64) {
        if let Some(slot) = lookup_mut(doc, segs)
            && let Some(x) = number(slot)
        {
            put_number(slot, x + d);
        }
    }

    /// Draws run `plan`'s perturbations into `doc`; returns the recorded offsets.
    fn apply_perturbations(&self, doc: &mut toml::Table, plan: &RunPlan) -> Vec<f64> {
        let p = &self.perturb;
        let key = |k: &str| Seg::Key(k.to_string());
        let vehicle_count = match doc.get("vehicles") {
            Some(toml::Value::Array(a)) => a.len(),
            _ => 0,
        };
        let obstacle_count = match doc.get("obstacles") {
            Some(toml::Value::Array(a)) => a.len(),
            _ => 0,
        };
        // Draws for every vehicle (obstacle) in order, applied to the selected ones: the
        // selection does not shift the streams.
        let mut pos = Vec::new();
        if let Some(d) = p.initial_position {
            let mut rng = Stream::Position.rng(plan.seed);
            pos = (0..vehicle_count)
                .map(|_| (d.sample(&mut rng), d.sample(&mut rng)))
                .collect();
        }
        let mut heading = Vec::new();
        if let Some(d) = p.initial_heading {
            let mut rng = Stream::Heading.rng(plan.seed);
            heading = (0..vehicle_count).map(|_| d.sample(&mut rng)).collect();
        }
        let mut offsets = Vec::new();
        for &i in &p.vehicles {
            let initial = |c: usize| {
                vec![
                    key("vehicles"),
                    Seg::Index(i),
                    key("initial"),
                    Seg::Index(c),
                ]
            };
            if let Some(&(dx, dy)) = pos.get(i) {
                Self::add(doc, &initial(0), dx);
                Self::add(doc, &initial(1), dy);
                offsets.extend([dx, dy]);
            }
            if let Some(&dpsi) = heading.get(i) {
                let segs = initial(2);
                if let Some(slot) = lookup_mut(doc, &segs)
                    && let Some(psi) = number(slot)
                {
                    put_number(slot, towfleet_dynamics::wrap_angle(psi + dpsi));
                }
                offsets.push(dpsi);
            }
        }
        if let Some(d) = p.obstacle_centre {
            let mut rng = Stream::Obstacle.rng(plan.seed);
            let draws: Vec<(f64, f64)> = (0..obstacle_count)
                .map(|_| (d.sample(&mut rng), d.sample(&mut rng)))
                .collect();
            for &k in &p.obstacles {
                let Some(&(dx, dy)) = draws.get(k) else {
                    continue;
                };
                let base = vec![key("obstacles"), Seg::Index(k)];
                let mut centre = base.clone();
                centre.push(key("centre"));
                Self::add(doc, &[centre.clone(), vec![Seg::Index(0)]].concat(), dx);
                Self::add(doc, &[centre, vec![Seg::Index(1)]].concat(), dy);
                // A path starts at the centre: it moves with it.
                let mut path = base;
                path.push(key("path"));
                if let Some(toml::Value::Array(points)) = lookup_mut(doc, &path) {
                    for point in points.iter_mut() {
                        if let toml::Value::Array(xy) = point {
                            for (c, dc) in xy.iter_mut().zip([dx, dy]) {
                                if let Some(x) = number(c) {
                                    put_number(c, x + dc);
                                }
                            }
                        }
                    }
                }
                offsets.extend([dx, dy]);
            }
        }
        if let (Some(ds), Some(dd)) = (p.current_speed, p.current_direction) {
            let speed = ds.sample(&mut Stream::CurrentSpeed.rng(plan.seed));
            let direction = dd.sample(&mut Stream::CurrentDirection.rng(plan.seed));
            let (c, s) = cos_sin_deg(direction);
            let (dx, dy) = (speed * c, speed * s);
            if let Some(toml::Value::Table(current)) = doc.get_mut("current") {
                let v = current
                    .entry("velocity")
                    .or_insert_with(|| toml::Value::Array(vec![0.0.into(), 0.0.into()]));
                if let toml::Value::Array(xy) = v {
                    for (item, d) in xy.iter_mut().zip([dx, dy]) {
                        if let Some(x) = number(item) {
                            put_number(item, x + d);
                        }
                    }
                }
            }
            offsets.extend([dx, dy]);
        }
        if p.current_seed
            && let Some(toml::Value::Table(current)) = doc.get_mut("current")
        {
            // TOML integers are signed 64-bit: the seed's bits, reinterpreted (the loader
            // reads `seed` as an unsigned 64-bit integer, so it must be ≥ 0: the top bit off).
            current.insert("seed".into(), toml::Value::Integer((plan.seed >> 1) as i64));
        }
        if p.record { offsets } else { Vec::new() }
    }

    /// Run `run`'s scenario as TOML text: the base with `[set]`, the axes' values, the
    /// perturbations and `simulation.threads = 1`, headed by a comment naming the run.
    /// `towfleet run` on it gives the run's summary.
    ///
    /// # Errors
    ///
    /// [`SweepError::NoSuchRun`] beyond the sweep.
    pub fn scenario_text(&self, run: u64) -> Result<String, SweepError> {
        let plan = self.plan(run)?;
        let (text, _) = self.render(&plan);
        Ok(format!(
            "# Run {run} of sweep '{}' ({}, spec hash {}): grid point {}, repetition {}, seed {}.\n\
             # Written by `towfleet sweep {} --write-scenario {run}` from {}.\n{text}",
            self.name,
            self.origin,
            self.hash_hex(),
            plan.point,
            plan.repetition,
            plan.seed,
            self.origin,
            self.base_origin
        ))
    }

    /// The document of a run as text, and its offsets.
    fn render(&self, plan: &RunPlan) -> (String, Vec<f64>) {
        let mut doc = self.doc.clone();
        self.apply_axes(&mut doc, &plan.indices);
        let offsets = self.apply_perturbations(&mut doc, plan);
        // Serializing a document of strings, numbers, booleans, arrays and tables cannot fail.
        (toml::to_string(&doc).unwrap_or_default(), offsets)
    }

    /// Run `run`'s scenario, loaded and validated: the inner `Err` is the configuration's
    /// error for a run whose scenario is invalid (its lines are the base file's).
    ///
    /// # Errors
    ///
    /// [`SweepError::NoSuchRun`] beyond the sweep.
    pub fn scenario(&self, run: u64) -> Result<Result<Scenario, ConfigError>, SweepError> {
        let plan = self.plan(run)?;
        let (text, _) = self.render(&plan);
        Ok(self.load_text(&text))
    }

    /// Builds, runs and flattens run `run` (the trajectory is not recorded: the summary does
    /// not depend on it).
    ///
    /// # Errors
    ///
    /// [`SweepError::NoSuchRun`] beyond the sweep; a run that cannot be built or fails is a
    /// row with status `invalid` or `failed`.
    pub fn run(&self, run: u64) -> Result<Row, SweepError> {
        let plan = self.plan(run)?;
        let (text, offsets) = self.render(&plan);
        let mut cells = vec![Cell::UInt(plan.run), Cell::UInt(plan.seed)];
        for (axis, &j) in self.axes.iter().zip(&plan.indices) {
            cells.extend(axis.values[j].iter().map(|&x| Cell::Float(x)));
        }
        let outcome = self.load_text(&text).map_err(|e| {
            let (_, by) = self.attribute(&e);
            let mut message = e.to_string();
            if !by.is_empty() {
                message.push_str(&format!(" ({by})"));
            }
            (Status::Invalid, message)
        });
        let outcome = outcome.and_then(|mut scenario| {
            scenario.numerics.record_every = usize::MAX;
            crate::run(&scenario, &mut |_, _, _| {}).map_err(|e: SimError| {
                let status = if e.is_input_error() {
                    Status::Invalid
                } else {
                    Status::Failed
                };
                (status, e.to_string())
            })
        });
        let (status, summary, error) = match outcome {
            Ok(out) => (Status::Ok, Some(out.summary), String::new()),
            Err((status, message)) => (status, None, message.replace(['\n', '\r'], " ")),
        };
        cells.push(Cell::Text(status.name().into()));
        cells.push(Cell::Bool(
            summary.as_ref().is_some_and(|s| self.success.judge(s)),
        ));
        if self.perturb.record {
            cells.extend(offsets.into_iter().map(Cell::Float));
        }
        let empty = || (0..self.summary_columns.len()).map(|_| Cell::Empty);
        match &summary {
            Some(s) => match flatten(s, SKIPPED_SUMMARY_FIELDS) {
                Ok(columns) => cells.extend(self.summary_cells(columns)),
                Err(_) => cells.extend(empty()),
            },
            None => cells.extend(empty()),
        }
        cells.push(Cell::Text(error));
        debug_assert_eq!(cells.len(), self.header.len());
        Ok(Row { run, status, cells })
    }

    /// A run's summary `columns` in the header's summary columns: as they come when they are
    /// the same (every run of a scenario without optional parts), else by name, a column the
    /// run does not have empty (a run without the tow the header has room for).
    fn summary_cells(&self, columns: Vec<(String, Cell)>) -> Vec<Cell> {
        let names = &self.summary_columns;
        if columns.len() == names.len() && columns.iter().zip(names).all(|((n, _), h)| n == h) {
            return columns.into_iter().map(|(_, c)| c).collect();
        }
        let mut columns: Vec<Option<(String, Cell)>> = columns.into_iter().map(Some).collect();
        names
            .iter()
            .map(|h| {
                columns
                    .iter_mut()
                    .find(|c| c.as_ref().is_some_and(|(n, _)| n == h))
                    .and_then(Option::take)
                    .map_or(Cell::Empty, |(_, c)| c)
            })
            .collect()
    }

    /// Runs `chunks` on a pool of `threads` threads (0: the machine's parallelism), every run
    /// on one thread, chunks and the runs within each in parallel. Each finished chunk's rows
    /// (in run order) go to `on_chunk`, from the worker that finished it. Chunks not started
    /// when `control.stop` is set (by the caller, or after an `on_chunk` error) are skipped.
    ///
    /// # Errors
    ///
    /// The first error of `on_chunk`.
    pub fn run_chunks<E: Send>(
        &self,
        chunks: &[u64],
        threads: usize,
        control: &Control,
        on_chunk: &(dyn Fn(u64, Vec<Row>) -> Result<(), E> + Sync),
    ) -> Result<(), E> {
        use rayon::prelude::*;
        let failure: Mutex<Option<E>> = Mutex::new(None);
        let work = || {
            chunks.par_iter().for_each(|&c| {
                if control.stop.load(Ordering::Relaxed) {
                    return;
                }
                // An indexed collect: the rows come in run order.
                let rows: Vec<Option<Row>> = self
                    .chunk_range(c)
                    .into_par_iter()
                    .map(|k| {
                        // A run of the chunk exists: `run` fails only beyond the sweep.
                        let row = self.run(k).ok();
                        control.runs_done.fetch_add(1, Ordering::Relaxed);
                        row
                    })
                    .collect();
                let rows: Vec<Row> = rows.into_iter().flatten().collect();
                if let Err(e) = on_chunk(c, rows) {
                    control.stop.store(true, Ordering::Relaxed);
                    if let Ok(mut f) = failure.lock() {
                        f.get_or_insert(e);
                    }
                }
            });
        };
        match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
            Ok(pool) => pool.install(work),
            Err(_) => work(),
        }
        match failure.into_inner() {
            Ok(Some(e)) => Err(e),
            _ => Ok(()),
        }
    }

    /// Runs the runs `runs` (any indices, in any order) on a pool of `threads` threads (0: the
    /// machine's parallelism), every run on one thread; returns their rows in the order of
    /// `runs`, each bit-identical to the same run computed alone or in [`SweepSpec::run_chunks`].
    /// Runs not started when `control.stop` is set are left out; `control.runs_done` counts
    /// the finished ones.
    ///
    /// # Errors
    ///
    /// [`SweepError::NoSuchRun`] for an index beyond the sweep (checked before any run).
    pub fn run_list(
        &self,
        runs: &[u64],
        threads: usize,
        control: &Control,
    ) -> Result<Vec<Row>, SweepError> {
        use rayon::prelude::*;
        if let Some(&run) = runs.iter().find(|&&k| k >= self.runs()) {
            return Err(SweepError::NoSuchRun {
                run,
                runs: self.runs(),
            });
        }
        let work = || -> Result<Vec<Option<Row>>, SweepError> {
            // An indexed collect: the rows come in the order of `runs`.
            runs.par_iter()
                .map(|&k| {
                    if control.stop.load(Ordering::Relaxed) {
                        return Ok(None);
                    }
                    let row = self.run(k)?;
                    control.runs_done.fetch_add(1, Ordering::Relaxed);
                    Ok(Some(row))
                })
                .collect()
        };
        let rows = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
            Ok(pool) => pool.install(work),
            Err(_) => work(),
        }?;
        Ok(rows.into_iter().flatten().collect())
    }

    // -----------------------------------------------------------------------------------------
    // Accessors

    /// The column names of every row, in order: `run`, `seed`, the axes' columns, `status`,
    /// `success`, the offsets' columns, the summary's columns, `error`.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// The axes' columns, in order (the grouping of the aggregate table).
    pub fn axis_columns(&self) -> Vec<String> {
        self.axes.iter().flat_map(Axis::columns).collect()
    }

    /// The base scenario's warnings (`Scenario::warnings`, with `[set]` applied).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The offsets' columns.
    pub fn offset_columns(&self) -> &[String] {
        &self.offset_columns
    }

    /// A hash of the spec's text, the base scenario's text and towfleet's version (FNV-1a,
    /// 64 bits): results of two sweeps are joined only if their hashes agree.
    pub fn hash(&self) -> u64 {
        self.hash
    }

    /// [`SweepSpec::hash`] as 16 hex digits.
    pub fn hash_hex(&self) -> String {
        format!("{:016x}", self.hash)
    }

    /// The spec's text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The base scenario's text.
    pub fn base_text(&self) -> &str {
        &self.base_text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_parse_and_print() {
        let segs = parse_path("obstacles[1].centre[0]").expect("parse");
        assert_eq!(
            segs,
            vec![
                Seg::Key("obstacles".into()),
                Seg::Index(1),
                Seg::Key("centre".into()),
                Seg::Index(0)
            ]
        );
        assert_eq!(path_text(&segs), "obstacles[1].centre[0]");
        for bad in ["", "a..b", "a[", "a[x]", "[0]", "a]0[", "a b"] {
            assert!(parse_path(bad).is_none(), "{bad}");
        }
    }

    #[test]
    fn cos_sin_is_exact_at_right_angles() {
        assert_eq!(cos_sin_deg(90.0), (0.0, 1.0));
        assert_eq!(cos_sin_deg(-90.0), (0.0, -1.0));
        assert_eq!(cos_sin_deg(540.0), (-1.0, 0.0));
        let (c, s) = cos_sin_deg(45.0);
        assert_eq!(c, std::f64::consts::FRAC_1_SQRT_2);
        assert!((s - std::f64::consts::FRAC_1_SQRT_2).abs() < 2e-16);
    }

    #[test]
    fn distributions_stay_in_range_and_have_their_moments() {
        let mut rng = SplitMix64::new(3);
        let u = Distribution::Uniform {
            low: -2.0,
            high: 1.0,
        };
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| u.sample(&mut rng)).collect();
        assert!(xs.iter().all(|&x| (-2.0..1.0).contains(&x)));
        let mean = xs.iter().sum::<f64>() / n as f64;
        assert!((mean + 0.5).abs() < 0.03, "{mean}");
        let g = Distribution::Normal {
            mean: 1.0,
            sigma: 0.5,
        };
        let ys: Vec<f64> = (0..n).map(|_| g.sample(&mut rng)).collect();
        let m = ys.iter().sum::<f64>() / n as f64;
        let v = ys.iter().map(|y| (y - m).powi(2)).sum::<f64>() / (n - 1) as f64;
        assert!((m - 1.0).abs() < 0.02, "{m}");
        assert!((v.sqrt() - 0.5).abs() < 0.02, "{v}");
    }

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // The first outputs of SplitMix64 seeded with 1234567 (Vigna's splitmix64.c).
        let mut g = SplitMix64::new(1_234_567);
        assert_eq!(g.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(g.next_u64(), 3_203_168_211_198_807_973);
        assert_eq!(g.next_u64(), 9_817_491_932_198_370_423);
    }

    #[test]
    fn fnv_separates_parts() {
        assert_ne!(fnv1a(&[b"ab", b"c"]), fnv1a(&[b"a", b"bc"]));
        assert_eq!(fnv1a(&[b"x"]), fnv1a(&[b"x"]));
    }
}
