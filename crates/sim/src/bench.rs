//! The performance workloads of `towfleet bench` and `cargo xtask bench`, built in code
//! (seeded, so every run builds the same scene). Each states its mix ([`mix_bounds`]): the
//! shares of vehicle-steps with an active obstacle barrier, two of them, an active separation,
//! a kept (binding) constraint, and the general composition path; `tests/bench_mix.rs` runs
//! every workload and fails when its mix leaves those bounds.
//!
//! - `case3`: the paper's Case 3 with full 3-DOF dynamics (configs/paper/case3-dynamics.toml),
//!   0.01 s step, 30 s simulated, run to the end;
//! - `medium`: 100 marine vehicles (`paper_default`) in a 10 × 10 formation (3 m spacing,
//!   nearest-4 graph: 2.19 links per vehicle) starting up to ±0.6 m from their slots, crossing
//!   100 obstacles placed in their lanes, with a 0.8 m separation: 2,000 steps of 0.01 s;
//! - `large`: 10,000 kinematic vehicles (1.2 m/s cap) in a 100 × 100 formation (1.2 m spacing,
//!   nearest-4 graph: 2.0 links per vehicle, average degree 4.0) starting up to ±0.24 m from
//!   their slots, moving +x at 1 m/s through 2,500 obstacles placed in their lanes (head-on),
//!   with a 0.5 m separation whose barriers reach neighbours at 1.2 m: 300 steps of 0.05 s;
//! - `crowd`: 1,000 independent kinematic vehicles (body radius 0.5 m) on a 2 m grid, each
//!   going to its point reflection through the grid's centre, so every vehicle crosses the
//!   crowd: separation barriers bind everywhere from the first step;
//! - `coast`: 100 independent kinematic vehicles spread along a procedurally generated
//!   coastline of 10,000 edges (a 10 km polyline), each travelling 100 m along it in its own
//!   lane: a third across the coast's bulges (their shape barriers bind and push them over),
//!   a third just clear of them, a third out at sea past star-shaped, non-convex islands
//!   (polygons). It measures that a vehicle pays only for the edges near it;
//! - `cruise` and `cruise-marine`: the former `large` and `medium`, kept as the cost of
//!   formation keeping alone. Their vehicles start in formation 2 m (3 m) apart, beyond the
//!   separation's reach, with the obstacles between the lanes: no barrier binds in `cruise`
//!   (0 constraints kept), a few in `cruise-marine`.
//!
//! Nothing is recorded but the first and last states, so the figures measure the stepping loop.

use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use towfleet_dynamics::{
    GuidanceParams, Integrator, KinematicParams, MarineParams, Preset, VehicleModel, VehicleState,
};
use towfleet_graph::{Formation, Graph};

use crate::record::Role;
use crate::scenario::{
    Anchoring, Avoidance, FormationSpec, Mission, Numerics, Obstacle, ObstacleMotion, Scenario,
    TargetKind, VehicleSpec,
};
use crate::{SimError, Simulation};

/// Workload names.
pub const WORKLOADS: [&str; 7] = [
    "case3",
    "medium",
    "large",
    "crowd",
    "coast",
    "cruise",
    "cruise-marine",
];

/// The mix a workload promises: shares of its vehicle-steps (each in [0, 1]) that must lie in
/// the stated ranges, so that a benchmark cannot quietly stop exercising what it names
/// (checked by `tests/bench_mix.rs`; the measured mix is in docs/benchmarks.md).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MixBounds {
    /// Vehicle-steps with at least one obstacle or shape barrier within its band
    /// ([`crate::Mix::active_share`] of `obstacles`).
    pub obstacle: (f64, f64),
    /// Vehicle-steps with at least two.
    pub two_obstacles: (f64, f64),
    /// Vehicle-steps with at least one separation barrier within its band.
    pub separation: (f64, f64),
    /// Vehicle-steps with at least one constraint kept by the gating (binding).
    pub constrained: (f64, f64),
    /// Vehicle-steps composed by the general path.
    pub general: (f64, f64),
}

impl MixBounds {
    /// Every bound `mix` breaks, as `name: value outside [lo, hi]` (empty when it holds).
    pub fn violations(&self, mix: &crate::Mix) -> Vec<String> {
        let n = mix.vehicle_steps.max(1) as f64;
        let general = mix.paths.get("general").copied().unwrap_or(0) as f64 / n;
        [
            ("obstacle", mix.active_share("obstacles"), self.obstacle),
            (
                "two_obstacles",
                mix.two_active_share("obstacles"),
                self.two_obstacles,
            ),
            (
                "separation",
                mix.active_share("separation"),
                self.separation,
            ),
            ("constrained", mix.constrained_share, self.constrained),
            ("general", general, self.general),
        ]
        .into_iter()
        .filter(|(_, v, (lo, hi))| !(*lo <= *v && *v <= *hi))
        .map(|(name, v, (lo, hi))| format!("{name}: {v:.4} outside [{lo}, {hi}]"))
        .collect()
    }
}

