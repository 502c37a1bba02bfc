//! Polygon and polyline obstacles (issue 14): kinematic and marine vehicles among random
//! polygons (convex and not) and polylines in the path to their target, a concave corner, a
//! narrow bay and a pier across the path. After every step the distance of every vehicle to
//! every shape (signed for a polygon, by the task layer's brute-force geometry) is at least the
//! shape's margin plus the vehicle's radius, less 5 mm; the target is reached or a stall is
//! reported. The index and the candidate lists change no bit: the `coast` workload equals a
//! source that looks at every edge, whatever the Verlet skin. In the bay, one barrier per edge
//! (the built-in) is compared with one barrier per shape on its nearest feature.

#![allow(clippy::unwrap_used, reason = "a test panics on failure by design")]

use nalgebra::{Vector2, Vector3};
use towfleet_dynamics::{
    GuidanceParams, KinematicParams, MarineParams, Preset, VehicleModel, VehicleState,
};
use towfleet_sim::sources::{BAND_SPEED_FACTOR, MissionSource, SeparationSource};
use towfleet_sim::{
    Role, Scenario, Shape, ShapeObstacle, SimError, Simulation, SourceBox, StackSpec, TaskOut,
    TaskSource, VehicleSpec, WorldView, bench,
};
use towfleet_task::geometry::segment_nearest;
use towfleet_task::{BarrierParams, ObstacleTask, Task, TaskContext};

/// How far a vehicle may come inside a shape's margin (m): the issue's tolerance of 5 mm.
const SAFETY_TOLERANCE_M: f64 = 5e-3;

/// A small seeded generator (xorshift64*), so the geometries are the same on every run.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

fn kinematic() -> VehicleModel {
    VehicleModel::Kinematic(KinematicParams { speed_max: 1.0 })
}

fn marine(p: Preset) -> VehicleModel {
    VehicleModel::Marine {
        params: MarineParams::preset(p),
        guidance: GuidanceParams::default(),
    }
}

/// Signed distance from `p` to the shape's boundary (m; negative inside a polygon).
fn distance(s: &ShapeObstacle, p: Vector2<f64>) -> f64 {
    match &s.shape {
        Shape::Polygon(g) => g.nearest(p).distance,
        Shape::Polyline(g) => g.nearest(p).distance,
    }
}

/// One vehicle of `model` and radius `radius` from `start` (heading `psi`) to `target`.
fn scene(
    model: VehicleModel,
    radius: f64,
    start: Vector2<f64>,
    psi: f64,
    target: Vector2<f64>,
    shapes: Vec<ShapeObstacle>,
) -> Scenario {
    let mut v = VehicleSpec::new(
        "v",
        Role::Leader,
        model,
        VehicleState {
            eta: Vector3::new(start.x, start.y, psi),
            nu: Vector3::zeros(),
        },
    );
    v.radius = radius;
    let mut sc = Scenario::new("shapes", vec![v]);
    sc.shapes = shapes;
    sc.mission.target = Some(target);
    let length = (target - start).norm();
    sc.numerics.dt = 0.02;
    sc.numerics.duration = 3.0 * length + 60.0;
    sc.numerics.record_every = usize::MAX;
    sc
}

/// What a run did: the smallest (signed distance − margin − radius) over every step, vehicle
/// and shape (m), arrival, stall, and the desired velocities of every step.
struct Outcome {
    margin: f64,
    crossings: usize,
    reached: bool,
    stalled: bool,
    desired: Vec<Vector2<f64>>,
    positions: Vec<Vector2<f64>>,
    constrained_steps: u64,
}

