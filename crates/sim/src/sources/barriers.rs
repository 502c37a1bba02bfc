//! The safety sources: obstacle barriers (eq. 37-42) and vehicle–vehicle separation barriers,
//! each with its own Verlet candidate lists.
//!
//! The obstacle lists (skin 2 s, obstacles are fixed) are rebuilt once a vehicle has moved 2 s
//! since their build; the neighbour lists (skin s, with a neighbour grid) as soon as two
//! vehicles may have moved s relative to each other. So at every step a pair within reach is
//! among the candidates, and the stack is the same as a fresh grid query would give, whatever
//! the skin (`tests/verlet.rs`); per step a vehicle only filters its few candidates.

use nalgebra::Vector2;
use towfleet_task::{BarrierParams, MovingObstacleTask, Task, TaskContext, barrier_eval};

use super::lists::{ChunkedLists, LIST_HEADROOM_PER_VEHICLE, LIST_RADIUS_SLACK};
use super::shapes::ShapeBarriers;
use crate::SimError;
use crate::grid::Grid;
use crate::source::{TaskOut, TaskSource, WorldView};

/// The barriers' influence band is at least this factor times v_max/Λ (default 1.1): beyond
/// the band a barrier could only bind an approach faster than Λδ, so with δ ≥ v_max/Λ it never
/// drops out while it constrains.
pub const BAND_SPEED_FACTOR: f64 = 1.1;

/// The obstacle lists' skin is this factor times s (default 2). Obstacles do not move, so those
/// lists stay valid until a vehicle has moved the whole of their skin (every 2 s of travel),
/// and obstacles are sparse enough that the wider radius adds few candidates.
pub const OBSTACLE_SKIN_FACTOR: f64 = 2.0;

/// Barrier gain and influence band, each from the source's own parameter or the scenario's
/// `[avoidance]`, the band raised to [`BAND_SPEED_FACTOR`]·v_max/Λ (the safety distance 0, set
/// per task). Shared by every barrier-like source (obstacles, separation, comm-range, tether).
pub(crate) fn resolve(
    world: &WorldView<'_>,
    gain: Option<f64>,
    band: Option<f64>,
) -> BarrierParams {
    let a = &world.scenario.avoidance.barrier;
    let gain = gain.unwrap_or(a.gain);
    let v_max = world.max_speeds.iter().copied().fold(0.0, f64::max);
    let band = band
        .unwrap_or(a.activation_band)
        .max(0.0)
        .max(BAND_SPEED_FACTOR * v_max / gain);
    BarrierParams {
        safety_distance: 0.0,
        activation_band: band,
        gain,
    }
}

/// Obstacle barriers: for each obstacle within reach, σ = |η − P₀| ≥ d + rᵢ + mᵢ (the
/// obstacle's safety distance, the vehicle's radius and its reaction margin at its speed,
/// [`WorldView::reaction_margin`]): the fixed ones in obstacle order, then the moving ones.
/// The margin reported is to d + rᵢ. Then the barriers of the polygon and polyline obstacles,
/// one per edge within reach (see `sources::shapes`). Built-in name `obstacles`.
///
/// A moving obstacle's barrier is [`MovingObstacleTask`]: its reference gains r̂·v_o, so the
/// vehicle keeps σ̇ ≥ −Λ(σ − d) relative to the obstacle, and its band is widened to
/// [`BAND_SPEED_FACTOR`]·(v_max + |v_o|max)/Λ (the closing speed can be the sum of both). Moving
/// obstacles are found on a grid of their current centres rebuilt every step (O(moving
/// obstacles)); the fixed ones through the Verlet lists.
#[derive(Clone, Debug, Default)]
pub struct ObstacleSource {
    /// Barrier gain Λ (1/s; default: `avoidance.gain`).
    pub gain: Option<f64>,
    /// Influence band δ (m; default: `avoidance.activation_band`, raised to 1.1·v_max/Λ).
    pub band: Option<f64>,
    params: BarrierParams,
    reach: f64,
    /// The fixed obstacles' indices; the grid and the lists hold positions in this list.
    fixed: Vec<u32>,
    grid: Grid,
    lists: ChunkedLists,
    /// The polygon and polyline barriers (`sources::shapes`), boxed: a scene without shapes
    /// keeps the source as small as it was (one pointer).
    shapes: Box<ShapeBarriers>,
    /// Whether the scene has shapes (read in `push` without following the box).
    has_shapes: bool,
    moving: MovingDiscs,
}