/// The stated mix of workload `name` at its default vehicle count (`None` for an unknown
/// name). The ranges bracket the measured shares (docs/benchmarks.md) with room for a small
/// change of behaviour, not for a workload turned trivial.
pub fn mix_bounds(name: &str) -> Option<MixBounds> {
    const NONE: (f64, f64) = (0.0, 0.0);
    const ANY: (f64, f64) = (0.0, 1.0);
    Some(match name {
        // The paper's Case 3: one obstacle at a time, no separation.
        "case3" => MixBounds {
            obstacle: (0.2, 0.5),
            two_obstacles: NONE,
            separation: NONE,
            constrained: (0.05, 0.2),
            general: ANY,
        },
        // Obstacles in the lanes, separations active, still forming.
        "large" => MixBounds {
            obstacle: (0.2, 0.6),
            two_obstacles: (0.02, 0.3),
            separation: (0.05, 0.5),
            constrained: (0.02, 0.3),
            general: (0.01, 0.3),
        },
        "medium" => MixBounds {
            obstacle: (0.2, 0.6),
            two_obstacles: (0.02, 0.3),
            separation: (0.05, 0.5),
            constrained: (0.05, 0.5),
            general: (0.02, 0.5),
        },
        // Every vehicle among others from the first step.
        "crowd" => MixBounds {
            obstacle: NONE,
            two_obstacles: NONE,
            separation: (0.9, 1.0),
            constrained: (0.8, 1.0),
            general: (0.8, 1.0),
        },
        "coast" => MixBounds {
            obstacle: (0.1, 0.4),
            two_obstacles: (0.05, 0.4),
            separation: NONE,
            constrained: (0.05, 0.3),
            general: (0.05, 0.3),
        },
        // The former `large` and `medium`: kept as the cost of formation keeping alone.
        "cruise" => MixBounds {
            obstacle: (0.0, 0.2),
            two_obstacles: (0.0, 0.05),
            separation: NONE,
            constrained: NONE,
            general: NONE,
        },
        "cruise-marine" => MixBounds {
            obstacle: (0.3, 0.6),
            two_obstacles: (0.05, 0.3),
            separation: NONE,
            constrained: (0.05, 0.2),
            general: (0.0, 0.1),
        },
        _ => return None,
    })
}

/// What a workload run measured.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BenchReport {
    /// Workload name.
    pub workload: String,
    /// Vehicles.
    pub vehicles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Stepping threads of the simulation's pool (1 without one).
    pub threads: usize,
    /// Share of the steps that ran on the pool (0 to 1; 0 without one): a step whose estimated
    /// work is below [`crate::PARALLEL_MIN_WORK`] runs on the calling thread.
    pub parallel_share: f64,
    /// Vehicle-steps per second of the stepping loop.
    pub vehicle_steps_per_s: f64,
    /// Wall time per vehicle-step (ns).
    pub ns_per_vehicle_step: f64,
    /// Wall time of the stepping loop (s).
    pub wall_time_s: f64,
    /// Wall time of building the scenario (for `case3`, parsing its TOML; for the swarms,
    /// generating the seeded scene and its nearest-4 graph) and the simulation (validation,
    /// potentials, grids) (s).
    pub setup_time_s: f64,
    /// Wall time of setup and stepping together (s): "end to end, excluding file output".
    pub end_to_end_s: f64,
    /// Runs timed in this process ([`run_workload_repeated`]); the figures above are those of
    /// the run with the median stepping wall time.
    pub runs: usize,
    /// Shortest end-to-end time over the runs (s).
    pub end_to_end_min_s: f64,
    /// Longest end-to-end time over the runs (s).
    pub end_to_end_max_s: f64,
    /// What the run's stacks were made of (the same in every run: runs are deterministic),
    /// from one more run with [`Simulation::set_mix_tracking`] on, not timed; `None` when
    /// not asked for ([`run_workload_repeated`]).
    pub mix: Option<crate::Mix>,
    /// The workload's stated mix ([`mix_bounds`]).
    pub mix_bounds: Option<MixBounds>,
    /// The bounds [`mix`](Self::mix) breaks (empty when the workload does what it says; only
    /// at the default vehicle count, for which the bounds are stated).
    pub mix_violations: Vec<String>,
    /// The smallest safety margin to any obstacle over the run (m; `null` with none).
    pub min_safety_margin_m: Option<f64>,
    /// The smallest centre distance between two vehicles over the run (m; `null` when none
    /// came within the separation barriers' reach in a large scene).
    pub min_vehicle_separation_m: Option<f64>,
    /// Vehicle-steps whose barriers could not all hold and whose safety level was relaxed
    /// (least violation; `composition.infeasible_steps` of a run's summary): where they are
    /// not 0, a negative `min_safety_margin_m` is what the relaxation gave away (`medium` at
    /// 1,000 vehicles, with touching obstacles in its scaled field: 6,447, −0.021 m).
    pub infeasible_vehicle_steps: u64,
    /// The largest relaxation of a safety level over the run (m/s on a barrier's rate).
    pub max_relaxation: f64,
    /// FNV-1a (64 bit) of the bits of every vehicle's final state (η, ν), in hexadecimal: equal
    /// digests mean the same trajectory end, bit for bit, whatever the thread count (the check
    /// of an optimisation that must not change results).
    pub final_state_digest: String,
}