fn run(sc: &Scenario) -> Outcome {
    let mut sim = Simulation::new(sc).expect("valid scenario");
    let mut margin = f64::INFINITY;
    let (mut desired, mut positions) = (Vec::new(), Vec::new());
    while !sim.finished() {
        sim.step().expect("step");
        for (v, spec) in sim.vehicles().iter().zip(&sc.vehicles) {
            let p = v.position();
            for s in &sc.shapes {
                margin = margin.min(distance(s, p) - s.margin - spec.radius);
            }
        }
        desired.push(sim.desired_velocities()[0]);
        positions.push(sim.vehicles()[0].position());
    }
    let out = sim.finish(0.0);
    Outcome {
        margin,
        crossings: out.summary.shape_crossings.len(),
        reached: out.summary.reached_target,
        stalled: !out.summary.stalled.is_empty(),
        desired,
        positions,
        constrained_steps: out.summary.composition.constrained_steps,
    }
}

fn check(what: &str, o: &Outcome) {
    assert!(
        o.margin >= -SAFETY_TOLERANCE_M,
        "{what}: {:.4} m inside a margin",
        -o.margin
    );
    assert!(
        o.reached || o.stalled,
        "{what}: neither arrived nor stalled"
    );
    assert_eq!(
        o.crossings, 0,
        "{what}: a vehicle crossed a shape's boundary"
    );
}

/// A regular polygon of `n` vertices (convex) about `c`, radius `r`, turned by `turn`.
fn regular(c: Vector2<f64>, n: usize, r: f64, turn: f64) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|k| {
            let a = turn + std::f64::consts::TAU * k as f64 / n as f64;
            c + r * Vector2::new(a.cos(), a.sin())
        })
        .collect()
}

/// A star (simple, not convex) of `n` points about `c`: radii alternating between `r` and
/// `inner`·`r`, jittered.
fn star(rng: &mut Rng, c: Vector2<f64>, n: usize, r: f64) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let rad = if k % 2 == 0 {
                r * rng.uniform(0.8, 1.0)
            } else {
                r * rng.uniform(0.3, 0.6)
            };
            c + rad * Vector2::new(a.cos(), a.sin())
        })
        .collect()
}

/// Random shapes along the straight path from (0, 0) to (L, 0): convex polygons, stars and
/// polylines (random walks, which may cross themselves), with random margins.
fn random_shapes(rng: &mut Rng, length: f64) -> Vec<ShapeObstacle> {
    let count = rng.uniform(2.0, 5.0) as usize;
    (0..count)
        .map(|_| {
            let c = Vector2::new(rng.uniform(6.0, length - 6.0), rng.uniform(-2.0, 2.0));
            let kind = rng.uniform(0.0, 3.0) as usize;
            let mut s = match kind {
                0 => {
                    let n = rng.uniform(3.0, 9.0) as usize;
                    let (r, turn) = (rng.uniform(0.6, 2.5), rng.uniform(0.0, 6.3));
                    ShapeObstacle::polygon(regular(c, n, r, turn)).unwrap()
                }
                1 => {
                    let n = 2 * rng.uniform(3.0, 7.0) as usize;
                    let r = rng.uniform(1.0, 3.0);
                    ShapeObstacle::polygon(star(rng, c, n, r)).unwrap()
                }
                _ => {
                    let mut p = c;
                    let mut points = vec![p];
                    for _ in 0..rng.uniform(1.0, 6.0) as usize {
                        let a = rng.uniform(0.0, 6.3);
                        p += rng.uniform(1.0, 3.0) * Vector2::new(a.cos(), a.sin());
                        points.push(p);
                    }
                    ShapeObstacle::polyline(points).unwrap()
                }
            };
            s.margin = rng.uniform(0.05, 0.4);
            s
        })
        .collect()
}

