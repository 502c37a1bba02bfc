//! The barriers of the polygon and polyline obstacles ([`crate::ShapeObstacle`]), the part of
//! the built-in `obstacles` source ([`super::ObstacleSource`]) that is not about discs: it owns
//! a [`ShapeBarriers`] and calls its `init`, `prepare` and `push`.
//!
//! **One barrier per nearby edge.** For every edge within reach, σ = |η − q| with q the edge's
//! nearest point (m), kept at σ ≥ margin + rᵢ + mᵢ (the shape's margin, the vehicle's radius
//! and its reaction margin towards q, [`WorldView::reaction_margin`]) with the gain and band
//! of the disc barriers: exactly a disc barrier of radius 0 at q ([`ObstacleTask`]), whose
//! Jacobian is the unit gradient (η − q)ᵀ/σ. Every segment's distance is smooth away from the
//! segment, so each barrier's normal turns continuously as the vehicle moves, and the level
//! solves them together (`task::planar`). The distance to the whole shape is the least of its
//! segments', so keeping every segment keeps the shape.
//!
//! The alternative, one barrier per shape on its nearest feature, has a normal that jumps on
//! the medial axis: where two walls of one shape meet (a concave corner, the head of a bay,
//! the banks of a channel) the constraint flips from one wall to the other as the vehicle
//! crosses the middle, and the composed velocity jumps with it (chatter), while the wall that
//! is not nearest is not held at all during the step. `tests/shapes.rs` runs both: pressed
//! into a concave corner, a kinematic vehicle rests still with a barrier per edge (0 m/s of
//! summed change of its command over 20 s) and chatters on the nearest feature (696 m/s), which
//! also lets it 0.33 m inside the margin (a marine one 1.4 m); likewise at a narrow bay's head.
//!
//! **Shared vertices.** Where a vertex is the nearest point of both edges that meet there,
//! both would give the same barrier. The edge ending at the vertex (t = 1) leaves it to the
//! next edge when that edge's nearest point is the same vertex ((p − b)·(c − b) ≤ 0, the same
//! arithmetic as its own t = 0), so each vertex barrier appears once. The nearest points are
//! exact end points (`geometry::segment_nearest`), so the two agree bit for bit.
//!
//! **Polygons.** A vehicle validated to start outside cannot cross a polygon's boundary while
//! its edges' barriers hold. Should it ever be found inside (the pseudo-normal test at its
//! nearest candidate edge, [`ShapeIndex`]), that polygon's edge barriers give way to one
//! barrier pushing it out along the outward normal, σ = −distance (a disc barrier's reading
//! inside its safety distance), and the margin reported is negative. Deep inside, farther
//! than the reach from every edge, nothing is seen (it cannot get there).
//!
//! **Candidate lists.** The edges are indexed by their bounding boxes ([`ShapeIndex`]); each
//! vehicle keeps a Verlet list of the edges within reach + skin (skin
//! [`OBSTACLE_SKIN_FACTOR`]·s, shapes are fixed), rebuilt once some vehicle may have moved the
//! skin. A step filters a vehicle's candidates by the exact reach, so the result does not
//! depend on the skin, and a vehicle costs only the edges near it, whatever the shapes' size.
//! The lists' room per vehicle is bounded from the index ([`ShapeIndex::max_near`]), so a step
//! allocates nothing after warm-up (within [`MAX_SHAPE_LIST_ROOM`] entries in all).
//!
//! The margin reported ([`TaskOut::report_obstacle_margin`]) is distance − margin − rᵢ (m),
//! the body gap ([`TaskOut::report_obstacle_gap`]) distance − rᵢ: for a polyline every edge
//! within reach, for a polygon its nearest edge, signed.

use nalgebra::{Matrix2, Vector2};
use towfleet_task::{BarrierParams, ObstacleTask, Task, TaskContext, TaskEval, TaskKind};

use super::barriers::OBSTACLE_SKIN_FACTOR;
use super::lists::{ChunkedLists, LIST_RADIUS_SLACK};
use crate::SimError;
use crate::shape_index::{NONE, ShapeIndex};
use crate::source::{NO_DISC, TaskOut, WorldView};

/// Most candidate-list entries, over all vehicles, that the shape barriers keep room for in
/// advance (default 2²⁴ ≈ 1.7·10⁷ entries, 64 MB): the room per vehicle is the most edges any
/// vehicle can see ([`ShapeIndex::max_near`]) unless that times the vehicles exceeds this (an
/// unbounded reach sees every edge); beyond it the lists grow only as far as they are filled.
pub const MAX_SHAPE_LIST_ROOM: usize = 1 << 24;

