//! The ranges of the numbers of a scenario file and the caps on its size, in one table
//! (`docs/config.md` states the same values, with units).
//!
//! Every numeric field has a finite [`Range`]. The lower ends (finite, > 0 or ≥ 0) are
//! checked where the domain types are validated ([`crate::Scenario::validate`], the vehicle
//! layer's parameter checks), with the messages documented there; the loader adds the upper
//! ends, and both ends of the symmetric ranges (coordinates, velocities), from this table
//! ([`Range::check`]), before anything is built from the values. A value out of range is a
//! [`SimError::OutOfRange`] naming the field.
//!
//! The caps bound what a file can make the loader do: how much it reads
//! ([`MAX_FILE_BYTES`], for the scenario and each `points_file`), and how many vehicles,
//! obstacles, shapes and their points, links and stack entries it may describe, checked right
//! after parsing (a `points_file`'s points as it is read) and before any graph, grid or
//! simulation is built.

use crate::SimError;

/// A closed range `[min, max]` of a numeric field, with its unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Smallest value. For the ranges with `min ≥ 0` the domain's own check enforces it
    /// (some exclude it: a gain must be > 0); [`Range::check`] checks only the upper end.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Unit, as written in `docs/config.md` (`""` for a dimensionless number).
    pub unit: &'static str,
}

impl Range {
    const fn new(min: f64, max: f64, unit: &'static str) -> Self {
        Self { min, max, unit }
    }

    /// Checks a finite `value` of `field` against the upper end (and, for a range reaching
    /// below 0, the lower end). Non-finite values and values below a lower end ≥ 0 are left to
    /// the domain checks, which report them with their own message.
    pub fn check(&self, field: &str, value: f64) -> Result<(), SimError> {
        let below = self.min < 0.0 && value < self.min;
        if value.is_finite() && (value > self.max || below) {
            return Err(SimError::OutOfRange {
                field: field.to_string(),
                value,
                min: self.min,
                max: self.max,
                unit: self.unit,
            });
        }
        Ok(())
    }

    /// [`Range::check`] on an optional value.
    pub fn check_opt(&self, field: &str, value: Option<f64>) -> Result<(), SimError> {
        value.map_or(Ok(()), |v| self.check(field, v))
    }
}

// ---------------------------------------------------------------------------------------------
// Ranges, by quantity