/// Random scenes for `model` that validate (a start or target within a margin, or a polygon
/// that is not simple, is skipped): `wanted` of them, each run and checked.
fn random_scenes(label: &str, model: VehicleModel, seed: u64, wanted: usize) -> (usize, usize) {
    let mut rng = Rng(seed);
    let (mut done, mut reached) = (0, 0);
    let mut tries = 0;
    while done < wanted {
        tries += 1;
        assert!(tries < 20 * wanted, "{label}: too few valid scenes");
        let length = rng.uniform(25.0, 40.0);
        let radius = rng.uniform(0.0, 0.3);
        let shapes = random_shapes(&mut rng, length);
        let sc = scene(
            model,
            radius,
            Vector2::zeros(),
            0.0,
            Vector2::new(length, rng.uniform(-1.0, 1.0)),
            shapes,
        );
        if sc.validate().is_err() {
            continue;
        }
        let o = run(&sc);
        check(&format!("{label} scene {done} (try {tries})"), &o);
        done += 1;
        reached += usize::from(o.reached);
    }
    (done, reached)
}

#[test]
fn kinematic_vehicles_keep_the_margin_of_random_shapes() {
    let (done, reached) = random_scenes("kinematic", kinematic(), 0x5eed_0014, 16);
    println!("kinematic: {reached} of {done} random scenes reached, the others stalled");
    // Most scenes can be crossed: a vehicle that never arrives anywhere would be a bug.
    assert!(reached * 2 >= done, "only {reached} of {done} arrived");
}

#[test]
fn marine_vehicles_keep_the_margin_of_random_shapes() {
    for (k, preset) in [Preset::PaperDefault, Preset::Towfish]
        .into_iter()
        .enumerate()
    {
        let (done, reached) = random_scenes(
            &format!("{preset:?}"),
            marine(preset),
            0x0a11_0014 + k as u64,
            5,
        );
        println!("{preset:?}: {reached} of {done} random scenes reached, the others stalled");
        assert!(reached > 0, "{preset:?}: none of {done} arrived");
    }
}

/// An L-shaped polygon: the walls y = 2 and x = 2 meet at a concave corner (2, 2), seen from
/// the free quadrant x > 2, y > 2.
fn l_shape(margin: f64) -> ShapeObstacle {
    let mut s = ShapeObstacle::polygon(vec![
        Vector2::new(0.0, 0.0),
        Vector2::new(10.0, 0.0),
        Vector2::new(10.0, 2.0),
        Vector2::new(2.0, 2.0),
        Vector2::new(2.0, 10.0),
        Vector2::new(0.0, 10.0),
    ])
    .unwrap();
    s.margin = margin;
    s
}

/// Chatter: the summed change of the desired velocity from step to step over the last
/// `steps` steps (m/s).
fn chatter(o: &Outcome, steps: usize) -> f64 {
    let from = o.desired.len().saturating_sub(steps);
    o.desired[from..]
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .sum()
}

/// The largest distance of the vehicle over the last `steps` steps from where it ended (m).
fn spread(o: &Outcome, steps: usize) -> f64 {
    let end = last(o);
    let from = o.positions.len().saturating_sub(steps);
    o.positions[from..]
        .iter()
        .map(|p| (p - end).norm())
        .fold(0.0, f64::max)
}

/// The vehicle's position at the end (m).
fn last(o: &Outcome) -> Vector2<f64> {
    *o.positions.last().unwrap()
}