/// The moving obstacles of an [`ObstacleSource`]: their indices, a grid of their centres now,
/// and their barriers' parameters.
#[derive(Clone, Debug, Default)]
struct MovingDiscs {
    index: Vec<u32>,
    centres: Vec<Vector2<f64>>,
    params: BarrierParams,
    reach: f64,
    grid: Grid,
}

impl ObstacleSource {
    /// Obstacle barriers with the given gain Λ (1/s) and band δ (m); `None` takes the
    /// scenario's `[avoidance]` value.
    pub fn new(gain: Option<f64>, band: Option<f64>) -> Self {
        Self {
            gain,
            band,
            ..Self::default()
        }
    }
}

#[cfg(test)]
impl ObstacleSource {
    /// The polygon and polyline barriers (for the crate's tests).
    pub(crate) fn shape_barriers(&self) -> &ShapeBarriers {
        &self.shapes
    }
}

impl TaskSource for ObstacleSource {
    fn name(&self) -> &str {
        "obstacles"
    }

    fn init(&mut self, world: &WorldView<'_>) -> Result<(), SimError> {
        self.params = resolve(world, self.gain, self.band);
        let obstacles = world.obstacles();
        let max_radius = world.radii.iter().copied().fold(0.0, f64::max);
        let max_margin = world.max_reaction_margin();
        let is_fixed = |k: &usize| !obstacles[*k].is_moving();
        self.fixed = (0..obstacles.len())
            .filter(is_fixed)
            .map(|k| k as u32)
            .collect();
        let max_safety = self
            .fixed
            .iter()
            .map(|&k| obstacles[k as usize].safety_distance)
            .fold(0.0, f64::max);
        self.reach = max_safety + max_radius + max_margin + self.params.activation_band;
        let centres: Vec<Vector2<f64>> = self
            .fixed
            .iter()
            .map(|&k| obstacles[k as usize].centre)
            .collect();
        self.grid.rebuild(&centres, self.reach.max(1e-3));
        // Room per vehicle: the most fixed obstacles a list can hold. Every candidate of a
        // list of radius R lies within 2R of any other, so no list holds more than the most
        // centres within 2R of one centre: with room for that, a rebuild never allocates
        // (obstacles in the lanes once outgrew the default room in a step).
        let list_radius =
            (self.reach + OBSTACLE_SKIN_FACTOR * world.skin) * (1.0 + LIST_RADIUS_SLACK);
        let grid = &self.grid;
        let densest = centres
            .iter()
            .map(|c| {
                let mut k = 0usize;
                grid.for_each_near(c, 2.0 * list_radius, |j| {
                    k += usize::from((centres[j] - c).norm() <= 2.0 * list_radius);
                });
                k
            })
            .max()
            .unwrap_or(0);
        self.lists.bound = densest;
        self.lists.init(world);
        // Moving obstacles: the band allows for the closing speed v_max + |v_o|, the margin
        // for the relative approach.
        let m = &mut self.moving;
        m.index = (0..obstacles.len())
            .filter(|k| !is_fixed(k))
            .map(|k| k as u32)
            .collect();
        m.centres = vec![Vector2::zeros(); m.index.len()];
        m.grid.reserve(m.index.len());
        let moving = || m.index.iter().map(|&k| &obstacles[k as usize]);
        let vo_max = moving().map(|o| o.motion.max_speed()).fold(0.0, f64::max);
        let v_max = world.max_speeds.iter().copied().fold(0.0, f64::max);
        let band = self
            .params
            .activation_band
            .max(BAND_SPEED_FACTOR * (v_max + vo_max) / self.params.gain);
        m.params = BarrierParams {
            activation_band: band,
            ..self.params
        };
        let safety = moving().map(|o| o.safety_distance).fold(0.0, f64::max);
        // A moving obstacle's margin drifts in the flow V_c − v_o (`WorldView::flow_drift`).
        let moving_margin = world.max_reaction_margin_in(world.current_bound + vo_max);
        m.reach = safety + max_radius + moving_margin.max(max_margin) + vo_max * world.dt + band;
        self.has_shapes = !world.shapes().is_empty();
        self.shapes.init(world, &self.params)
    }