/// FNV-1a (64 bit) of the bits of every vehicle's state (η then ν), in vehicle order: of
/// [`state_bits`].
pub fn state_digest(vehicles: &[towfleet_dynamics::Vehicle]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in state_bits(vehicles) {
        for b in x.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// The bits of every vehicle's state (η then ν, six per vehicle), in vehicle order: what two
/// runs that must agree bit for bit compare.
pub fn state_bits(vehicles: &[towfleet_dynamics::Vehicle]) -> impl Iterator<Item = u64> + '_ {
    vehicles.iter().flat_map(|v| {
        v.state
            .eta
            .iter()
            .chain(v.state.nu.iter())
            .map(|x| x.to_bits())
    })
}

/// A small seeded generator (xorshift64*), so workloads are reproducible without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Most vehicles a workload accepts (default 100,000): `large` at this size takes about
/// 250 MB and a few seconds; beyond, a typo (an extra zero or three) would exhaust memory.
pub const MAX_VEHICLES: usize = 100_000;

/// The vehicle count of workload `name` when none is given (`case3` has its paper's 3).
fn default_vehicles(name: &str) -> Option<usize> {
    match name {
        "case3" => Some(3),
        "medium" | "cruise-marine" => Some(100),
        "large" | "cruise" => Some(10_000),
        "crowd" => Some(1_000),
        "coast" => Some(COAST_VEHICLES),
        _ => None,
    }
}

/// The vehicle count workload `name` runs with `vehicles`, checked: `case3` takes none (it is
/// the paper's scene), the swarms between 1 and [`MAX_VEHICLES`].
///
/// # Errors
///
/// [`SimError::UnknownWorkload`] for a name not in [`WORKLOADS`]; [`SimError::InvalidValue`]
/// (field `vehicles`) for 0, more than [`MAX_VEHICLES`], or a count given to `case3`.
///
/// # Example
///
/// ```
/// use towfleet_sim::bench;
/// assert_eq!(bench::vehicle_count("large", None).unwrap(), 10_000);
/// assert_eq!(bench::vehicle_count("medium", Some(4)).unwrap(), 4);
/// assert!(bench::vehicle_count("medium", Some(0)).is_err());
/// assert_eq!(bench::vehicle_count("crowd", Some(bench::MAX_VEHICLES)).unwrap(), 100_000);
/// assert!(bench::vehicle_count("large", Some(bench::MAX_VEHICLES + 1)).is_err());
/// assert!(bench::vehicle_count("case3", Some(5)).is_err());
/// ```
pub fn vehicle_count(name: &str, vehicles: Option<usize>) -> Result<usize, SimError> {
    let default = default_vehicles(name).ok_or_else(|| SimError::UnknownWorkload {
        name: name.to_string(),
        known: WORKLOADS.join(", "),
    })?;
    let Some(n) = vehicles else {
        return Ok(default);
    };
    let reason = if name == "case3" {
        "case3 is the paper's scene of 3 vehicles: a vehicle count applies to the swarms only"
    } else if name == "coast" {
        "coast is a fixed scene of 100 vehicles along its coastline: a vehicle count applies to the swarms only"
    } else if n == 0 {
        "a workload needs at least one vehicle"
    } else if n > MAX_VEHICLES {
        "at most bench::MAX_VEHICLES (100,000) vehicles"
    } else {
        return Ok(n);
    };
    Err(SimError::InvalidValue {
        field: "vehicles".into(),
        value: n as f64,
        reason,
    })
}

/// The scenario of workload `name`; all but `case3` and `coast` accept a vehicle count (the
/// obstacle count scales with it, keeping the density).
///
/// # Errors
///
/// Those of [`vehicle_count`]: an unknown name, or a vehicle count of 0, above
/// [`MAX_VEHICLES`] or given to `case3`. No count panics.
pub fn workload(name: &str, vehicles: Option<usize>) -> Result<Scenario, SimError> {
    let n = vehicle_count(name, vehicles)?;
    match name {
        "case3" => {
            let mut sc = crate::config::load_str(
                crate::scenarios::PAPER_CASE3_DYNAMICS,
                crate::scenarios::PAPER_CASE3_DYNAMICS_ORIGIN,
            )
            .map_err(|e| SimError::InvalidValue {
                field: format!("embedded case3 ({e})"),
                value: f64::NAN,
                reason: "the embedded configuration must load",
            })?;
            sc.name = "bench-case3".into();
            sc.numerics.duration = 30.0;
            sc.numerics.dt = 0.01;
            sc.mission.stop_at_target = false;
            sc.numerics.record_every = usize::MAX;
            Ok(sc)
        }
        "medium" => Ok(field(FieldSpec {
            name: "bench-medium",
            vehicles: n,
            obstacles_per_vehicle: MEDIUM_OBSTACLES_PER_VEHICLE,
            spacing: MEDIUM_SPACING,
            marine: true,
            dt: 0.01,
            steps: 2000,
            separation: MEDIUM_SEPARATION,
            seed: 0x00c0_ffee,
            placement: Placement::InLanes,
            start_jitter: START_JITTER,
        })),
        "cruise-marine" => Ok(field(FieldSpec {
            name: "bench-cruise-marine",
            vehicles: n,
            obstacles_per_vehicle: 1.0,
            spacing: 3.0,
            marine: true,
            dt: 0.01,
            steps: 2000,
            separation: 0.0,
            seed: 0x00c0_ffee,
            placement: Placement::Beside,
            start_jitter: 0.0,
        })),
        "large" => Ok(field(FieldSpec {
            name: "bench-large",
            vehicles: n,
            obstacles_per_vehicle: LARGE_OBSTACLES_PER_VEHICLE,
            spacing: LARGE_SPACING,
            marine: false,
            dt: 0.05,
            steps: 300,
            separation: LARGE_SEPARATION,
            seed: 0x5eed_1234,
            placement: Placement::InLanes,
            start_jitter: START_JITTER,
        })),
        "cruise" => Ok(field(FieldSpec {
            name: "bench-cruise",
            vehicles: n,
            obstacles_per_vehicle: 0.1,
            spacing: 2.0,
            marine: false,
            dt: 0.05,
            steps: 300,
            separation: 0.5,
            seed: 0x5eed_1234,
            placement: Placement::Beside,
            start_jitter: 0.0,
        })),
        "crowd" => Ok(crowd(n)),
        "coast" => coast(),
        other => Err(SimError::UnknownWorkload {
            name: other.to_string(),
            known: WORKLOADS.join(", "),
        }),
    }
}

/// `large`: grid spacing (m); the separation barriers reach about 1.16 m (0.5 m plus the
/// band 1.1·v_max/Λ at Λ = 2 1/s), so perturbed neighbours start within each other's reach.
const LARGE_SPACING: f64 = 1.2;
/// `large`: separation kept between vehicles (m).
const LARGE_SEPARATION: f64 = 0.5;
/// `large`: obstacles per vehicle, placed in the lanes.
const LARGE_OBSTACLES_PER_VEHICLE: f64 = 0.25;
/// `medium`: grid spacing (m).
const MEDIUM_SPACING: f64 = 3.0;
/// `medium`: separation kept between vehicles (m).
const MEDIUM_SEPARATION: f64 = 0.8;
/// `medium`: obstacles per vehicle, placed in the lanes.
const MEDIUM_OBSTACLES_PER_VEHICLE: f64 = 1.0;
/// Start perturbation of `large` and `medium`: each vehicle starts up to ± this fraction of
/// the spacing (uniform, each axis) from its formation slot, so the formation is still forming.
const START_JITTER: f64 = 0.2;

/// Where a field's obstacles lie.
#[derive(Clone, Copy, PartialEq)]
enum Placement {
    /// At the centres of the formation grid's cells (between the lanes, ±7.5 % of the spacing):
    /// beside every lane, out of the barriers' reach (`cruise`, `cruise-marine`).
    Beside,
    /// On the lanes the vehicles follow (within ±10 % of the spacing of a lane), at random
    /// along them: head-on encounters, and vehicles pushed into their neighbours.
    InLanes,
}

struct FieldSpec {
    name: &'static str,
    vehicles: usize,
    obstacles_per_vehicle: f64,
    spacing: f64,
    marine: bool,
    dt: f64,
    steps: usize,
    separation: f64,
    seed: u64,
    placement: Placement,
    /// Start perturbation, a fraction of the spacing (0: start in formation).
    start_jitter: f64,
}

/// A square formation moving +x through obstacles placed at random cell centres of its grid
/// and of the strip ahead of it (never inside a vehicle's safety distance).
fn field(f: FieldSpec) -> Scenario {
    let cols = (f.vehicles as f64).sqrt().ceil().max(1.0) as usize;
    let rows = f.vehicles.div_ceil(cols);
    let shape = Formation::grid(rows, cols, f.spacing);
    let positions: Vec<Vector2<f64>> = shape.positions.into_iter().take(f.vehicles).collect();
    let leader = cols / 2;
    let graph = Graph::nearest_k(&positions, 4);
    let model = if f.marine {
        VehicleModel::Marine {
            params: MarineParams::preset(Preset::PaperDefault),
            guidance: GuidanceParams::default(),
        }
    } else {
        VehicleModel::Kinematic(KinematicParams { speed_max: 1.2 })
    };
    // The start perturbation has its own stream, so the obstacles of a scene do not depend on
    // it.
    let mut start = Rng(f.seed ^ 0x9e37_79b9_7f4a_7c15);
    let jitter = f.start_jitter * f.spacing;
    let starts: Vec<Vector2<f64>> = positions
        .iter()
        .map(|p| {
            if jitter > 0.0 {
                p + Vector2::new(
                    jitter * (2.0 * start.next() - 1.0),
                    jitter * (2.0 * start.next() - 1.0),
                )
            } else {
                *p
            }
        })
        .collect();
    let vehicles = starts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            VehicleSpec::new(
                &format!("v{i}"),
                if i == leader {
                    Role::Leader
                } else {
                    Role::Follower
                },
                model,
                VehicleState {
                    eta: Vector3::new(p.x, p.y, 0.0),
                    nu: Vector3::zeros(),
                },
            )
        })
        .collect();
    // Obstacles at cell centres (offset half a spacing from the vehicles' grid points) over
    // the formation and the strip ahead of it that the run crosses.
    let travel = f.steps as f64 * f.dt * 1.0;
    let ahead = (travel / f.spacing).ceil() as usize + 1;
    let mut cells: Vec<(usize, usize)> = Vec::new();
    for r in 0..rows + ahead {
        for c in 0..cols.saturating_sub(1) {
            cells.push((r, c));
        }
    }
    let mut rng = Rng(f.seed);
    let wanted = ((f.vehicles as f64 * f.obstacles_per_vehicle).round() as usize).min(cells.len());
    // Partial Fisher–Yates: the first `wanted` cells of a seeded shuffle.
    for k in 0..wanted {
        let j = k + (rng.next() * (cells.len() - k) as f64) as usize;
        let last = cells.len() - 1;
        cells.swap(k, j.min(last));
    }
    let mid = cols.saturating_sub(1) as f64 / 2.0;
    if f.placement == Placement::InLanes {
        let obstacles = lane_obstacles(&f, cols, &starts, &mut rng);
        return field_scenario(&f, vehicles, graph, positions, leader, obstacles);
    }
    let obstacles = cells[..wanted]
        .iter()
        .map(|&(r, c)| {
            // Row r counts back from the front row at x = 0; rows beyond `rows` lie ahead.
            let x = if r < rows {
                -(r as f64) * f.spacing
            } else {
                (r - rows + 1) as f64 * f.spacing
            };
            let y = (mid - c as f64) * f.spacing;
            let jitter = 0.15 * f.spacing;
            Obstacle {
                centre: Vector2::new(
                    x - 0.5 * f.spacing + jitter * (rng.next() - 0.5),
                    y - 0.5 * f.spacing + jitter * (rng.next() - 0.5),
                ),
                radius: 0.15 * f.spacing,
                safety_distance: 0.25 * f.spacing,
                motion: ObstacleMotion::Fixed,
            }
        })
        .collect();
    field_scenario(&f, vehicles, graph, positions, leader, obstacles)
}