/// A concave corner: docking in it (reached), and pressed into it by a target behind its
/// walls, a local minimum where both walls bind at once: the vehicle rests at its margin from
/// both, still (no chatter) and reported stalled. One barrier on the shape's nearest feature
/// flips from wall to wall across the corner's bisector instead.
#[test]
fn a_concave_corner_holds_both_walls() {
    let (margin, radius) = (0.2, 0.2);
    let d = margin + radius;
    for (label, model) in [
        ("kinematic", kinematic()),
        ("paper_default", marine(Preset::PaperDefault)),
    ] {
        for (k, start) in [
            Vector2::new(8.0, 8.0),
            Vector2::new(9.0, 3.5),
            Vector2::new(3.5, 9.0),
        ]
        .into_iter()
        .enumerate()
        {
            // A marine vehicle keeps its reaction margin on top: room to settle.
            let spare = if label == "kinematic" { 0.05 } else { 0.3 };
            let target = Vector2::new(2.0 + d + spare, 2.0 + d + spare);
            let to: Vector2<f64> = target - start;
            let o = run(&scene(
                model,
                radius,
                start,
                to.y.atan2(to.x),
                target,
                vec![l_shape(margin)],
            ));
            let what = format!("{label} docking from {k}");
            check(&what, &o);
            assert!(o.reached, "{what}: did not dock");
        }
        // Pressed into the corner towards (−3, 1.9), beyond the wall x = 2 and along y = 2.
        let mut sc = scene(
            model,
            radius,
            Vector2::new(8.0, 8.0),
            std::f64::consts::PI,
            Vector2::new(-3.0, 1.9),
            vec![l_shape(margin)],
        );
        sc.numerics.duration = 80.0;
        let per_edge = run(&sc);
        let what = format!("{label} pressed into the corner");
        check(&what, &per_edge);
        assert!(
            per_edge.stalled && !per_edge.reached,
            "{what}: not reported stalled"
        );
        let rest = Vector2::new(2.0 + d, 2.0 + d);
        // A marine vehicle also keeps its reaction margin from each wall.
        let near = if label == "kinematic" { 0.05 } else { 0.6 };
        assert!(
            (last(&per_edge) - rest).amax() < near,
            "{what}: rests at {:?}, not in the corner {rest:?}",
            last(&per_edge)
        );
        assert!(per_edge.constrained_steps > 0, "{what}: no barrier bound");
        let per_shape = run(&with_stack(sc, SourceBox::new(NearestFeature::default())));
        let (a, b) = (chatter(&per_edge, 1000), chatter(&per_shape, 1000));
        println!(
            "{what}: chatter over the last 20 s per edge {a:.4} m/s, per shape {b:.4} m/s; \
             margin {:.4} / {:.4} m; per edge moves within {:.3} m",
            per_edge.margin,
            per_shape.margin,
            spread(&per_edge, 1000)
        );
        // A kinematic vehicle rests still; a marine one keeps turning about its rest point
        // (it cannot hover in place), and its command with it.
        if label == "kinematic" {
            assert!(a < 0.01, "{what}: per edge chatters {a:.4} m/s at rest");
        }
        // The nearest feature alone either chatters more or lets the other wall in.
        assert!(
            b > a || per_shape.margin < -SAFETY_TOLERANCE_M,
            "{what}: per edge {a:.4} m/s, per shape {b:.4} m/s (margin {:.4} m)",
            per_shape.margin
        );
    }
}

/// A C-shaped polygon whose bay, open towards −x, is `half` m either side of y = 0 and runs
/// from x = 0 to x = 8.
fn bay(half: f64, margin: f64) -> ShapeObstacle {
    let mut s = ShapeObstacle::polygon(vec![
        Vector2::new(0.0, -3.0),
        Vector2::new(10.0, -3.0),
        Vector2::new(10.0, 3.0),
        Vector2::new(0.0, 3.0),
        Vector2::new(0.0, half),
        Vector2::new(8.0, half),
        Vector2::new(8.0, -half),
        Vector2::new(0.0, -half),
    ])
    .unwrap();
    s.margin = margin;
    s
}

/// One barrier per shape, on its nearest feature (the alternative the built-in source does not
/// take): for each shape within the band, σ = |η − q| ≥ margin + r to its nearest point q,
/// with the built-in's gain and band.
#[derive(Clone, Debug, Default)]
struct NearestFeature {
    params: BarrierParams,
}

impl TaskSource for NearestFeature {
    fn name(&self) -> &str {
        "nearest-feature"
    }