/// Earth-frame coordinates: `initial` x and y, targets, obstacle centres, formation positions,
/// the points of polygons and polylines (m): |x| ≤ 10⁶ m (1,000 km). Beyond it the clearance of a 0.1 m safety distance is below
/// the resolution of an f64 coordinate's last digits.
pub const COORDINATE: Range = Range::new(-1e6, 1e6, "m");
/// Initial heading ψ (rad): within ±2π (it is wrapped to (−π, π] at the start).
pub const HEADING: Range = Range::new(-std::f64::consts::TAU, std::f64::consts::TAU, "rad");
/// Lengths: obstacle radius, safety distance, margin (of discs, polygons and polylines),
/// separation, activation band, vehicle radius, comm range (m): at most 10⁵ m.
pub const LENGTH: Range = Range::new(0.0, 1e5, "m");
/// Tolerances and thresholds measured in metres: `target_tolerance`, `formed_threshold`,
/// `stall_progress` (m): at most 10³ m.
pub const TOLERANCE: Range = Range::new(0.0, 1e3, "m");
/// Speeds: `speed_max`, mission and vehicle `speed`, `u_max`, `v_max` (m/s): at most 50 m/s
/// (about 100 knots).
pub const SPEED: Range = Range::new(0.0, 50.0, "m/s");
/// Initial body-frame velocity components u, v (m/s): within ±50 m/s.
pub const VELOCITY: Range = Range::new(-50.0, 50.0, "m/s");
/// Yaw rates: initial r (within ±10 rad/s) and `r_max` (at most 10 rad/s).
pub const YAW_RATE: Range = Range::new(-10.0, 10.0, "rad/s");
/// Ocean current components and its Gauss–Markov `sigma` and `speed_max` (m/s): within
/// ±10 m/s (the strongest tidal races run at about 8 m/s).
pub const CURRENT: Range = Range::new(-10.0, 10.0, "m/s");
/// Gains: barrier gain Λ₁, go-to-target gain Λ₂, formation gain K, stack task gains (1/s,
/// 1/(m²·s) for a distance formation): at most 10³. With dt = 0.01 s a gain above 100 1/s
/// already overshoots in one step; 10³ leaves room for small time steps.
pub const GAIN: Range = Range::new(0.0, 1e3, "1/s");
/// Time step `dt` (s): at most 10 s.
pub const TIME_STEP: Range = Range::new(0.0, 10.0, "s");
/// Durations: `duration`, `stall_time`, the current's `time_constant` (s): at most 10⁷ s
/// (about 116 days).
pub const DURATION: Range = Range::new(0.0, 1e7, "s");
/// Head-on tie-break ratio (fraction of |v|): at most 1.
pub const TIE_BREAK_RATIO: Range = Range::new(0.0, 1.0, "");
/// Crowd turn (rad): at most π/2 (checked by the scenario with its own message).
pub const CROWD_TURN: Range = Range::new(0.0, std::f64::consts::FRAC_PI_2, "rad");
/// Marine masses m11, m22 (kg): at most 10⁸ kg (a 100,000 t ship).
pub const MASS: Range = Range::new(0.0, 1e8, "kg");
/// Marine yaw inertia m33 (kg·m²): at most 10¹².
pub const INERTIA: Range = Range::new(0.0, 1e12, "kg·m²");
/// Linear surge and sway damping d11, d22 (kg/s): at most 10⁸.
pub const DAMPING: Range = Range::new(0.0, 1e8, "kg/s");
/// Linear yaw damping d33 (kg·m²/s): at most 10¹².
pub const YAW_DAMPING: Range = Range::new(0.0, 1e12, "kg·m²/s");
/// Quadratic damping d_uu, d_vv (kg/m) and d_rr (kg·m²): at most 10¹².
pub const QUADRATIC_DAMPING: Range = Range::new(0.0, 1e12, "kg/m, kg·m²");
/// Surge force limit tau_u_max (N): at most 10⁸ N.
pub const FORCE: Range = Range::new(0.0, 1e8, "N");
/// Yaw moment limit tau_r_max (N·m): at most 10¹⁰ N·m.
pub const MOMENT: Range = Range::new(0.0, 1e10, "N·m");
/// `record_every` (steps): 1 to 10⁹ (the most steps a run may take).
pub const RECORD_EVERY: Range = Range::new(1.0, 1e9, "steps");
/// `threads`: 0 (the machine's parallelism) to 1024.
pub const THREADS: Range = Range::new(0.0, 1024.0, "");