/// Obstacles on the lanes of a field's formation: `obstacles_per_vehicle · vehicles` discs,
/// each on a random lane (the y of a grid column, within ±10 % of the spacing) at a random x
/// over the stretch the formation covers during the run (from its last row's start to where
/// its front arrives). A draw within 0.35 spacings of a vehicle's start (past its safety
/// distance of 0.25 spacings) is drawn again. Sizes as `cruise`: radius 0.15 and safety
/// distance 0.25 of the spacing.
fn lane_obstacles(
    f: &FieldSpec,
    cols: usize,
    starts: &[Vector2<f64>],
    rng: &mut Rng,
) -> Vec<Obstacle> {
    let s = f.spacing;
    let rows = starts.len().div_ceil(cols);
    let travel = f.steps as f64 * f.dt * 1.0;
    let (x0, x1) = (-((rows - 1) as f64) * s, travel);
    let wanted = (f.vehicles as f64 * f.obstacles_per_vehicle).round() as usize;
    let mid = cols.saturating_sub(1) as f64 / 2.0;
    let clear = 0.35 * s;
    // The starts near (x, y): the slots of the 3 × 3 grid cells around it.
    let too_close = |p: Vector2<f64>| {
        let r = (-p.x / s).round() as i64;
        let c = (mid - p.y / s).round() as i64;
        (r - 1..=r + 1).any(|r| {
            (c - 1..=c + 1).any(|c| {
                r >= 0
                    && c >= 0
                    && (c as usize) < cols
                    && starts
                        .get(r as usize * cols + c as usize)
                        .is_some_and(|q| (q - p).norm() < clear)
            })
        })
    };
    let mut obstacles = Vec::with_capacity(wanted);
    // A bound on the draws, for a stretch too crowded to take them all (never at the built-in
    // sizes: about 1 % of draws are rejected).
    for _ in 0..100 * wanted.max(1) {
        if obstacles.len() == wanted {
            break;
        }
        let lane = ((rng.next() * cols as f64) as usize).min(cols - 1);
        let y = (mid - lane as f64) * s + 0.2 * s * (rng.next() - 0.5);
        let x = x0 + (x1 - x0) * rng.next();
        let centre = Vector2::new(x, y);
        if !too_close(centre) {
            obstacles.push(Obstacle {
                centre,
                radius: 0.15 * s,
                safety_distance: 0.25 * s,
                motion: ObstacleMotion::Fixed,
            });
        }
    }
    obstacles
}