    fn init(&mut self, world: &WorldView<'_>) -> Result<(), SimError> {
        let a = &world.scenario.avoidance.barrier;
        let v_max = world.max_speeds.iter().copied().fold(0.0, f64::max);
        self.params = BarrierParams {
            safety_distance: 0.0,
            activation_band: a
                .activation_band
                .max(0.0)
                .max(BAND_SPEED_FACTOR * v_max / a.gain),
            gain: a.gain,
        };
        Ok(())
    }

    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        for s in world.shapes() {
            let n = match &s.shape {
                Shape::Polygon(g) => g.nearest(ctx.position),
                Shape::Polyline(g) => g.nearest(ctx.position),
            };
            let d = s.margin + world.radii[i] + world.reaction_margin(i, n.point);
            if n.distance >= d + self.params.activation_band {
                continue;
            }
            out.push(
                ObstacleTask {
                    centre: n.point,
                    params: BarrierParams {
                        safety_distance: d,
                        ..self.params
                    },
                }
                .evaluate(ctx),
            );
        }
    }
}

fn with_stack(mut sc: Scenario, obstacles: SourceBox) -> Scenario {
    sc.stack = StackSpec::new()
        .level(
            "safety",
            vec![obstacles, SourceBox::new(SeparationSource::default())],
        )
        .level("mission", vec![SourceBox::new(MissionSource::default())]);
    sc
}

/// Into a bay barely wider than twice the margin plus the radius, off its centre line: to a
/// target near its head (reached), and towards one beyond its head, which presses the vehicle
/// into the bay's head corner (a local minimum, reported stalled) where the head and a side
/// wall bind together. Per edge the vehicle rests there; on the nearest feature it flips
/// between the walls.
#[test]
fn a_narrow_bay_is_entered_without_chatter() {
    for (label, model, speed) in [
        ("kinematic", kinematic(), 1.0),
        ("paper_default", marine(Preset::PaperDefault), 0.5),
    ] {
        let (margin, radius) = (0.2, 0.2);
        let half = margin + radius + 0.25;
        let start = Vector2::new(-6.0, 0.3);
        let target = Vector2::new(8.0 - margin - radius - 0.3, 0.0);
        let mut sc = scene(model, radius, start, 0.0, target, vec![bay(half, margin)]);
        sc.mission.speed = speed;
        let inside = run(&sc);
        check(&format!("{label} into the bay"), &inside);
        assert!(inside.reached, "{label}: did not reach the bay's head");
        sc.mission.target = Some(Vector2::new(20.0, 1.0));
        sc.numerics.duration = 90.0;
        let per_edge = run(&sc);
        let what = format!("{label} pressed beyond the bay's head");
        check(&what, &per_edge);
        assert!(per_edge.stalled, "{what}: not reported stalled");
        assert!(
            last(&per_edge).x > 6.0,
            "{what}: stopped at {:?}",
            last(&per_edge)
        );
        let per_shape = run(&with_stack(sc, SourceBox::new(NearestFeature::default())));
        let (a, b) = (chatter(&per_edge, 1000), chatter(&per_shape, 1000));
        println!(
            "{what}: chatter over the last 20 s per edge {a:.4} m/s, per shape {b:.4} m/s; \
             margin {:.4} / {:.4} m; per edge moves within {:.3} m",
            per_edge.margin,
            per_shape.margin,
            spread(&per_edge, 1000)
        );
        // A kinematic vehicle rests still; a marine one keeps turning about its rest point
        // (it cannot hover in place), and its command with it.
        if label == "kinematic" {
            assert!(a < 0.01, "{what}: per edge chatters {a:.4} m/s at rest");
        }
        // The nearest feature alone either chatters more or lets the other wall in.
        assert!(
            b > a || per_shape.margin < -SAFETY_TOLERANCE_M,
            "{what}: per edge {a:.4} m/s, per shape {b:.4} m/s (margin {:.4} m)",
            per_shape.margin
        );
    }
}

