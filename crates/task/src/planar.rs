//! The small problem of one set-based level: the planar velocity closest to what the lower
//! levels want, subject to every active constraint of the level at once.
//!
//! A constraint is a half-plane nᵢ·v ≥ bᵢ (a barrier's Jᵢv ≥ ρᵢ divided by |Jᵢ|, so nᵢ is a
//! unit vector and bᵢ a speed in m/s). Given a preferred velocity p and a speed bound R:
//!
//! ```text
//! v* = argmin |v − p|²   subject to   nᵢ·v ≥ bᵢ (every i),   |v| ≤ R
//! ```
//!
//! This is a 2-variable strictly convex QP; [`project`] solves it exactly by the incremental
//! method of Seidel's linear program as used by ORCA (van den Berg et al. 2011, RVO2's
//! `linearProgram1/2`): the optimum of the first i − 1 constraints is kept while it satisfies
//! constraint i, and otherwise moves onto constraint i's line, a 1-D problem whose bounds come
//! from the earlier lines and the disc. The constraints are taken in the order given
//! (deterministic); the cost is O(m) per constraint that moves the optimum, O(m²) at worst for m
//! constraints, which for the few barriers near one vehicle is a few hundred flops.
//!
//! When the constraints cannot all hold (a vehicle squeezed between two barriers pushing it
//! opposite ways), the result violates them as little as possible in the minimax sense: the
//! smallest uniform relaxation t* ≥ 0 for which nᵢ·v ≥ bᵢ − t* is feasible is found first (the
//! 3-variable linear program of RVO2's `linearProgram3`, reduced to 2-D programs on bisector
//! constraints), then v* is the point of that relaxed set closest to p. Constraints marked
//! *hard* (those of higher-priority levels) are never relaxed here. Nothing divides by zero:
//! parallel lines are detected by [`PARALLEL_EPSILON`], and every output is finite for finite
//! input.

use nalgebra::Vector2;

/// Two constraint lines whose directions have |sin θ| at most this are treated as parallel
/// (default 1e-12, dimensionless).
pub const PARALLEL_EPSILON: f64 = 1e-12;

/// Relative slack by which a constraint counts as satisfied in the checks of the 1-D problem
/// (default 1e-12, relative to 1 + |b|): absorbs the rounding of a point placed on a line.
pub const FEASIBILITY_EPSILON: f64 = 1e-12;

/// Extra relaxation added to the minimax t* of an infeasible set before the closest point is
/// sought (default 1e-9, m/s), so that a relaxed set that is a single point in exact arithmetic
/// is not lost to rounding.
pub const RELAXATION_MARGIN: f64 = 1e-9;

/// When the speed bound is infinite, the least-violation search runs inside a disc of this many
/// times (1 + |p| + maxᵢ|bᵢ|) instead (default 10⁶, dimensionless): a linear program needs a
/// bounded region, and a velocity a million times the scene's speeds is never the answer a
/// vehicle can use.
pub const UNBOUNDED_RADIUS_FACTOR: f64 = 1e6;

/// A half-plane n·v ≥ b on the planar velocity (n a unit vector, b in m/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfPlane {
    /// Unit normal n, pointing into the feasible side.
    pub normal: Vector2<f64>,
    /// Bound b (m/s): the feasible side is n·v ≥ b.
    pub bound: f64,
}

impl HalfPlane {
    /// The half-plane row·v ≥ rate, normalised by |row|; `None` for a zero or non-finite row.
    pub fn from_row(row: Vector2<f64>, rate: f64) -> Option<HalfPlane> {
        let n = row.norm();
        if n > 0.0 && n.is_finite() && rate.is_finite() {
            Some(HalfPlane {
                normal: row / n,
                bound: rate / n,
            })
        } else {
            None
        }
    }

    /// How far v is outside (m/s; ≤ 0 inside).
    #[inline]
    pub fn violation(&self, v: &Vector2<f64>) -> f64 {
        self.bound - self.normal.dot(v)
    }