/// The scenario of a field: formation, mission +x at 1 m/s, barrier settings.
fn field_scenario(
    f: &FieldSpec,
    vehicles: Vec<VehicleSpec>,
    graph: Graph,
    positions: Vec<Vector2<f64>>,
    leader: usize,
    obstacles: Vec<Obstacle>,
) -> Scenario {
    Scenario {
        name: f.name.to_string(),
        vehicles,
        formation: Some(FormationSpec {
            graph,
            positions: positions.clone(),
            kind: TargetKind::Displacement,
            anchoring: Anchoring::ShapeOnly,
            gain: 0.5,
        }),
        obstacles,
        shapes: Vec::new(),
        mission: Mission {
            target: Some(Vector2::new(1e4, positions[leader].y)),
            speed: 1.0,
            form_first: false,
            stop_at_target: false,
            ..Mission::default()
        },
        avoidance: Avoidance {
            separation: f.separation,
            // Λ = 2 1/s and no extra band: the barriers bind within 1.1·v_max/Λ ≈ 0.66 m of
            // their boundary, so the neighbour and obstacle look-ups cover a small disc.
            barrier: towfleet_task::BarrierParams {
                gain: 2.0,
                activation_band: 0.0,
                ..towfleet_task::BarrierParams::default()
            },
            ..Avoidance::default()
        },
        numerics: Numerics {
            dt: f.dt,
            duration: f.steps as f64 * f.dt,
            integrator: Integrator::Rk4,
            record_every: usize::MAX,
            ..Numerics::default()
        },
        current: towfleet_dynamics::Current::None,
        stack: crate::StackSpec::default(),
        tow: None,
    }
}