/// A pier (polyline) from the shore across the path, its tip 1 m beyond it; a second pier
/// from the other side, staggered: the vehicle keeps their margins and either passes the
/// tips or is reported stalled against them.
#[test]
fn a_pier_across_the_path_keeps_its_margin() {
    let pier = |points: Vec<Vector2<f64>>| {
        let mut s = ShapeObstacle::polyline(points).unwrap();
        s.margin = 0.3;
        s
    };
    for (label, model) in [
        ("kinematic", kinematic()),
        ("paper_default", marine(Preset::PaperDefault)),
        ("towfish", marine(Preset::Towfish)),
    ] {
        for (k, shapes) in [
            vec![pier(vec![
                Vector2::new(10.0, 8.0),
                Vector2::new(10.0, -1.0),
            ])],
            vec![pier(vec![
                Vector2::new(10.0, -8.0),
                Vector2::new(10.0, -2.0),
                Vector2::new(10.5, 0.6),
            ])],
            vec![
                pier(vec![Vector2::new(8.0, 8.0), Vector2::new(8.0, -0.5)]),
                pier(vec![Vector2::new(14.0, -8.0), Vector2::new(14.0, 0.5)]),
            ],
        ]
        .into_iter()
        .enumerate()
        {
            let o = run(&scene(
                model,
                0.2,
                Vector2::zeros(),
                0.0,
                Vector2::new(22.0, 0.0),
                shapes,
            ));
            let what = format!("{label} pier {k}");
            check(&what, &o);
            println!(
                "{what}: margin {:.3} m, reached {}, stalled {}",
                o.margin, o.reached, o.stalled
            );
        }
    }
}

/// The `coast` workload's state bits after `steps` steps with skin `skin` (`None`: default),
/// and the list builds.
fn coast_bits(sc: &Scenario, skin: Option<f64>) -> (Vec<u64>, u64) {
    let mut sim = Simulation::new(sc).unwrap();
    if let Some(s) = skin {
        sim.set_skin(s);
    }
    sim.step_n(u64::MAX).unwrap();
    let bits = towfleet_sim::bench::state_bits(sim.vehicles()).collect();
    (bits, sim.list_builds())
}

/// Every Verlet skin (0: rebuilt at every step, a thin one, the default, a wide one) gives the
/// same bits along the coast, and the default rebuilds seldom.
#[test]
fn coast_is_independent_of_the_skin() {
    let mut sc = bench::workload("coast", None).unwrap();
    sc.numerics.duration = 300.0 * sc.numerics.dt;
    let (default, builds) = coast_bits(&sc, None);
    let skin = Simulation::new(&sc).unwrap().skin();
    for s in [0.0, 1e-4, 5.0 * skin] {
        let (bits, _) = coast_bits(&sc, Some(s));
        assert!(
            bits == default,
            "skin {s} m changes the result (default {skin} m)"
        );
    }
    // Shape lists and neighbour lists: at most one build each per 4 steps by default.
    assert!(4 * builds <= 2 * 300, "{builds} builds in 300 steps");
}

/// A speed cap near f64::MAX makes the reach and the skin unbounded: every edge is every
/// vehicle's candidate (the lists' room capped, `MAX_SHAPE_LIST_ROOM`), and the run equals the
/// one that rebuilds exact lists at every step.
#[test]
fn an_unbounded_reach_sees_every_edge() {
    let mut sc = bench::workload("coast", None).unwrap();
    sc.vehicles.truncate(6);
    sc.numerics.duration = 4.0 * sc.numerics.dt;
    for v in &mut sc.vehicles {
        v.model = VehicleModel::Kinematic(KinematicParams { speed_max: 1e308 });
    }
    let sim = Simulation::new(&sc).unwrap();
    assert!(sim.skin().is_infinite(), "skin {}", sim.skin());
    let (default, _) = coast_bits(&sc, None);
    let (exact, builds) = coast_bits(&sc, Some(0.0));
    assert!(default == exact);
    assert!(builds >= 4, "{builds} builds");
}

/// Every edge of every shape, no index: what the built-in shape barriers must equal.
#[derive(Clone, Debug, Default)]
struct EveryEdge {
    params: BarrierParams,
    reach: f64,
}

impl TaskSource for EveryEdge {
    fn name(&self) -> &str {
        "every-edge"
    }