    fn prepare(&mut self, world: &WorldView<'_>) {
        if self.has_shapes {
            self.shapes.prepare(world);
        }
        let m = &mut self.moving;
        if !m.index.is_empty() {
            for (c, &k) in m.centres.iter_mut().zip(&m.index) {
                *c = world.obstacle_centres[k as usize];
            }
            m.grid.rebuild(&m.centres, m.reach.max(1e-3));
        }
        if self.fixed.is_empty() {
            return;
        }
        let skin = OBSTACLE_SKIN_FACTOR * world.skin;
        let moved = self.lists.any_moved(world, skin);
        if self.lists.built && self.lists.skin == skin && !moved {
            return;
        }
        let reach = (self.reach + skin) * (1.0 + LIST_RADIUS_SLACK);
        let obstacles = world.obstacles();
        let (grid, fixed) = (&self.grid, &self.fixed);
        let positions = world.positions;
        self.lists.rebuild(world, skin, |i, near| {
            let p = positions[i];
            grid.for_each_near(&p, reach, |j| {
                let k = fixed[j];
                if (obstacles[k as usize].centre - p).norm_squared() <= reach * reach {
                    near.push(k);
                }
            });
        });
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        let p = ctx.position;
        let radius = world.radii[i];
        let reach2 = self.reach * self.reach;
        let obstacles = world.obstacles();
        // In obstacle order: the candidates are sorted, so filtering keeps the order.
        for &k in self.lists.get(i) {
            let o = &obstacles[k as usize];
            // One offset and one square root per candidate: the filter, the margin, the
            // reaction margin and the barrier share them (bit for bit what each computed).
            let r = p - o.centre;
            let dist2 = r.norm_squared();
            if dist2 > reach2 {
                continue;
            }
            let d = o.safety_distance + radius;
            let dist = dist2.sqrt();
            out.report_obstacle_distance(dist, d, || o.radius + radius, k, i);
            let margin = world.reaction_margin_towards(i, -r, dist);
            // Beyond its band (the reach allows for the largest margin) the barrier is off.
            if dist >= d + margin + self.params.activation_band {
                continue;
            }
            let params = BarrierParams {
                safety_distance: d + margin,
                ..self.params
            };
            out.push(barrier_eval(r, dist, &params, ctx.heading));
        }
        if !self.moving.index.is_empty() {
            self.push_moving(world, i, ctx, out);
        }
        if self.has_shapes {
            self.shapes.push(world, i, ctx, out);
        }
    }

    fn rebuilds(&self) -> u64 {
        self.lists.builds + self.shapes.rebuilds()
    }
}

impl ObstacleSource {
    /// The moving obstacles' barriers for vehicle `i`, in the grid's order (deterministic).
    #[inline(never)]
    fn push_moving(
        &self,
        world: &WorldView<'_>,
        i: usize,
        ctx: &TaskContext,
        out: &mut TaskOut<'_>,
    ) {
        let m = &self.moving;
        let p = ctx.position;
        let radius = world.radii[i];
        let obstacles = world.obstacles();
        m.grid.for_each_near(&p, m.reach, |j| {
            let k = m.index[j] as usize;
            let (c, v) = (m.centres[j], world.obstacle_velocities[k]);
            let d = obstacles[k].safety_distance + radius;
            let dist = (p - c).norm();
            out.report_obstacle_distance(dist, d, || obstacles[k].radius + radius, k as u32, i);
            let margin = world.reaction_margin_moving(i, c, v);
            if dist >= d + margin + m.params.activation_band {
                return;
            }
            let e = MovingObstacleTask {
                centre: c,
                velocity: v,
                params: BarrierParams {
                    safety_distance: d + margin,
                    ..m.params
                },
            }
            .evaluate(ctx);
            // A reference above zero asks for a speed away from the obstacle: plan within the
            // vehicle's maximum speed rather than scaling the result down afterwards.
            out.demands_speed |= e.rate.x > 0.0;
            out.push(e);
        });
    }
}