/// `n` independent vehicles on a grid of 2 m (40 columns or fewer), each going to its point
/// reflection through the grid's centre at 1 m/s: 0.05 s steps for 30 s.
fn crowd(n: usize) -> Scenario {
    const SPACING: f64 = 2.0;
    let cols = n.clamp(1, 40);
    let rows = n.div_ceil(cols);
    let centre = Vector2::new(
        (cols - 1) as f64 * SPACING / 2.0,
        (rows - 1) as f64 * SPACING / 2.0,
    );
    let model = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 });
    let vehicles = (0..n)
        .map(|i| {
            let p = Vector2::new((i % cols) as f64 * SPACING, (i / cols) as f64 * SPACING);
            let to = 2.0 * centre - p;
            let heading = (to.y - p.y).atan2(to.x - p.x);
            let mut v = VehicleSpec::new(
                &format!("v{i}"),
                Role::Follower,
                model,
                VehicleState {
                    eta: Vector3::new(p.x, p.y, heading),
                    nu: Vector3::zeros(),
                },
            );
            v.radius = 0.5;
            v.target = Some(to);
            v
        })
        .collect();
    Scenario {
        name: "bench-crowd".into(),
        vehicles,
        formation: None,
        obstacles: Vec::new(),
        shapes: Vec::new(),
        mission: Mission {
            stop_at_target: false,
            ..Mission::default()
        },
        avoidance: Avoidance {
            separation: 0.1,
            ..Avoidance::default()
        },
        numerics: Numerics {
            dt: 0.05,
            duration: 30.0,
            integrator: Integrator::Rk4,
            record_every: usize::MAX,
            ..Numerics::default()
        },
        current: towfleet_dynamics::Current::None,
        stack: crate::StackSpec::default(),
        tow: None,
    }
}

/// Vehicles of the `coast` workload (100).
pub const COAST_VEHICLES: usize = 100;

/// Edges of the `coast` workload's coastline (10,000).
pub const COAST_EDGES: usize = 10_000;

/// The coastline's height (m) at x (m): three sines (periods 173, 41 and 11 m) and a seeded
/// roughness of ±0.15 m per point.
fn coast_height(x: f64, rough: f64) -> f64 {
    use std::f64::consts::TAU;
    4.0 * (TAU * x / 173.0).sin()
        + 2.0 * (TAU * x / 41.0 + 1.3).sin()
        + 0.8 * (TAU * x / 11.0 + 0.4).sin()
        + 0.3 * (rough - 0.5)
}