    fn init(&mut self, world: &WorldView<'_>) -> Result<(), SimError> {
        let a = &world.scenario.avoidance.barrier;
        let v_max = world.max_speeds.iter().copied().fold(0.0, f64::max);
        self.params = BarrierParams {
            safety_distance: 0.0,
            activation_band: a
                .activation_band
                .max(0.0)
                .max(BAND_SPEED_FACTOR * v_max / a.gain),
            gain: a.gain,
        };
        let max_margin = world.shapes().iter().map(|s| s.margin).fold(0.0, f64::max);
        let max_radius = world.radii.iter().copied().fold(0.0, f64::max);
        self.reach =
            max_margin + max_radius + world.max_reaction_margin() + self.params.activation_band;
        Ok(())
    }

    fn push(&self, world: &WorldView<'_>, i: usize, ctx: &TaskContext, out: &mut TaskOut<'_>) {
        let p = ctx.position;
        for s in world.shapes() {
            let pts = s.shape.points();
            let n = pts.len();
            let closed = matches!(s.shape, Shape::Polygon(_));
            let edges = s.shape.edge_count();
            let d = s.margin + world.radii[i];
            for k in 0..edges {
                let (a, b) = (pts[k], pts[(k + 1) % n]);
                let sn = segment_nearest(p, a, b);
                if sn.distance_squared > self.reach * self.reach {
                    continue;
                }
                let dist = sn.distance_squared.sqrt();
                let has_next = closed || k + 1 < edges;
                if sn.t >= 1.0 && has_next && (p - b).dot(&(pts[(k + 2) % n] - b)) <= 0.0 {
                    continue;
                }
                let margin = world.reaction_margin(i, sn.point);
                if dist >= d + margin + self.params.activation_band {
                    continue;
                }
                out.push(
                    ObstacleTask {
                        centre: sn.point,
                        params: BarrierParams {
                            safety_distance: d + margin,
                            ..self.params
                        },
                    }
                    .evaluate(ctx),
                );
            }
        }
    }
}

/// The grid index and the candidate lists are exact: along the coast (10,000 edges, islands)
/// the built-in source gives the trajectory, bit for bit, of one that looks at every edge of
/// every shape for every vehicle at every step.
#[test]
fn coast_equals_every_edge_by_brute_force() {
    let mut sc = bench::workload("coast", None).unwrap();
    sc.numerics.duration = 200.0 * sc.numerics.dt;
    let (built_in, _) = coast_bits(&sc, None);
    let brute = with_stack(sc, SourceBox::new(EveryEdge::default()));
    let (every, _) = coast_bits(&brute, None);
    assert!(
        built_in == every,
        "the index or the lists changed the result"
    );
    // And the shapes did bind: without them the run differs.
    let mut free = brute.clone();
    free.shapes.clear();
    assert!(
        coast_bits(&free, None).0 != every,
        "no shape barrier ever bound"
    );
}

/// The thread count changes no bit along the coast: the shape lists are rebuilt chunk by chunk
/// in parallel and every vehicle's plan reads only the state at the start of the step. The
/// coast's 100 vehicles are joined by 500 out at sea (every 20 m along it, 60 m out), so that
/// the scene steps on several threads.
#[test]
fn coast_is_independent_of_the_thread_count() {
    let mut sc = bench::workload("coast", None).unwrap();
    sc.numerics.duration = 150.0 * sc.numerics.dt;
    let model = sc.vehicles[0].model;
    for k in 0..500 {
        let x = 20.0 * k as f64;
        let mut v = VehicleSpec::new(
            &format!("sea{k}"),
            Role::Follower,
            model,
            VehicleState {
                eta: Vector3::new(x, 60.0, 0.0),
                nu: Vector3::zeros(),
            },
        );
        v.target = Some(Vector2::new(x + 100.0, 60.0));
        sc.vehicles.push(v);
    }
    let run = |threads: usize| {
        let mut sim = Simulation::with_exact_threads(&sc, threads).unwrap();
        sim.step_n(u64::MAX).unwrap();
        assert_eq!(sim.threads(), threads);
        let bits: Vec<u64> = sim
            .vehicles()
            .iter()
            .flat_map(|v| {
                v.state
                    .eta
                    .iter()
                    .chain(v.state.nu.iter())
                    .map(|x| x.to_bits())
            })
            .collect();
        let mut summary = sim.finish(0.0).summary;
        summary.wall_time_s = 0.0;
        (bits, format!("{summary:?}"))
    };
    let one = run(1);
    for threads in [2, 3] {
        assert!(run(threads) == one, "{threads} threads differ from one");
    }
}