    /// The same half-plane for the velocity relative to `centre` (m/s): n·(w + c) ≥ b is
    /// n·w ≥ b − n·c.
    #[inline]
    pub fn about(&self, centre: &Vector2<f64>) -> HalfPlane {
        HalfPlane {
            normal: self.normal,
            bound: self.bound - self.normal.dot(centre),
        }
    }

    /// The same half-plane relaxed by t (m/s).
    #[inline]
    pub fn relaxed(&self, t: f64) -> HalfPlane {
        HalfPlane {
            normal: self.normal,
            bound: self.bound - t,
        }
    }
}

/// What a constraint at the solution is bound by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// The constraint with this index (into the slice given to [`project`]).
    Plane(usize),
    /// The speed disc |v| ≤ R.
    Disc,
}

/// The solution of [`project`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// The velocity v* (m/s).
    pub velocity: Vector2<f64>,
    /// The constraints v* lies on by construction (at most two: the line it was projected onto
    /// and the one that bounded it there), in the order they were met; `None` entries unused.
    /// Constraints that happen to pass through v* as well are not listed.
    pub tight: [Option<Bound>; 2],
    /// The uniform relaxation t* (m/s) of the soft constraints that was needed; 0 when all
    /// constraints hold.
    pub relaxation: f64,
}

impl Projection {
    /// Whether every constraint held without relaxation.
    pub fn feasible(&self) -> bool {
        self.relaxation == 0.0
    }

    /// Whether constraint `i` is listed as tight.
    pub fn is_tight(&self, i: usize) -> bool {
        self.tight.contains(&Some(Bound::Plane(i)))
    }
}

/// Result of the 1-D problem on one line.
struct OnLine {
    v: Vector2<f64>,
    bound: Option<Bound>,
}

/// Where the optimisation of the 1-D and 2-D programs goes.
#[derive(Clone, Copy)]
enum Goal {
    /// The point closest to p.
    Closest(Vector2<f64>),
    /// The point farthest in direction d (unit).
    Direction(Vector2<f64>),
}

/// The 1-D program on line `line` (the boundary of `l`), subject to constraints `prev` (given
/// by a getter) and the disc of radius `radius`. `None` when infeasible.
fn on_line(
    line: HalfPlane,
    prev: &mut dyn Iterator<Item = (Bound, HalfPlane)>,
    radius: f64,
    goal: Goal,
) -> Option<OnLine> {
    let n = line.normal;
    let dir = Vector2::new(-n.y, n.x);
    let q = n * line.bound;
    // Disc: |q + s·dir|² ≤ R², with q ⊥ dir.
    let (mut lo, mut hi) = if radius.is_finite() {
        let disc = radius * radius - line.bound * line.bound;
        if disc < -FEASIBILITY_EPSILON * (1.0 + radius * radius) {
            return None;
        }
        let r = disc.max(0.0).sqrt();
        (-r, r)
    } else {
        (f64::NEG_INFINITY, f64::INFINITY)
    };
    let (mut lo_by, mut hi_by) = (Bound::Disc, Bound::Disc);
    for (id, c) in prev {
        // c.normal·(q + s·dir) ≥ c.bound  ⇔  s·(c.normal·dir) ≥ c.bound − c.normal·q.
        let denom = c.normal.dot(&dir);
        let numer = c.bound - c.normal.dot(&q);
        if denom.abs() <= PARALLEL_EPSILON {
            if numer > FEASIBILITY_EPSILON * (1.0 + c.bound.abs()) {
                return None;
            }
            continue;
        }
        let s = numer / denom;
        if denom > 0.0 {
            if s > lo {
                lo = s;
                lo_by = id;
            }
        } else if s < hi {
            hi = s;
            hi_by = id;
        }
        if lo > hi {
            // A zero-width interval (two lines through one point, a strip of width 0) comes
            // out with lo a few ulp above hi: keep it as the point it is.
            if lo - hi <= FEASIBILITY_EPSILON * (1.0 + lo.abs().max(hi.abs())) {
                let mid = 0.5 * (lo + hi);
                (lo, hi) = (mid, mid);
            } else {
                return None;
            }
        }
    }
    let (s, bound) = match goal {
        Goal::Closest(p) => {
            let s = dir.dot(&(p - q));
            if s < lo {
                (lo, Some(lo_by))
            } else if s > hi {
                (hi, Some(hi_by))
            } else {
                (s, None)
            }
        }
        Goal::Direction(d) => {
            if d.dot(&dir) > 0.0 {
                (hi, Some(hi_by))
            } else {
                (lo, Some(lo_by))
            }
        }
    };
    if !s.is_finite() {
        return None;
    }
    Some(OnLine {
        v: q + dir * s,
        bound,
    })
}