/// Vehicle–vehicle separation barriers: for each other vehicle j within reach,
/// σ = |ηᵢ − ηⱼ| ≥ d + rᵢ + rⱼ + mᵢ + mⱼ (the separation distance, both body radii and both
/// reaction margins, [`WorldView::reaction_margin`]), in index order.
/// Off when d + 2·max r is 0. Built-in name `separation`.
///
/// Each vehicle of a pair carries its own copy of the barrier, n·vᵢ ≥ −Λ(σ − d) + n·v̄ with n
/// the unit vector from j to i. Not reciprocal (the default), v̄ = 0: each treats the other as
/// standing still, and vᵢ = 0 always satisfies every barrier outside its safety distance, so
/// a level of them is never infeasible. Reciprocal, v̄ = (vᵢ + vⱼ)/2 is the pair's mean
/// velocity at the start of the step: each vehicle takes half of the correction the pair
/// needs (ORCA's reciprocity), and two vehicles moving together are not held back, but
/// standing still may no longer be allowed, and a squeezed vehicle's level can be infeasible
/// (then relaxed, and the pair's distance can dip below d). Either way, if both vehicles keep
/// their barriers, σ̇ = n·(vᵢ' − vⱼ') ≥ −2Λ(σ − d), so that, moving in straight lines for a
/// step dt with 2Λ·dt ≤ 1, σ − d never turns negative (σ is convex in the positions).
#[derive(Clone, Debug, Default)]
pub struct SeparationSource {
    /// Separation d kept between bodies (m; default: `avoidance.separation`).
    pub distance: Option<f64>,
    /// Barrier gain Λ (1/s; default: `avoidance.gain`).
    pub gain: Option<f64>,
    /// Influence band δ (m; default: `avoidance.activation_band`, raised to 1.1·v_max/Λ).
    pub band: Option<f64>,
    /// Reciprocal barriers (default: `avoidance.reciprocal`).
    pub reciprocal: Option<bool>,
    params: BarrierParams,
    separation: f64,
    shared: bool,
    /// Closest approach assumed for sizing the candidate lists (m).
    spacing: f64,
    reach: f64,
    grid: Grid,
    lists: ChunkedLists,
    /// The pairs within the lists' radius found by a rebuild, one buffer per band of grid
    /// rows (searched in parallel), and the lists' fill cursors (kept between rebuilds: they
    /// grow only past their high-water marks).
    bands: Vec<Vec<(u32, u32)>>,
    cursor: Vec<u32>,
}

impl SeparationSource {
    /// Separation barriers keeping `distance` (m) between bodies, with gain Λ (1/s) and band δ
    /// (m); `None` takes the scenario's `[avoidance]` value.
    pub fn new(distance: Option<f64>, gain: Option<f64>, band: Option<f64>) -> Self {
        Self {
            distance,
            gain,
            band,
            ..Self::default()
        }
    }
}

/// Bands of grid rows the neighbour lists' pair search is split into at most (default 4), one
/// per chunk of the step's parallel work: each band keeps room for every pair, so more bands
/// would cost memory for little speed on a rebuild every few steps.
const MAX_PAIR_BANDS: usize = 4;

/// Fraction of the separation distance assumed as the closest any two vehicles come when the
/// candidate lists are sized by packing (default 0.8, dimensionless): the barriers keep the
/// full distance up to a relaxed level's give.
const PACKING_SLACK: f64 = 0.8;

impl SeparationSource {
    fn bound_lists(&mut self, world: &WorldView<'_>, skin: f64) {
        let radius = (self.reach + skin) * (1.0 + LIST_RADIUS_SLACK);
        let others = world.vehicle_count().saturating_sub(1);
        self.lists.bound_by_packing(radius, self.spacing, others);
    }
}

impl TaskSource for SeparationSource {
    fn name(&self) -> &str {
        "separation"
    }