/// A small AUV started sliding sideways at 1.5 m/s towards a quay 0.85 m away cannot stop (its
/// sway is not actuated): its centre reaches the quay's line, and the summary says so
/// (`shape_crossings`, the CLI's COLLISION line) instead of only a margin of −0.3 m, which
/// reads as if it had stopped at the line. The same start at rest keeps the margin and reports
/// nothing; so does the quay as a polygon's edge, with the polygon named.
#[test]
fn a_vehicle_that_reaches_a_quay_is_reported_crossing_it() {
    let text = |velocity: &str, shape: &str| {
        format!(
            r#"
name = "slide"
[simulation]
dt = 0.05
duration = 10.0
[mission]
speed = 1.0
[[vehicles]]
name = "s0"
model = "marine"
preset = "small_auv"
initial = [0.0, 0.0, 1.5707963267948966]
target = [0.0, 10.0]
velocity = {velocity}
{shape}
"#
        )
    };
    let quay =
        "[[polylines]]\nname = \"quay\"\nmargin = 0.3\npoints = [[0.85, -30.0], [0.85, 30.0]]";
    let pier = "[[polygons]]\nmargin = 0.3\npoints = [[0.85, -30.0], [3.0, -30.0], [3.0, 30.0], [0.85, 30.0]]";
    let summary = |velocity: &str, shape: &str| {
        let sc = towfleet_sim::config::load_str(&text(velocity, shape), "slide").expect("valid");
        towfleet_sim::run(&sc, &mut |_, _, _| {})
            .expect("runs")
            .summary
    };
    for (shape, name, kind) in [(quay, "quay", "polyline"), (pier, "polygons[0]", "polygon")] {
        let s = summary("[0.0, -1.5, 0.0]", shape);
        assert_eq!(
            s.shape_crossings.len(),
            1,
            "{kind}: {:?}",
            s.shape_crossings
        );
        let c = &s.shape_crossings[0];
        assert_eq!(
            (c.vehicle.as_str(), c.shape.as_str(), c.kind),
            ("s0", name, kind)
        );
        // Within the first second, at the line (the step's end within a step's travel of it).
        assert!(c.time_s > 0.0 && c.time_s < 1.0, "{c:?}");
        assert!((c.position_m[0] - 0.85).abs() < 0.1, "{c:?}");
        assert!(s.min_safety_margin_m.expect("shapes") < -0.25, "{s:?}");
        // The body gap is the distance to the boundary less the body's radius: the margin
        // plus the quay's 0.3 m.
        let gap = s.min_obstacle_gap_m.expect("shapes");
        assert!(
            (gap - s.min_safety_margin_m.expect("shapes") - 0.3).abs() <= 1e-9,
            "{kind}: gap {gap} m, {s:?}"
        );
        let calm = summary("[0.0, 0.0, 0.0]", shape);
        assert!(
            calm.shape_crossings.is_empty(),
            "{kind}: {:?}",
            calm.shape_crossings
        );
        assert!(calm.min_safety_margin_m.expect("shapes") > 0.0);
        let json = serde_json::to_value(&s).expect("serialises");
        assert_eq!(json["shape_crossings"][0]["kind"], kind);
    }
}