/// A solution and the constraints it lies on.
type Solved = (Vector2<f64>, [Option<Bound>; 2]);

/// The 2-D program over constraints `0..count` of `get` and the disc. Returns the solution and
/// its tight set, or `Err((index, partial))`: the first constraint that made it infeasible and
/// the optimum of the constraints before it.
fn program(
    count: usize,
    get: &dyn Fn(usize) -> HalfPlane,
    radius: f64,
    goal: Goal,
) -> Result<Solved, (usize, Vector2<f64>)> {
    let mut v = match goal {
        Goal::Closest(p) => {
            if radius.is_finite() && p.norm_squared() > radius * radius {
                p * (radius / p.norm())
            } else {
                p
            }
        }
        Goal::Direction(d) => d * radius,
    };
    let mut tight = [None, None];
    if let Goal::Closest(p) = goal
        && v != p
    {
        tight[0] = Some(Bound::Disc);
    }
    if let Goal::Direction(_) = goal {
        tight[0] = Some(Bound::Disc);
    }
    for i in 0..count {
        let c = get(i);
        if c.normal.dot(&v) < c.bound {
            let mut prev = (0..i).map(|j| (Bound::Plane(j), get(j)));
            match on_line(c, &mut prev, radius, goal) {
                Some(r) => {
                    v = r.v;
                    tight = [Some(Bound::Plane(i)), r.bound];
                }
                None => return Err((i, v)),
            }
        }
    }
    Ok((v, tight))
}

/// The closest velocity to `preferred` satisfying every half-plane and |v| ≤ `radius` (pass
/// `f64::INFINITY` for no bound). The first `hard` planes are never relaxed; if the rest cannot
/// all hold, they are relaxed uniformly by the smallest t* that makes the set feasible (see the
/// module docs). If the hard planes themselves are infeasible, everything is relaxed.
///
/// `scratch` holds the bisector constraints of the least-violation search; it is cleared and
/// grows to at most `planes.len()` entries (keep one per caller and nothing allocates once it
/// has grown). The result is finite for finite input.
///
/// # Example
/// ```
/// use nalgebra::Vector2;
/// use towfleet_task::planar::{HalfPlane, project};
/// // Two walls: x ≥ 0 and y ≥ 0; the closest point to (−1, −2) is the corner.
/// let planes = [
///     HalfPlane { normal: Vector2::new(1.0, 0.0), bound: 0.0 },
///     HalfPlane { normal: Vector2::new(0.0, 1.0), bound: 0.0 },
/// ];
/// let p = project(&planes, 0, Vector2::new(-1.0, -2.0), f64::INFINITY, &mut Vec::new());
/// assert_eq!(p.velocity, Vector2::zeros());
/// assert!(p.feasible() && p.is_tight(0) && p.is_tight(1));
/// ```
pub fn project(
    planes: &[HalfPlane],
    hard: usize,
    preferred: Vector2<f64>,
    radius: f64,
    scratch: &mut Vec<HalfPlane>,
) -> Projection {
    let preferred = if preferred.x.is_finite() && preferred.y.is_finite() {
        preferred
    } else {
        Vector2::zeros()
    };
    let radius = if radius.is_nan() {
        f64::INFINITY
    } else {
        radius.max(0.0)
    };
    let hard = hard.min(planes.len());
    match program(
        planes.len(),
        &|i| planes[i],
        radius,
        Goal::Closest(preferred),
    ) {
        Ok((velocity, tight)) => Projection {
            velocity,
            tight,
            relaxation: 0.0,
        },
        Err((fail, partial)) => relaxed(planes, hard, preferred, radius, fail, partial, scratch),
    }
}