/// The `coast` scene: a 10,000-edge polyline along x (1 m edges, land to the south, margin
/// 0.2 m), 100 kinematic vehicles (1 m/s, radius 0.25 m) at stations 97 m apart, each with its
/// own target 200 m ahead, in three kinds of lane by turns: 3 m above the coast's mean height
/// (the coast's bulges, up to 7 m high, push the vehicle over them: its shape barriers bind),
/// 0.5–2 m above the highest point of the coast over its stretch (within the barriers' reach of
/// that point), and 5–12 m out at sea with a star island (10 vertices, radius 1.4–2.6 m, margin
/// 0.3 m) 50 m ahead. 0.05 s steps for 100 s: every vehicle travels about 100 m.
fn coast() -> Result<Scenario, SimError> {
    let built = |what: &str, source| SimError::Shape {
        field: "coast".into(),
        shape: what.to_string(),
        source,
        at: None,
    };
    let mut rng = Rng(0x00c0_a575);
    let coastline: Vec<Vector2<f64>> = (0..=COAST_EDGES)
        .map(|k| {
            let x = k as f64;
            Vector2::new(x, coast_height(x, rng.next()))
        })
        .collect();
    let highest = |x0: f64, x1: f64| {
        coastline
            .iter()
            .filter(|p| p.x >= x0 && p.x <= x1)
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let model = VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 });
    let mut vehicles = Vec::with_capacity(COAST_VEHICLES);
    let mut shapes = Vec::new();
    let mut coast = crate::scenario::ShapeObstacle::polyline(coastline.clone())
        .map_err(|e| built("the coastline", e))?;
    coast.name = Some("coast".into());
    coast.margin = 0.2;
    shapes.push(coast);
    for i in 0..COAST_VEHICLES {
        let x = 50.0 + 97.0 * i as f64;
        let (lane, start_y, target_y, island) = match i % 3 {
            // Across the bulges: 3 m above the coast's mean, so the barriers push the vehicle
            // over every bulge higher than that (starting and ending clear of the coast).
            0 => {
                let lane: f64 = 3.0;
                (
                    lane,
                    lane.max(highest(x - 2.0, x + 2.0) + 1.0),
                    lane.max(highest(x + 198.0, x + 202.0) + 1.0),
                    false,
                )
            }
            // Just clear of the highest point ahead: within reach of it as it passes.
            1 => {
                let lane = highest(x - 10.0, x + 210.0) + 0.5 + 1.5 * rng.next();
                (lane, lane, lane, false)
            }
            // Out at sea, past an island.
            _ => {
                let lane = highest(x - 10.0, x + 210.0) + 5.0 + 7.0 * rng.next();
                (lane, lane, lane, true)
            }
        };
        let mut v = VehicleSpec::new(
            &format!("v{i}"),
            Role::Follower,
            model,
            VehicleState {
                eta: Vector3::new(x, start_y, 0.0),
                nu: Vector3::zeros(),
            },
        );
        v.radius = 0.25;
        v.target = Some(Vector2::new(x + 200.0, target_y));
        vehicles.push(v);
        if island {
            let centre = Vector2::new(x + 50.0, lane + 2.0 * (rng.next() - 0.5));
            let points = (0..10)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / 10.0;
                    let r = 1.4 + 1.2 * rng.next();
                    centre + Vector2::new(r * a.cos(), r * a.sin())
                })
                .collect();
            let mut island = crate::scenario::ShapeObstacle::polygon(points)
                .map_err(|e| built("an island", e))?;
            island.name = Some(format!("island {}", shapes.len()));
            island.margin = 0.3;
            shapes.push(island);
        }
    }
    Ok(Scenario {
        name: "bench-coast".into(),
        vehicles,
        formation: None,
        obstacles: Vec::new(),
        shapes,
        mission: Mission {
            stop_at_target: false,
            ..Mission::default()
        },
        avoidance: Avoidance::default(),
        numerics: Numerics {
            dt: 0.05,
            duration: 100.0,
            integrator: Integrator::Rk4,
            record_every: usize::MAX,
            ..Numerics::default()
        },
        current: towfleet_dynamics::Current::None,
        stack: crate::StackSpec::default(),
        tow: None,
    })
}

/// Builds and runs workload `name` (optionally with `vehicles` and `threads`), timing setup and
/// the stepping loop separately. The threads are capped as any scenario's
/// ([`ThreadPlan`](crate::ThreadPlan):
/// at the machine's parallelism and at one per 512 vehicles, rounded up); the report gives those used.
///
/// # Errors
///
/// Those of [`workload`] (checked before anything is built) and of the simulation.
pub fn run_workload(
    name: &str,
    vehicles: Option<usize>,
    threads: Option<usize>,
) -> Result<BenchReport, SimError> {
    // Setup counts building the scene (for `case3`, parsing the embedded TOML) and the
    // simulation: "end to end" is everything but file output.
    let t0 = Instant::now();
    let mut sc = workload(name, vehicles)?;
    if let Some(t) = threads {
        sc.numerics.threads = t;
    }
    let mut sim = Simulation::new(&sc)?;
    // The report reads the clearances and the final state, not the summary's per-vehicle
    // tracks: the run skips them (the numpy baseline computes none either).
    sim.set_track_metrics(false);
    let setup = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    sim.step_n(u64::MAX)?;
    let wall = t1.elapsed().as_secs_f64();
    let n = sc.vehicles.len();
    let steps = sim.steps();
    let (margin, separation) = sim.closest();
    let composition = sim
        .composition_stats()
        .iter()
        .fold(crate::CompositionStats::default(), |a, b| a.merge(*b));
    let finite = |x: f64| x.is_finite().then_some(x);
    let vehicle_steps = (n as f64) * steps as f64;
    Ok(BenchReport {
        workload: name.to_string(),
        vehicles: n,
        steps,
        threads: sim.threads(),
        parallel_share: sim.parallel_steps() as f64 / (steps.max(1) as f64),
        vehicle_steps_per_s: vehicle_steps / wall.max(1e-12),
        ns_per_vehicle_step: wall * 1e9 / vehicle_steps.max(1.0),
        wall_time_s: wall,
        setup_time_s: setup,
        end_to_end_s: setup + wall,
        runs: 1,
        end_to_end_min_s: setup + wall,
        end_to_end_max_s: setup + wall,
        mix: None,
        mix_bounds: mix_bounds(name),
        mix_violations: Vec::new(),
        min_safety_margin_m: finite(margin),
        min_vehicle_separation_m: finite(separation),
        infeasible_vehicle_steps: composition.infeasible_steps,
        max_relaxation: composition.max_relaxation,
        final_state_digest: state_digest(sim.vehicles()),
    })
}