/// The polygon and polyline barriers of an [`ObstacleSource`](super::ObstacleSource).
#[derive(Clone, Debug, Default)]
pub(crate) struct ShapeBarriers {
    params: BarrierParams,
    /// Largest distance at which an edge can matter (m): margin + radius + reaction margin +
    /// band, each the largest.
    reach: f64,
    index: ShapeIndex,
    lists: ChunkedLists,
}

impl ShapeBarriers {
    /// Builds the index of the scenario's shapes and sizes the lists; `params` are the disc
    /// barriers' gain and band.
    pub(crate) fn init(
        &mut self,
        world: &WorldView<'_>,
        params: &BarrierParams,
    ) -> Result<(), SimError> {
        self.params = *params;
        let shapes = world.shapes();
        if shapes.is_empty() {
            self.index = ShapeIndex::default();
            return Ok(());
        }
        let max_margin = shapes.iter().map(|s| s.margin).fold(0.0, f64::max);
        let max_radius = world.radii.iter().copied().fold(0.0, f64::max);
        self.reach =
            max_margin + max_radius + world.max_reaction_margin() + self.params.activation_band;
        self.index = ShapeIndex::new(shapes, self.reach.max(1e-3));
        self.lists.init(world);
        Ok(())
    }

    /// Rebuilds the candidate lists when some vehicle may have moved their skin.
    pub(crate) fn prepare(&mut self, world: &WorldView<'_>) {
        if self.index.is_empty() {
            return;
        }
        let skin = OBSTACLE_SKIN_FACTOR * world.skin;
        let moved = self.lists.any_moved(world, skin);
        if self.lists.built && self.lists.skin == skin && !moved {
            return;
        }
        let radius = (self.reach + skin) * (1.0 + LIST_RADIUS_SLACK);
        if !self.lists.built || self.lists.skin != skin {
            // Room per vehicle for the most edges any query of this radius can see, within
            // the overall cap.
            let vehicles = world.vehicle_count().max(1);
            self.lists.bound = self
                .index
                .max_near(radius)
                .min(MAX_SHAPE_LIST_ROOM / vehicles);
        }
        let index = &self.index;
        let positions = world.positions;
        self.lists.rebuild(world, skin, |i, near| {
            let p = positions[i];
            index.for_each_near(&p, radius, |e| {
                if index.nearest_on(e, p).distance_squared <= radius * radius {
                    near.push(e as u32);
                }
            });
        });
    }

    /// Pushes vehicle `i`'s shape barriers (in edge order) and reports its margins. Out of
    /// line: the disc barriers' loop, which calls it only in scenes with shapes, keeps the code
    /// it had without them.
    #[inline(never)]
    pub(crate) fn push(
        &self,
        world: &WorldView<'_>,
        i: usize,
        ctx: &TaskContext,
        out: &mut TaskOut<'_>,
    ) {
        if self.index.is_empty() {
            return;
        }
        let candidates = self.lists.get(i);
        let edges = &self.index.edges;
        // The candidates are sorted, and a shape's edges are consecutive: one run per shape.
        let mut k = 0;
        while k < candidates.len() {
            let shape = edges[candidates[k] as usize].shape;
            let mut end = k + 1;
            while end < candidates.len() && edges[candidates[end] as usize].shape == shape {
                end += 1;
            }
            let run = &candidates[k..end];
            let meta = &self.index.shapes[shape as usize];
            let d = meta.margin + world.radii[i];
            if !meta.polygon {
                self.push_edges(world, i, ctx, out, run, d, true);
            } else if !self.push_inside(world, i, ctx, out, run, d) {
                self.push_edges(world, i, ctx, out, run, d, false);
            }
            k = end;
        }
    }