/// The least-violation answer when the constraints are infeasible.
fn relaxed(
    planes: &[HalfPlane],
    hard: usize,
    preferred: Vector2<f64>,
    radius: f64,
    fail: usize,
    partial: Vector2<f64>,
    scratch: &mut Vec<HalfPlane>,
) -> Projection {
    // Hard constraints infeasible on their own: relax everything.
    let scale = 1.0 + preferred.norm() + planes.iter().map(|p| p.bound.abs()).fold(0.0, f64::max);
    let r = if radius.is_finite() {
        radius
    } else {
        UNBOUNDED_RADIUS_FACTOR * scale
    };
    // The search starts inside the disc: from the partial optimum, or (all constraints
    // relaxed) from the preferred velocity brought into the disc.
    let (hard, start, mut v) = if fail < hard {
        let n = preferred.norm();
        (
            0,
            0,
            if n > r {
                preferred * (r / n)
            } else {
                preferred
            },
        )
    } else {
        (hard, fail, partial)
    };
    // RVO2's linearProgram3: minimise the largest violation of the soft constraints, keeping
    // the hard ones, by 2-D programs on the hard lines plus the bisectors of each more violated
    // soft constraint with the earlier ones.
    let mut distance = 0.0f64;
    for i in start..planes.len() {
        let ci = planes[i];
        if ci.violation(&v) > distance {
            scratch.clear();
            scratch.extend_from_slice(&planes[..hard]);
            for cj in &planes[hard..i] {
                // violation_j ≤ violation_i  ⇔  (n_j − n_i)·v ≥ b_j − b_i; parallel lines of the
                // same direction give no bisector (their violations differ by a constant).
                if let Some(b) = HalfPlane::from_row(cj.normal - ci.normal, cj.bound - ci.bound)
                    && (cj.normal - ci.normal).norm() > PARALLEL_EPSILON
                {
                    scratch.push(b);
                }
            }
            let lines = &*scratch;
            if let Ok((w, _)) = program(lines.len(), &|k| lines[k], r, Goal::Direction(ci.normal)) {
                v = w;
            }
            // A failure here is rounding (the current v is feasible by construction): keep v.
            distance = ci.violation(&v).max(distance);
        }
    }
    let t = distance.max(0.0) + RELAXATION_MARGIN * scale;
    // The point of the relaxed set closest to the preferred velocity.
    let get = |i: usize| {
        if i >= hard {
            planes[i].relaxed(t)
        } else {
            planes[i]
        }
    };
    match program(planes.len(), &get, r, Goal::Closest(preferred)) {
        Ok((velocity, tight)) => Projection {
            velocity,
            tight,
            relaxation: t,
        },
        Err(_) => Projection {
            velocity: if v.x.is_finite() && v.y.is_finite() {
                v
            } else {
                Vector2::zeros()
            },
            tight: [None, None],
            relaxation: t,
        },
    }
}

/// Where the velocity may still move when a level is solved: the whole plane, a line (the
/// levels above fixed one direction), or a point (they fixed both).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Subspace {
    /// v anywhere.
    Plane,
    /// v = point + s·dir, s ∈ ℝ (`dir` a unit vector).
    Line {
        /// A point of the line (m/s).
        point: Vector2<f64>,
        /// Its unit direction.
        dir: Vector2<f64>,
    },
    /// v = this point (m/s).
    Point(Vector2<f64>),
}

impl Subspace {
    /// The same subspace for the velocity relative to `centre` (m/s).
    pub fn about(self, centre: &Vector2<f64>) -> Subspace {
        match self {
            Subspace::Plane => Subspace::Plane,
            Subspace::Line { point, dir } => Subspace::Line {
                point: point - centre,
                dir,
            },
            Subspace::Point(q) => Subspace::Point(q - centre),
        }
    }
}