    fn init(&mut self, world: &WorldView<'_>) -> Result<(), SimError> {
        self.params = resolve(world, self.gain, self.band);
        self.separation = self.distance.unwrap_or(world.scenario.avoidance.separation);
        self.shared = self
            .reciprocal
            .unwrap_or(world.scenario.avoidance.reciprocal);
        let max_radius = world.radii.iter().copied().fold(0.0, f64::max);
        let min_radius = world.radii.iter().copied().fold(f64::INFINITY, f64::min);
        let d = self.separation + 2.0 * max_radius;
        self.reach = if d > 0.0 {
            d + 2.0 * world.max_reaction_margin() + self.params.activation_band
        } else {
            0.0
        };
        // The closest two vehicles come (m), less what a relaxed level may give away.
        self.spacing = PACKING_SLACK * (self.separation + 2.0 * min_radius.min(max_radius));
        self.bound_lists(world, world.skin);
        self.lists.init(world);
        // The neighbour grid's cells grow as the vehicles spread out (up to its cap): room
        // for the cap, so a rebuild never allocates (a spreading formation once did).
        if self.reach > 0.0 {
            let n = world.vehicle_count();
            self.grid.reserve(n);
            // Each band with room for every pair the packing bound allows (all the vehicles
            // may crowd into one band), so that a rebuild never allocates.
            let bands = world.exec.chunks().clamp(1, MAX_PAIR_BANDS);
            let room = n * self.lists.bound.max(LIST_HEADROOM_PER_VEHICLE) / 2;
            self.bands = (0..bands).map(|_| Vec::with_capacity(room)).collect();
            self.cursor = Vec::with_capacity(n);
        }
        Ok(())
    }

    fn prepare(&mut self, world: &WorldView<'_>) {
        if self.reach <= 0.0 {
            return;
        }
        let skin = world.skin;
        let moved = self.lists.relative_moved(world, skin);
        if self.lists.built && self.lists.skin == skin && !moved {
            return;
        }
        // Every pair within the lists' radius once: the grid's close pairs (cells of that
        // side, a half stencil each), filtered by the distance. Each pair is one test for both
        // lists, where a query per vehicle tested it twice, and the queries' set-up is gone
        // (`large` 3,090.4 → 3,010.8 M instructions under callgrind, `crowd` 3,327.1 → 3,310.3 M,
        // `medium` 461.9 → 458.0 M; 5.5 M of `large`'s are the bands' below: one band, 3,005.3).
        let reach = (self.reach + skin) * (1.0 + LIST_RADIUS_SLACK);
        self.grid
            .rebuild(world.positions, reach * (1.0 + crate::grid::PAIR_SLACK));
        self.bound_lists(world, skin);
        // In bands of grid rows, one per chunk of the step's parallel work; the lists are the
        // same whatever the bands (sorted sets).
        let positions = world.positions;
        let r2 = reach * reach;
        let grid = &self.grid;
        let band = grid.rows().div_ceil(self.bands.len().max(1)).max(1);
        world.exec.for_each(&mut self.bands, |b, pairs| {
            pairs.clear();
            grid.for_each_close_pair_in_rows(b * band..(b + 1) * band, |i, j| {
                if (positions[j] - positions[i]).norm_squared() <= r2 {
                    pairs.push((i as u32, j as u32));
                }
            });
            if pairs.capacity() < 2 * pairs.len() {
                pairs.reserve(pairs.len());
            }
        });
        self.lists
            .rebuild_from_pairs(positions.len(), &self.bands, &mut self.cursor, skin);
    }

    #[inline(always)]
    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        if self.reach <= 0.0 {
            return;
        }
        let p = ctx.position;
        let reach2 = self.reach * self.reach;
        let ri = world.radii[i];
        for &j in self.lists.get(i) {
            let j = j as usize;
            let q = world.positions[j];
            // One offset and one square root per candidate (see the obstacles' loop).
            let r = p - q;
            let dist2 = r.norm_squared();
            if dist2 > reach2 {
                continue;
            }
            let bodies = ri + world.radii[j];
            let dist = dist2.sqrt();
            out.report_vehicle_distance(dist, dist - bodies);
            let params = BarrierParams {
                safety_distance: self.separation
                    + bodies
                    + world.reaction_margin_towards(i, -r, dist)
                    + world.reaction_margin_towards(j, r, dist),
                ..self.params
            };
            // Beyond its band the barrier is inactive (`barrier_activation` is 0 exactly
            // there), which composes to nothing: not pushed, as the obstacles' are not. The
            // pair still counts as a neighbour above (the composition's speed bound).
            if dist >= params.safety_distance + params.activation_band.max(0.0) {
                continue;
            }
            let mut e = barrier_eval(r, dist, &params, ctx.heading);
            if self.shared {
                let mean = (ctx.velocity + world.velocities[j]) * 0.5;
                e.rate.x += e.jacobian[(0, 0)] * mean.x + e.jacobian[(0, 1)] * mean.y;
            }
            out.push(e);
        }
    }

    fn rebuilds(&self) -> u64 {
        self.lists.builds
    }
}