    /// The barriers of the edges `run` (of one shape, safety distance `d` m before the reaction
    /// margin), reporting each edge's margin when `report`.
    #[allow(
        clippy::too_many_arguments,
        reason = "the push's arguments and one shape's run, on the hot path"
    )]
    #[inline(always)]
    fn push_edges(
        &self,
        world: &WorldView<'_>,
        i: usize,
        ctx: &TaskContext,
        out: &mut TaskOut<'_>,
        run: &[u32],
        d: f64,
        report: bool,
    ) {
        let p = ctx.position;
        let reach2 = self.reach * self.reach;
        let edges = &self.index.edges;
        for &e in run {
            let e = e as usize;
            let s = self.index.nearest_on(e, p);
            if s.distance_squared > reach2 {
                continue;
            }
            let dist = s.distance_squared.sqrt();
            if report {
                out.report_obstacle_distance(dist, d, || world.radii[i], NO_DISC, i);
            }
            let edge = &edges[e];
            if s.t >= 1.0 && edge.next != NONE {
                // The end vertex: the next edge gives the same barrier if its nearest point is
                // this vertex too (its t = 0).
                let c = edges[edge.next as usize].b;
                if (p - edge.b).dot(&(c - edge.b)) <= 0.0 {
                    continue;
                }
            }
            let margin = world.reaction_margin(i, s.point);
            // Beyond its band (the reach allows for the largest margin) the barrier is off.
            if dist >= d + margin + self.params.activation_band {
                continue;
            }
            out.push(
                ObstacleTask {
                    centre: s.point,
                    params: BarrierParams {
                        safety_distance: d + margin,
                        ..self.params
                    },
                }
                .evaluate(ctx),
            );
        }
    }

    /// For a polygon's edges `run`: finds the nearest within reach, reports the signed margin,
    /// and if the vehicle is inside pushes the one barrier that takes it out (returns true: the
    /// edge barriers are not pushed).
    #[inline(always)]
    fn push_inside(
        &self,
        world: &WorldView<'_>,
        i: usize,
        ctx: &TaskContext,
        out: &mut TaskOut<'_>,
        run: &[u32],
        d: f64,
    ) -> bool {
        let p = ctx.position;
        let reach2 = self.reach * self.reach;
        let mut best = None;
        for &e in run {
            let s = self.index.nearest_on(e as usize, p);
            if s.distance_squared <= reach2
                && best.is_none_or(|(_, b): (usize, towfleet_task::geometry::SegmentNearest)| {
                    s.distance_squared < b.distance_squared
                })
            {
                best = Some((e as usize, s));
            }
        }
        let Some((e, s)) = best else {
            return false;
        };
        let dist = s.distance_squared.sqrt();
        if self.index.outside(e, &s, p) {
            out.report_obstacle_distance(dist, d, || world.radii[i], NO_DISC, i);
            return false;
        }
        out.report_obstacle_distance(-dist, d, || world.radii[i], NO_DISC, i);
        let n = self.index.outward(e, &s);
        let margin = world.reaction_margin(i, s.point);
        out.push(TaskEval {
            jacobian: Matrix2::new(n.x, n.y, 0.0, 0.0),
            rate: Vector2::new(self.params.gain * (d + margin + dist), 0.0),
            activation: 1.0,
            kind: TaskKind::SetBased,
            speed_limit: f64::INFINITY,
            weight: 1.0,
        });
        true
    }

    /// List rebuilds so far.
    pub(crate) fn rebuilds(&self) -> u64 {
        self.lists.builds
    }

    /// Vehicle `i`'s candidates: the edges a step looks at for it.
    #[cfg(test)]
    pub(crate) fn candidates(&self, i: usize) -> &[u32] {
        self.lists.get(i)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "a test panics on failure by design")]
mod tests {
    use crate::{Simulation, bench};

    /// Along the 10,000-edge coastline of the `coast` workload, a vehicle's candidate list
    /// holds the few edges near it: every edge within reach (so nothing is missed) and at most
    /// the bound the lists were sized for, a few dozen, not the coastline.
    #[test]
    fn a_vehicle_looks_only_at_the_edges_near_it() {
        let sc = bench::workload("coast", None).unwrap();
        let mut sim = Simulation::new(&sc).unwrap();
        let edges: usize = sc.shapes.iter().map(|s| s.shape.edge_count()).sum();
        assert!(edges > 10_000);
        for _ in 0..6 {
            sim.step_n(150).unwrap();
            let source = sim.sources().find_map(|s| s.as_obstacles()).unwrap();
            let shapes = source.shape_barriers();
            let index = &shapes.index;
            let (mut total, mut most, mut near_coast) = (0, 0, 0);
            for (i, v) in sim.vehicles().iter().enumerate() {
                let p = v.position();
                let list = shapes.candidates(i);
                for e in 0..index.edge_count() {
                    let d = index.nearest_on(e, p).distance_squared.sqrt();
                    if d <= shapes.reach {
                        assert!(list.contains(&(e as u32)), "vehicle {i} misses edge {e}");
                        near_coast += usize::from(index.edges[e].shape == 0);
                    }
                }
                total += list.len();
                most = most.max(list.len());
                assert!(
                    list.len() <= shapes.lists.bound,
                    "{} > {}",
                    list.len(),
                    shapes.lists.bound
                );
            }
            println!(
                "t = {:.1} s: {total} candidates for {} vehicles (at most {most}; lists sized for {}), {edges} edges",
                sim.time(),
                sim.vehicles().len(),
                shapes.lists.bound
            );
            assert!(near_coast > 0, "no vehicle within reach of the coast");
            assert!(most <= 60, "a vehicle has {most} candidates");
            assert!(
                total <= 20 * sim.vehicles().len(),
                "{total} candidates in all"
            );
        }
    }
}