/// `mission.follower_headroom` (fraction of the followers' speed): at most 10.
pub const HEADROOM: Range = Range::new(0.0, 10.0, "");
/// Guidance speed thresholds `speed_threshold`, `reverse_below`, `hover_speed`,
/// `sideslip_min_surge` (fractions of u_max): at most 1.
pub const SPEED_FRACTION: Range = Range::new(0.0, 1.0, "fraction of u_max");
/// Guidance `heading_slowdown` exponent n: at most 20.
pub const EXPONENT: Range = Range::new(0.0, 20.0, "");
/// Guidance integral gains `heading_integral_gain`, `surge_integral_gain` (1/s²): at most 10³.
pub const INTEGRAL_GAIN: Range = Range::new(0.0, 1e3, "1/s²");
/// Guidance `heading_integral_band` (rad): at most π.
pub const ANGLE_BAND: Range = Range::new(0.0, std::f64::consts::PI, "rad");
/// Guidance `current_observer` bandwidth ω (rad/s): at most 100.
pub const BANDWIDTH: Range = Range::new(0.0, 100.0, "rad/s");
/// Tow cables' axial stiffness EA and a spring cable's stiffness (N, N/m): at most 10¹².
pub const STIFFNESS: Range = Range::new(0.0, 1e12, "N or N/m");
/// Tow cables' mass per length (kg/m): at most 10⁴ kg/m.
pub const LINE_MASS: Range = Range::new(0.0, 1e4, "kg/m");
/// Tow cables' drag and added-mass coefficients (dimensionless): at most 10.
pub const COEFFICIENT: Range = Range::new(0.0, 10.0, "");
/// Tow cables' axial and a spring cable's damping (N·s, N·s/m): at most 10¹².
pub const LINE_DAMPING: Range = Range::new(0.0, 1e12, "N·s or N·s/m");
/// The depressor's wet weight (N): within ±10⁹ N (a buoyant body has a negative one).
pub const WEIGHT: Range = Range::new(-1e9, 1e9, "N");
/// The depressor's drag area C_d·A (m²): at most 10⁴ m².
pub const AREA: Range = Range::new(0.0, 1e4, "m²");
/// Water density (kg/m³): at most 2·10³ kg/m³.
pub const DENSITY: Range = Range::new(0.0, 2e3, "kg/m³");
/// The tether's `reach_fraction`: at most 1.
pub const FRACTION: Range = Range::new(0.0, 1.0, "");

// ---------------------------------------------------------------------------------------------
// Caps

/// Largest scenario file read (16 MiB). A file is checked to be a regular file before it is
/// opened (a FIFO would block the open, a device such as `/dev/zero` never ends) and read
/// through a limit of this size. The paper's files are about 2 KB; 10,000 vehicles take about
/// 1.5 MB.
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// Most vehicles in a file (10,000).
pub const MAX_VEHICLES: usize = 10_000;

/// Most obstacles in a file (10,000).
pub const MAX_OBSTACLES: usize = 10_000;

/// Most polygons and polylines in a file, together (10,000).
pub const MAX_SHAPES: usize = 10_000;

/// Most points of all polygons and polylines together, inline or from `points_file`s
/// (100,000, so at most 100,000 edges): ten 10,000-edge coastlines. Building their index and
/// checking that every polygon is simple take a few milliseconds per 10,000 edges.
pub const MAX_SHAPE_POINTS: usize = 100_000;

/// Most formation links (100,000): given as `links`, as `incidence` columns, or generated.
/// The complete graph on N vehicles has N(N−1)/2 links, so `graph = "complete"` is accepted
/// up to N = 447 (99,681 links); the ring has N and the minimally rigid graph 2N − 3.
pub const MAX_LINKS: usize = 100_000;

/// Most vehicles of a generated `graph = "minimally-rigid"` (1,000): its Henneberg
/// construction is quadratic in N (about 1 s at this size in a debug build).
pub const MAX_MINIMALLY_RIGID_VEHICLES: usize = 1_000;

/// Most segments of one tow cable (10,000).
pub const MAX_CABLE_SEGMENTS: usize = 10_000;

/// Most points of all moving obstacles' `path`s together (100,000).
pub const MAX_PATH_POINTS: usize = 100_000;

/// Most `[[stack]]` levels (64) and most tasks in one level (64).
pub const MAX_STACK_ENTRIES: usize = 64;

/// Most work of the walled-off-target check, targets × (overlapping obstacles + overlapping
/// pairs) (10⁷): above it the check is skipped with a warning (see `docs/config.md`).
pub const MAX_ENCLOSURE_WORK: usize = 10_000_000;

/// Most overlapping obstacle pairs the walled-off-target check collects (10⁶): above it the
/// check is skipped with a warning.
pub const MAX_ENCLOSURE_PAIRS: usize = 1_000_000;