/// [`project`] restricted to `subspace`: the closest velocity to `preferred` on it satisfying
/// every half-plane and the disc, the soft ones relaxed by the least uniform t* if they cannot
/// all hold (the hard ones too if even they cannot). On a line the problem is 1-D (an interval
/// and a convex piecewise-linear least violation); on a point there is nothing to choose and
/// the result reports the point's violation.
pub fn project_in(
    planes: &[HalfPlane],
    hard: usize,
    preferred: Vector2<f64>,
    radius: f64,
    subspace: Subspace,
    scratch: &mut Vec<HalfPlane>,
) -> Projection {
    match subspace {
        Subspace::Plane => project(planes, hard, preferred, radius, scratch),
        Subspace::Point(q) => {
            let hard = hard.min(planes.len());
            let worst = |ps: &[HalfPlane]| ps.iter().map(|p| p.violation(&q)).fold(0.0, f64::max);
            let hard_worst = worst(&planes[..hard]);
            let t = if hard_worst > 0.0 {
                worst(planes)
            } else {
                worst(&planes[hard..])
            };
            Projection {
                velocity: q,
                tight: [None, None],
                relaxation: if t > 0.0 { t } else { 0.0 },
            }
        }
        Subspace::Line { point, dir } => {
            on_line_problem(planes, hard, preferred, radius, point, dir)
        }
    }
}