/// The mix of workload `name` (with `vehicles`): one run on one thread with
/// [`Simulation::set_mix_tracking`] on (the mix does not depend on the thread count), and the
/// bounds it breaks (checked at the default vehicle count only, for which they are stated).
///
/// # Errors
///
/// Those of [`workload`] and of the simulation.
pub fn workload_mix(
    name: &str,
    vehicles: Option<usize>,
) -> Result<(crate::Mix, Vec<String>), SimError> {
    let sc = workload(name, vehicles)?;
    let mut sim = Simulation::with_exact_threads(&sc, 1)?;
    sim.set_mix_tracking(true);
    sim.step_n(u64::MAX)?;
    let mix = sim.mix().ok_or(SimError::InvalidValue {
        field: "mix".into(),
        value: f64::NAN,
        reason: "mix tracking was on",
    })?;
    let violations = match mix_bounds(name) {
        Some(b) if Some(sc.vehicles.len()) == default_vehicles(name) => b.violations(&mix),
        _ => Vec::new(),
    };
    Ok((mix, violations))
}

/// Runs workload `name` `repeat` times (at least once) in this process, each from a fresh
/// [`Simulation`], and reports the run with the median stepping wall time, with the fastest
/// and slowest end-to-end times beside it. Every run computes the same trajectory (runs are
/// deterministic); repeating only filters the machine's timing noise. With `with_mix`, one
/// more run, not timed, counts the mix ([`workload_mix`]); the timed runs never count it.
///
/// # Errors
///
/// Those of [`run_workload`]; a `repeat` of 0 runs once.
pub fn run_workload_repeated(
    name: &str,
    vehicles: Option<usize>,
    threads: Option<usize>,
    repeat: usize,
    with_mix: bool,
) -> Result<BenchReport, SimError> {
    let mut reports = Vec::with_capacity(repeat.max(1));
    for _ in 0..repeat.max(1) {
        reports.push(run_workload(name, vehicles, threads)?);
    }
    let min = reports
        .iter()
        .map(|r| r.end_to_end_s)
        .fold(f64::INFINITY, f64::min);
    let max = reports.iter().map(|r| r.end_to_end_s).fold(0.0, f64::max);
    let runs = reports.len();
    reports.sort_by(|a, b| a.wall_time_s.total_cmp(&b.wall_time_s));
    let mut median = reports.swap_remove(runs / 2);
    median.runs = runs;
    median.end_to_end_min_s = min;
    median.end_to_end_max_s = max;
    if with_mix {
        let (mix, violations) = workload_mix(name, vehicles)?;
        median.mix = Some(mix);
        median.mix_violations = violations;
    }
    Ok(median)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The final-state digest is the same on one thread and on two (runs are bit-identical
    /// whatever the thread count), and it changes with the trajectory.
    #[test]
    fn final_state_digest_is_thread_independent_and_not_constant() {
        let one = run_workload("large", Some(600), Some(1)).expect("runs");
        let two = run_workload("large", Some(600), Some(2)).expect("runs");
        assert_eq!(one.final_state_digest, two.final_state_digest);
        let sc = workload("large", Some(600)).expect("builds");
        let start = Simulation::new(&sc).expect("builds");
        assert_ne!(state_digest(start.vehicles()), one.final_state_digest);
        assert_eq!(one.final_state_digest.len(), 16);
    }

    /// Every vehicle count from 1 to the cap builds a valid scene (0 once panicked on an index);
    /// 0, the cap + 1 and a count for case3 are typed errors.
    #[test]
    fn workloads_build_at_every_edge_of_the_vehicle_count() {
        for name in ["medium", "large", "crowd"] {
            for n in [1, 2, 3, 4, 5, 7, MAX_VEHICLES] {
                let sc = workload(name, Some(n)).expect("builds");
                assert_eq!(sc.vehicles.len(), n, "{name} {n}");
                if n < 10 {
                    Simulation::new(&sc)
                        .expect("valid")
                        .step_n(3)
                        .expect("steps");
                }
            }
            for n in [0, MAX_VEHICLES + 1, usize::MAX] {
                assert!(
                    matches!(workload(name, Some(n)), Err(SimError::InvalidValue { .. })),
                    "{name} {n}"
                );
            }
        }
        assert!(matches!(
            workload("case3", Some(3)),
            Err(SimError::InvalidValue { .. })
        ));
        assert!(matches!(
            workload("huge", None),
            Err(SimError::UnknownWorkload { .. })
        ));
        assert!(matches!(
            run_workload("medium", Some(0), None),
            Err(SimError::InvalidValue { .. })
        ));
    }
}