/// The level problem on the line v = q + s·d.
fn on_line_problem(
    planes: &[HalfPlane],
    hard: usize,
    preferred: Vector2<f64>,
    radius: f64,
    q: Vector2<f64>,
    d: Vector2<f64>,
) -> Projection {
    let hard = hard.min(planes.len());
    // Disc: |q + s d|² ≤ R² ⇔ s² + 2(q·d)s + |q|² − R² ≤ 0.
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let (lo_by, hi_by) = (Bound::Disc, Bound::Disc);
    if radius.is_finite() {
        let qd = q.dot(&d);
        let disc = qd * qd - (q.norm_squared() - radius * radius);
        if disc < 0.0 {
            // The line misses the disc: its point closest to the origin, the constraints' worst.
            let v = q - d * qd;
            let t = planes.iter().map(|p| p.violation(&v)).fold(0.0, f64::max);
            return Projection {
                velocity: v,
                tight: [Some(Bound::Disc), None],
                relaxation: t.max(0.0),
            };
        }
        let r = disc.sqrt();
        (lo, hi) = (-qd - r, -qd + r);
    }
    // The scale of the line's point: a plane parallel to the line holds on all of it or on
    // none, and n·q − b of a plane the line lies on (a hard one of a level above) is rounded
    // at q's scale, not at b's (10⁻¹² of a point 10⁴ m/s away, after a tie-break scaled to an
    // ill-conditioned lower task's velocity).
    let q_scale = q.norm();
    // The interval of s allowed by planes `range`, relaxed by `t` for the soft ones.
    let interval = |t: f64, upto: usize| {
        let (mut lo, mut hi, mut lo_by, mut hi_by) = (lo, hi, lo_by, hi_by);
        for (i, p) in planes.iter().enumerate().take(upto) {
            let b = if i >= hard { p.bound - t } else { p.bound };
            // n·(q + s d) ≥ b  ⇔  s (n·d) ≥ b − n·q.
            let nd = p.normal.dot(&d);
            let rhs = b - p.normal.dot(&q);
            if nd.abs() <= PARALLEL_EPSILON {
                if rhs > FEASIBILITY_EPSILON * (1.0 + b.abs() + q_scale) {
                    return None;
                }
                continue;
            }
            let s = rhs / nd;
            if nd > 0.0 {
                if s > lo {
                    (lo, lo_by) = (s, Bound::Plane(i));
                }
            } else if s < hi {
                (hi, hi_by) = (s, Bound::Plane(i));
            }
        }
        if lo > hi {
            if lo - hi <= FEASIBILITY_EPSILON * (1.0 + lo.abs().max(hi.abs())) {
                let m = 0.5 * (lo + hi);
                return Some((m, m, lo_by, hi_by));
            }
            return None;
        }
        Some((lo, hi, lo_by, hi_by))
    };
    let closest = |(lo, hi, lo_by, hi_by): (f64, f64, Bound, Bound), t: f64| {
        let s = d.dot(&(preferred - q));
        let (s, by) = if s < lo {
            (lo, Some(lo_by))
        } else if s > hi {
            (hi, Some(hi_by))
        } else {
            (s, None)
        };
        let s = if s.is_finite() { s } else { 0.0 };
        Projection {
            velocity: q + d * s,
            tight: [by, None],
            relaxation: t,
        }
    };
    if let Some(iv) = interval(0.0, planes.len()) {
        return closest(iv, 0.0);
    }
    // Least violation: t(s) = max over the soft planes of (b − n·(q + s d)), convex piecewise
    // linear, minimised over the hard planes' interval (everything relaxed if that is empty).
    let (hard, (hlo, hhi)) = match interval(0.0, hard) {
        Some((a, b, _, _)) => (hard, (a, b)),
        None => (0, (lo, hi)),
    };
    let soft = &planes[hard..];
    let viol = |s: f64| {
        let v = q + d * s;
        soft.iter()
            .map(|p| p.violation(&v))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    // Candidates: the interval's ends and every crossing of two violation lines inside it.
    let mut best_s = if hlo.is_finite() {
        hlo
    } else if hhi.is_finite() {
        hhi
    } else {
        0.0
    };
    let mut best = viol(best_s);
    let mut consider = |s: f64| {
        if s.is_finite() && s >= hlo && s <= hhi {
            let t = viol(s);
            if t < best {
                best = t;
                best_s = s;
            }
        }
    };
    consider(hhi);
    for (a, pa) in soft.iter().enumerate() {
        for pb in &soft[a + 1..] {
            // b_a − n_a·(q + s d) = b_b − n_b·(q + s d).
            let slope = (pb.normal - pa.normal).dot(&d);
            if slope.abs() > PARALLEL_EPSILON {
                let s = ((pb.bound - pa.bound) - (pb.normal - pa.normal).dot(&q)) / slope;
                consider(s);
            }
        }
    }
    let scale = 1.0 + preferred.norm() + planes.iter().map(|p| p.bound.abs()).fold(0.0, f64::max);
    let t = best.max(0.0) + RELAXATION_MARGIN * scale;
    let _ = best_s;
    match interval(t, planes.len()) {
        Some(iv) => closest(iv, t),
        None => Projection {
            velocity: q + d * best_s,
            tight: [None, None],
            relaxation: t,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hp(nx: f64, ny: f64, b: f64) -> HalfPlane {
        HalfPlane::from_row(Vector2::new(nx, ny), b).expect("non-zero row")
    }

    #[test]
    fn unconstrained_point_is_kept() {
        let p = project(
            &[hp(1.0, 0.0, -1.0)],
            0,
            Vector2::new(0.5, 0.3),
            f64::INFINITY,
            &mut Vec::new(),
        );
        assert_eq!(p.velocity, Vector2::new(0.5, 0.3));
        assert_eq!(p.tight, [None, None]);
    }

    #[test]
    fn one_constraint_is_the_orthogonal_projection() {
        // x ≥ 0.2, preferred (−1, 1): (0.2, 1).
        let p = project(
            &[hp(1.0, 0.0, 0.2)],
            0,
            Vector2::new(-1.0, 1.0),
            f64::INFINITY,
            &mut Vec::new(),
        );
        assert!((p.velocity - Vector2::new(0.2, 1.0)).norm() < 1e-15);
        assert!(p.is_tight(0) && p.feasible());
    }

    #[test]
    fn disc_bounds_the_answer() {
        let p = project(&[], 0, Vector2::new(3.0, 4.0), 1.0, &mut Vec::new());
        assert!((p.velocity - Vector2::new(0.6, 0.8)).norm() < 1e-15);
        assert_eq!(p.tight[0], Some(Bound::Disc));
    }

    #[test]
    fn between_two_parallel_walls() {
        // 0 ≤ y ≤ 0 … a strip of width 0: y ≥ 0 and −y ≥ 0; preferred (1, 1) → (1, 0).
        let planes = [hp(0.0, 1.0, 0.0), hp(0.0, -1.0, 0.0)];
        let p = project(
            &planes,
            0,
            Vector2::new(1.0, 1.0),
            f64::INFINITY,
            &mut Vec::new(),
        );
        assert!(p.feasible());
        assert!(
            (p.velocity - Vector2::new(1.0, 0.0)).norm() < 1e-12,
            "{}",
            p.velocity
        );
    }

    #[test]
    fn infeasible_pair_splits_the_violation() {
        // y ≥ 1 and −y ≥ 1 (y ≤ −1): the least uniform violation is 1 at y = 0.
        let planes = [hp(0.0, 1.0, 1.0), hp(0.0, -1.0, 1.0)];
        let p = project(
            &planes,
            0,
            Vector2::new(0.4, 0.7),
            f64::INFINITY,
            &mut Vec::new(),
        );
        assert!((p.relaxation - 1.0).abs() < 1e-6, "t* = {}", p.relaxation);
        assert!(
            (p.velocity - Vector2::new(0.4, 0.0)).norm() < 1e-6,
            "{}",
            p.velocity
        );
    }

    #[test]
    fn hard_constraints_are_not_relaxed() {
        // Hard: y ≥ 1. Soft: y ≤ −1. Soft is violated by 2, hard held.
        let planes = [hp(0.0, 1.0, 1.0), hp(0.0, -1.0, 1.0)];
        let p = project(
            &planes,
            1,
            Vector2::new(0.0, 0.0),
            f64::INFINITY,
            &mut Vec::new(),
        );
        assert!(p.velocity.y >= 1.0 - 1e-9, "{}", p.velocity);
        assert!((p.relaxation - 2.0).abs() < 1e-6);
    }

    #[test]
    fn on_a_line_the_problem_is_one_dimensional() {
        // Line y = 1 (direction x); constraint x ≥ 0.5; preferred (−2, 5): (0.5, 1).
        let line = Subspace::Line {
            point: Vector2::new(0.0, 1.0),
            dir: Vector2::new(1.0, 0.0),
        };
        let p = project_in(
            &[hp(1.0, 0.0, 0.5)],
            0,
            Vector2::new(-2.0, 5.0),
            f64::INFINITY,
            line,
            &mut Vec::new(),
        );
        assert!((p.velocity - Vector2::new(0.5, 1.0)).norm() < 1e-15);
        assert!(p.is_tight(0) && p.feasible());
        // x ≥ 1 and x ≤ −1 on the line: least violation 1 at x = 0.
        let p = project_in(
            &[hp(1.0, 0.0, 1.0), hp(-1.0, 0.0, 1.0)],
            0,
            Vector2::new(3.0, 0.0),
            f64::INFINITY,
            line,
            &mut Vec::new(),
        );
        assert!((p.relaxation - 1.0).abs() < 1e-6, "{}", p.relaxation);
        assert!(p.velocity.x.abs() < 1e-6 && (p.velocity.y - 1.0).abs() < 1e-15);
    }

    #[test]
    fn at_a_point_only_the_violation_is_reported() {
        let q = Vector2::new(1.0, 0.0);
        let p = project_in(
            &[hp(0.0, 1.0, 0.25)],
            0,
            Vector2::zeros(),
            2.0,
            Subspace::Point(q),
            &mut Vec::new(),
        );
        assert_eq!(p.velocity, q);
        assert_eq!(p.relaxation, 0.25);
    }

    #[test]
    fn non_finite_preferred_is_zero() {
        let p = project(&[], 0, Vector2::new(f64::NAN, 1.0), 2.0, &mut Vec::new());
        assert_eq!(p.velocity, Vector2::zeros());
    }
}
