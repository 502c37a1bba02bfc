"""A vectorised numpy/scipy baseline of towfleet's `large` benchmark workload.

What it replicates (each piece names the Rust it follows):

- the scene of ``towfleet_sim::bench::workload("large", Some(N))``, bit for bit: the
  xorshift64* ``Rng``, the 100 x 100 grid formation at 1.2 m (``Formation::grid``), the start
  jitter drawn from its own stream (seed ``0x5eed_1234 ^ 0x9e37_79b9_7f4a_7c15``, +-0.24 m per
  axis), the partial Fisher-Yates of the obstacle cells (its draws are consumed, its cells
  unused), ``lane_obstacles`` with its rejection rule, and the nearest-4 graph
  (``Graph::nearest_k``: squared distances, ties by lower index, links sorted and deduplicated);
- one step of ``Simulation::step`` for this scene (crates/sim/src/engine.rs): the formation
  feedback u_i = -sum_k d_ik psi_k (displacement potential, gain 0.5, accumulated in link
  order), the mission goals (the leader goes to (1e4, y_leader) at 0.96 m/s, the followers of
  its team track u_i + v_leader, v_leader its ground velocity at the start of the step), the
  safety level (obstacle barriers within their band, then separation barriers to every vehicle
  within reach, both in index order; sources/barriers.rs, task/tasks.rs), the composition
  (task/compose.rs: the lone-equality path with the crowd's speed bound, ``fast_exact`` with its
  slack test and its one-binding-row closed form (the other rows clear of the solutions by
  ``CLEAR_MARGIN``) with the tie-break and the blocked turn, and
  the general exact path: the level problem of task/planar.rs solved by the same incremental
  (Seidel) program in the same constraint order, the blocked turn, the tie-break, the minimal
  corrections of the closed-form projector, the line search ``keep_inside``), and the kinematic
  vehicle step (speed cap 1.2 m/s, heading along the command, the ground velocity it moved
  with, as ``Vehicle::step_over_ground`` returns it);
- neighbour and obstacle look-ups through ``scipy.spatial.cKDTree`` instead of towfleet's grids:
  candidate pairs within reach + skin (the same skins as towfleet's Verlet lists), re-queried
  from a fresh tree of the vehicles only when a pair may have come within reach unlisted, then
  filtered exactly every step; like towfleet's lists, this cannot change the result.

Everything is vectorised over vehicles; the level problems of the general path are solved for
all the vehicles that need one at once (a loop over constraint slots, not over vehicles).

What it does not replicate:

- the rare infeasible level (constraints that cannot all hold: the least-violation relaxation of
  planar.rs's ``relaxed``): such a vehicle is composed by a scalar Python port of the same code
  (``_general_scalar``), one vehicle at a time; the mix reports how many;
- anything this scene does not use: marine vehicles, reaction margins (0 for kinematic
  vehicles), moving obstacles, shapes, currents, reciprocal separation, partial activations,
  damping, other composition methods, a barrier at its centre (distance below 1e-9 m), the
  mission's arrival (the target is 10 km ahead), metrics and recording.

The blocked turn's sine and cosine use ``math.sin``/``math.cos`` (the C library's, as Rust's
``f64::sin_cos`` on Linux); everything else is the same IEEE operations in the same order, so a
run follows towfleet's trajectory to the last bit in every run checked (test_large_numpy.py
states the tolerance it allows).

Usage::

    python3 xtask/baselines/large_numpy.py [--vehicles N] [--steps K] [--write-state FILE]

prints one JSON line like ``towfleet bench`` (vehicles, steps, vehicle_steps_per_s,
wall_time_s of the stepping loop only, setup_time_s, ...).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

# One thread, as towfleet's `--threads 1` (numpy's BLAS is barely used; cKDTree defaults to one
# worker).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.sparse import coo_matrix  # noqa: E402
from scipy.sparse.csgraph import connected_components  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

# --- the scene's constants (crates/sim/src/bench.rs) ----------------------------------------

SEED = 0x5EED_1234
JITTER_STREAM = 0x9E37_79B9_7F4A_7C15
SPACING_M = 1.2
SEPARATION_M = 0.5
OBSTACLES_PER_VEHICLE = 0.25
START_JITTER = 0.2
DT_S = 0.05
STEPS = 300
SPEED_MAX_MPS = 1.2
MISSION_SPEED_MPS = 1.0
FOLLOWER_HEADROOM = 0.25
FORMATION_GAIN = 0.5  # 1/s, displacement potential K
TARGET_GAIN = 1.0  # 1/s, Λ₂
BARRIER_GAIN = 2.0  # 1/s, Λ
# The band: max(avoidance band 0, 1.1·v_max/Λ) (sources/barriers.rs `resolve`).
BAND_M = max(max(0.0, 0.0), 1.1 * SPEED_MAX_MPS / BARRIER_GAIN)
OBSTACLE_RADIUS_M = 0.15 * SPACING_M
OBSTACLE_SAFETY_M = 0.25 * SPACING_M
# Reaches: max safety + max radius (0) + max margin (0) + band; separation d + 2·0 + band.
OBSTACLE_REACH_M = OBSTACLE_SAFETY_M + 0.0 + 0.0 + BAND_M
SEPARATION_REACH_M = (SEPARATION_M + 2.0 * 0.0) + 2.0 * 0.0 + BAND_M
# The separation barrier's safety distance: separation + bodies (0) + both margins (0).
SEPARATION_SAFETY_M = ((SEPARATION_M + 0.0) + 0.0) + 0.0

# --- composition constants (crates/task/src/{compose,planar,pinv}.rs) -----------------------

TIE_BREAK_RATIO = 0.1
TIE_ZERO_RATIO = 1e-9
BLOCKED_TURN_RAD = math.pi / 2.0  # avoidance.crowd_turn
BLOCKED_PROGRESS = 0.5
CONSTRAINT_TOLERANCE = 1e-9
CLEAR_MARGIN = 1e-9  # compose.rs CLEAR_MARGIN
PARALLEL_EPSILON = 1e-12
FEASIBILITY_EPSILON = 1e-12
RELAXATION_MARGIN = 1e-9
UNBOUNDED_RADIUS_FACTOR = 1e6
PINV_RTOL = 1e-9
PINV_ATOL = 1e-12
MIN_POSITIVE = sys.float_info.min
# The candidate lists (engine.rs, sources/barriers.rs): skin = SKIN_STEPS·dt·(factor·v_max).
SKIN_STEPS = 4.0
SPEED_BOUND_FACTOR = 2.0
OBSTACLE_SKIN_FACTOR = 2.0
HEADING_SPEED_THRESHOLD_MPS = 1e-6

DISC = -2  # a level solution's bound: the speed disc
NONE = -1  # no bound


def _threshold(sigma_max):
    """PinvOptions::threshold: max(rtol·σ_max, atol)."""
    return np.maximum(PINV_RTOL * sigma_max, PINV_ATOL)


# --- the generator ----------------------------------------------------------------------------

_MASK64 = (1 << 64) - 1


class Rng:
    """bench.rs's xorshift64*: a u64 state, doubles in [0, 1) from its top 53 bits."""

    def __init__(self, seed: int):
        self.state = seed & _MASK64

    def next(self) -> float:
        s = self.state
        s ^= s >> 12
        s ^= (s << 25) & _MASK64
        s ^= s >> 27
        self.state = s
        return (((s * 0x2545_F491_4F6C_DD1D) & _MASK64) >> 11) / float(1 << 53)


def _round_half_away(x: float) -> int:
    """Rust's f64::round (half away from zero), as an int (Python's round() rounds half to
    even). floor(|x| + 0.5) differs from it only for the largest double below 0.5 (and below
    other halves at 2⁵² and up), values this scene never rounds."""
    r = math.floor(abs(x) + 0.5)
    return int(math.copysign(r, x)) if x != 0 else 0


def nearest_k(positions: np.ndarray, k: int) -> np.ndarray:
    """Graph::nearest_k: every node linked to its k nearest others by (squared distance, index),
    as sorted, deduplicated (i, j) pairs with i < j."""
    n = len(positions)
    k = min(k, max(n - 1, 0))
    if k == 0:
        return np.zeros((0, 2), dtype=np.int64)
    # Candidates from the tree (enough to hold the k nearest with every tie on a grid), then the
    # exact order of the Rust: (p_j − p_i)·(p_j − p_i) in f64, ties by index.
    want = min(n, k + 12)
    _, cand = cKDTree(positions).query(positions, k=want)
    cand = np.asarray(cand, dtype=np.int64).reshape(n, want)
    i = np.repeat(np.arange(n), want).reshape(n, want)
    dx = positions[cand, 0] - positions[i, 0]
    dy = positions[cand, 1] - positions[i, 1]
    d2 = dx * dx + dy * dy
    d2 = np.where(cand == i, np.inf, d2)
    order = np.lexsort((cand, d2), axis=1)[:, :k]
    best = np.take_along_axis(cand, order, axis=1)
    ii = i[:, :k]
    links = np.stack([np.minimum(ii, best).ravel(), np.maximum(ii, best).ravel()], axis=1)
    return np.unique(links, axis=0)


def large_scene(vehicles: int = 10_000) -> dict:
    """The scene of bench::workload("large", Some(vehicles)) (bench.rs `field`, InLanes)."""
    n = vehicles
    s = SPACING_M
    cols = max(int(math.ceil(math.sqrt(float(n)))), 1)
    rows = -(-n // cols)
    mid = float(max(cols - 1, 0)) / 2.0
    slots = []
    for r in range(rows):
        for c in range(cols):
            slots.append((-float(r) * s, (mid - float(c)) * s))
    slots = slots[:n]
    leader = cols // 2
    start = Rng(SEED ^ JITTER_STREAM)
    jitter = START_JITTER * s
    starts = []
    for x, y in slots:
        jx = jitter * (2.0 * start.next() - 1.0)
        jy = jitter * (2.0 * start.next() - 1.0)
        starts.append((x + jx, y + jy))
    # The cells' partial Fisher–Yates: its draws advance the obstacle stream.
    travel = float(STEPS) * DT_S * 1.0
    ahead = int(math.ceil(travel / s)) + 1
    cells = (rows + ahead) * max(cols - 1, 0)
    wanted = _round_half_away(float(n) * OBSTACLES_PER_VEHICLE)
    rng = Rng(SEED)
    for _ in range(min(wanted, cells)):
        rng.next()
    obstacles = _lane_obstacles(n, cols, starts, rng, wanted)
    slots_a = np.array(slots, dtype=np.float64).reshape(n, 2)
    starts_a = np.array(starts, dtype=np.float64).reshape(n, 2)
    return {
        "vehicles": n,
        "leader": leader,
        "starts": starts_a,
        "slots": slots_a,
        "links": nearest_k(slots_a, 4),
        "obstacles": np.array(obstacles, dtype=np.float64).reshape(len(obstacles), 4),
        "target": (1e4, slots[leader][1]),
        "dt": DT_S,
        "steps": STEPS,
    }


def _lane_obstacles(n, cols, starts, rng, wanted):
    """bench.rs `lane_obstacles`: discs on random lanes at random x, a draw within 0.35 spacings
    of a vehicle's start drawn again. Rows: (x, y, radius, safety distance), m."""
    s = SPACING_M
    rows = -(-len(starts) // cols)
    travel = float(STEPS) * DT_S * 1.0
    x0, x1 = -float(rows - 1) * s, travel
    mid = float(max(cols - 1, 0)) / 2.0
    clear = 0.35 * s

    def too_close(px, py):
        r = _round_half_away(-px / s)
        c = _round_half_away(mid - py / s)
        for rr in (r - 1, r, r + 1):
            for cc in (c - 1, c, c + 1):
                if rr >= 0 and cc >= 0 and cc < cols:
                    k = rr * cols + cc
                    if k < len(starts):
                        qx, qy = starts[k]
                        dx, dy = qx - px, qy - py
                        if math.sqrt(dx * dx + dy * dy) < clear:
                            return True
        return False

    out = []
    for _ in range(100 * max(wanted, 1)):
        if len(out) == wanted:
            break
        lane = min(int(rng.next() * float(cols)), cols - 1)
        y = (mid - float(lane)) * s + 0.2 * s * (rng.next() - 0.5)
        x = x0 + (x1 - x0) * rng.next()
        if not too_close(x, y):
            out.append((x, y, 0.15 * s, 0.25 * s))
    return out


# --- small vector helpers (IEEE operations in the Rust's order) ------------------------------


def _norm(x, y):
    """nalgebra's norm: sqrt(x² + y²) (no hypot scaling)."""
    return np.sqrt(x * x + y * y)


def _cap(vx, vy, limit):
    """compose.rs `cap` / `single`'s speed limit: v·(limit/|v|) when |v| > limit ≥ 0."""
    n = _norm(vx, vy)
    over = (n > limit) & (limit >= 0.0) & (n > 0.0)
    f = np.where(over, limit / np.where(over, n, 1.0), 1.0)
    return np.where(over, vx * f, vx), np.where(over, vy * f, vy)


def _tie_break(rx, ry, cx, cy):
    """compose.rs `tie_break` for one-row barriers (activation 1): (has, dx, dy)."""
    speed = _norm(cx, cy)
    rn = _norm(rx, ry)
    ok = (rn > 0.0) & (speed > 0.0)
    rn_ = np.where(ok, rn, 1.0)
    tx, ty = -ry / rn_, rx / rn_
    ct = tx * cx + ty * cy
    floor = TIE_BREAK_RATIO * speed
    has = ok & ~(np.abs(ct) >= floor)
    sign = np.where(np.abs(ct) <= TIE_ZERO_RATIO * speed, 1.0, np.sign(ct))
    amount = (sign * floor - ct) * 1.0
    return has, np.where(has, tx * amount, 0.0), np.where(has, ty * amount, 0.0)


def _blocked_turn(sx, sy, cx, cy):
    """compose.rs `blocked_turn` (θ = π/2, counter-clockwise passing): (has, dx, dy)."""
    c2 = cx * cx + cy * cy
    ok = (c2 > 0.0) & np.isfinite(c2)
    progress = (sx * cx + sy * cy) / np.where(ok, c2, 1.0)
    has = ok & (progress < BLOCKED_PROGRESS)
    dx = np.zeros_like(cx)
    dy = np.zeros_like(cy)
    if has.any():
        share = np.minimum((BLOCKED_PROGRESS - progress[has]) / BLOCKED_PROGRESS, 1.0)
        angle = -1.0 * BLOCKED_TURN_RAD * share
        # The C library's sine and cosine, as Rust's f64::sin_cos.
        sin = np.array([math.sin(a) for a in angle.tolist()])
        cos = np.array([math.cos(a) for a in angle.tolist()])
        x, y = cx[has], cy[has]
        dx[has] = (cos * x - sin * y) - x
        dy[has] = (sin * x + cos * y) - y
    return has, dx, dy


def _closed_interval(nx, ny, b, valid, dirx, diry, qx, qy, lo, hi):
    """planar.rs `on_line`'s loop over the earlier lines, one constraint at a time, for the
    vehicles whose interval closes: (lo, hi, lo_by, hi_by, infeasible)."""
    lo_by = np.full(len(lo), DISC)
    hi_by = np.full(len(lo), DISC)
    bad = np.zeros(len(lo), dtype=bool)
    for j in range(nx.shape[1]):
        vj = valid[:, j]
        jnx, jny, jb = nx[:, j], ny[:, j], b[:, j]
        denom = jnx * dirx + jny * diry
        numer = jb - (jnx * qx + jny * qy)
        par = vj & (np.abs(denom) <= PARALLEL_EPSILON)
        bad |= par & (numer > FEASIBILITY_EPSILON * (1.0 + np.abs(jb)))
        use = vj & ~par
        s = numer / np.where(use, denom, 1.0)
        up = use & (denom > 0.0) & (s > lo)
        lo = np.where(up, s, lo)
        lo_by = np.where(up, j, lo_by)
        down = use & ~(denom > 0.0) & (s < hi)
        hi = np.where(down, s, hi)
        hi_by = np.where(down, j, hi_by)
        cross = use & (lo > hi)
        if cross.any():
            close = cross & (lo - hi <= FEASIBILITY_EPSILON * (1.0 + np.maximum(np.abs(lo), np.abs(hi))))
            midv = 0.5 * (lo + hi)
            lo = np.where(close, midv, lo)
            hi = np.where(close, midv, hi)
            bad |= cross & ~close
    return lo, hi, lo_by, hi_by, bad


def _program(nx, ny, b, valid, px, py, radius):
    """planar.rs `program` with Goal::Closest(p), vectorised over vehicles (rows of the padded
    plane arrays, constraints in column order). Returns (vx, vy, tight0, tight1, failed):
    tight entries are plane indices, DISC or NONE; `failed` marks the vehicles whose program is
    infeasible (planar.rs then relaxes: the caller's scalar fallback)."""
    g, m = nx.shape
    finite_r = np.isfinite(radius)
    p2 = px * px + py * py
    shrink = finite_r & (p2 > radius * radius)
    pn = np.sqrt(p2)
    f = np.where(shrink, radius / np.where(shrink, pn, 1.0), 1.0)
    vx = np.where(shrink, px * f, px)
    vy = np.where(shrink, py * f, py)
    t0 = np.where((vx != px) | (vy != py), DISC, NONE)
    t1 = np.full(g, NONE)
    failed = np.zeros(g, dtype=bool)
    r2 = radius * radius
    for i in range(m):
        cnx, cny, cb = nx[:, i], ny[:, i], b[:, i]
        sel = np.nonzero(valid[:, i] & ~failed & (cnx * vx + cny * vy < cb))[0]
        if len(sel) == 0:
            continue
        n_x, n_y, bb = cnx[sel], cny[sel], cb[sel]
        dirx, diry = -n_y, n_x
        qx, qy = n_x * bb, n_y * bb
        fin = finite_r[sel]
        disc = r2[sel] - bb * bb
        bad = fin & (disc < -FEASIBILITY_EPSILON * (1.0 + r2[sel]))
        rdisc = np.sqrt(np.maximum(np.where(fin, disc, 0.0), 0.0))
        lo = np.where(fin, -rdisc, -np.inf)
        hi = np.where(fin, rdisc, np.inf)
        lo_by = np.full(len(sel), DISC)
        hi_by = np.full(len(sel), DISC)
        if i > 0:
            # The earlier lines at once: the running maximum (minimum) of the sequential loop
            # and the first constraint attaining it are a maximum and an argmax. Only where the
            # interval closes (lo > hi at the end, hence possibly on the way, where on_line
            # collapses a near-empty interval to its midpoint) is the sequential loop replayed.
            vj = valid[sel, :i]
            jnx, jny, jb = nx[sel, :i], ny[sel, :i], b[sel, :i]
            denom = jnx * dirx[:, None] + jny * diry[:, None]
            numer = jb - (jnx * qx[:, None] + jny * qy[:, None])
            par = vj & (np.abs(denom) <= PARALLEL_EPSILON)
            bad |= (par & (numer > FEASIBILITY_EPSILON * (1.0 + np.abs(jb)))).any(axis=1)
            use = vj & ~par
            s = numer / np.where(use, denom, 1.0)
            pos = use & (denom > 0.0)
            s_lo = np.where(pos, s, -np.inf)
            s_hi = np.where(use & ~pos, s, np.inf)
            a_lo, a_hi = s_lo.argmax(axis=1), s_hi.argmin(axis=1)
            ar = np.arange(len(sel))
            m_lo, m_hi = s_lo[ar, a_lo], s_hi[ar, a_hi]
            up, down = m_lo > lo, m_hi < hi
            lo, lo_by = np.where(up, m_lo, lo), np.where(up, a_lo, lo_by)
            hi, hi_by = np.where(down, m_hi, hi), np.where(down, a_hi, hi_by)
            closed = np.nonzero(lo > hi)[0]
            if len(closed):
                lo[closed], hi[closed], lo_by[closed], hi_by[closed], extra = _closed_interval(
                    nx[sel[closed], :i], ny[sel[closed], :i], b[sel[closed], :i],
                    valid[sel[closed], :i], dirx[closed], diry[closed], qx[closed], qy[closed],
                    np.where(fin[closed], -rdisc[closed], -np.inf),
                    np.where(fin[closed], rdisc[closed], np.inf),
                )
                bad[closed] |= extra
        s = dirx * (px[sel] - qx) + diry * (py[sel] - qy)
        below, above = s < lo, s > hi
        s = np.where(below, lo, np.where(above, hi, s))
        by = np.where(below, lo_by, np.where(above, hi_by, NONE))
        bad |= ~np.isfinite(s)
        ok = ~bad
        so, keep = sel[ok], sel[bad]
        vx[so] = qx[ok] + dirx[ok] * s[ok]
        vy[so] = qy[ok] + diry[ok] * s[ok]
        t0[so] = i
        t1[so] = by[ok]
        failed[keep] = True
    return vx, vy, t0, t1, failed


# --- the scalar port of the general path, for infeasible levels -------------------------------


def _s_on_line(line, prev, radius, goal):
    """planar.rs `on_line`, one vehicle. line/prev entries: (nx, ny, b); goal: ("closest", p)
    or ("direction", d). Returns ((vx, vy), bound) or None."""
    nx, ny, b = line
    dx, dy = -ny, nx
    qx, qy = nx * b, ny * b
    if math.isfinite(radius):
        disc = radius * radius - b * b
        if disc < -FEASIBILITY_EPSILON * (1.0 + radius * radius):
            return None
        r = math.sqrt(max(disc, 0.0))
        lo, hi = -r, r
    else:
        lo, hi = -math.inf, math.inf
    lo_by = hi_by = DISC
    for ident, (cx, cy, cb) in prev:
        denom = cx * dx + cy * dy
        numer = cb - (cx * qx + cy * qy)
        if abs(denom) <= PARALLEL_EPSILON:
            if numer > FEASIBILITY_EPSILON * (1.0 + abs(cb)):
                return None
            continue
        s = numer / denom
        if denom > 0.0:
            if s > lo:
                lo, lo_by = s, ident
        elif s < hi:
            hi, hi_by = s, ident
        if lo > hi:
            if lo - hi <= FEASIBILITY_EPSILON * (1.0 + max(abs(lo), abs(hi))):
                mid = 0.5 * (lo + hi)
                lo, hi = mid, mid
            else:
                return None
    kind, (gx, gy) = goal
    if kind == "closest":
        s = dx * (gx - qx) + dy * (gy - qy)
        if s < lo:
            s, bound = lo, lo_by
        elif s > hi:
            s, bound = hi, hi_by
        else:
            bound = NONE
    elif gx * dx + gy * dy > 0.0:
        s, bound = hi, hi_by
    else:
        s, bound = lo, lo_by
    if not math.isfinite(s):
        return None
    return (qx + dx * s, qy + dy * s), bound


def _s_program(planes, radius, goal):
    """planar.rs `program`, one vehicle: ((vx, vy), (t0, t1)) or ("fail", i, (vx, vy))."""
    kind, (gx, gy) = goal
    if kind == "closest":
        if math.isfinite(radius) and gx * gx + gy * gy > radius * radius:
            n = math.sqrt(gx * gx + gy * gy)
            v = (gx * (radius / n), gy * (radius / n))
        else:
            v = (gx, gy)
        tight = [DISC if v != (gx, gy) else NONE, NONE]
    else:
        v = (gx * radius, gy * radius)
        tight = [DISC, NONE]
    for i, (cx, cy, cb) in enumerate(planes):
        if cx * v[0] + cy * v[1] < cb:
            r = _s_on_line((cx, cy, cb), [(j, planes[j]) for j in range(i)], radius, goal)
            if r is None:
                return ("fail", i, v)
            v, bound = r
            tight = [i, bound]
    return (v, tight)


def _s_project(planes, preferred, radius):
    """planar.rs `project` with hard = 0: (velocity, tight, relaxation)."""
    res = _s_program(planes, radius, ("closest", preferred))
    if res[0] != "fail":
        return res[0], res[1], 0.0
    _, fail, partial = res
    px, py = preferred
    scale = 1.0 + math.sqrt(px * px + py * py) + max([abs(p[2]) for p in planes] + [0.0])
    r = radius if math.isfinite(radius) else UNBOUNDED_RADIUS_FACTOR * scale
    v = partial
    distance = 0.0
    for i in range(fail, len(planes)):
        ci = planes[i]
        viol = ci[2] - (ci[0] * v[0] + ci[1] * v[1])
        if viol > distance:
            scratch = []
            for cj in planes[:i]:
                ddx, ddy = cj[0] - ci[0], cj[1] - ci[1]
                n = math.sqrt(ddx * ddx + ddy * ddy)
                if n > 0.0 and math.isfinite(n) and n > PARALLEL_EPSILON:
                    scratch.append((ddx / n, ddy / n, (cj[2] - ci[2]) / n))
            w = _s_program(scratch, r, ("direction", (ci[0], ci[1])))
            if w[0] != "fail":
                v = w[0]
            distance = max(ci[2] - (ci[0] * v[0] + ci[1] * v[1]), distance)
    t = max(distance, 0.0) + RELAXATION_MARGIN * scale
    relaxed = [(p[0], p[1], p[2] - t) for p in planes]
    res = _s_program(relaxed, r, ("closest", preferred))
    if res[0] != "fail":
        return res[0], res[1], t
    return v, [NONE, NONE], t


def _s_tie(r, c):
    has, dx, dy = _tie_break(*(np.array([x]) for x in (r[0], r[1], c[0], c[1])))
    return (float(dx[0]), float(dy[0])) if has[0] else None


def _s_blocked(sol, c):
    has, dx, dy = _blocked_turn(*(np.array([x]) for x in (sol[0], sol[1], c[0], c[1])))
    return (float(dx[0]), float(dy[0])) if has[0] else None


def _general_scalar(rows, v_free, radius, crowded):
    """compose.rs `exact_levels` for one vehicle of this scene: the safety level's one-row
    barriers `rows` [(rx, ry, ρ)], then the mission's J = I task whose velocity is `v_free`.
    Returns (velocity, kept constraints)."""
    planes = []
    for rx, ry, rho in rows:
        n = math.sqrt(rx * rx + ry * ry)
        planes.append((rx / n, ry / n, rho / n))
    cand = v_free
    delta = (0.0, 0.0)
    sol = _s_project(planes, cand, radius)
    if crowded and any(t >= 0 for t in sol[1]):
        d = _s_blocked(sol[0], cand)
        if d is not None:
            delta = (delta[0] + d[0], delta[1] + d[1])
            cand = (cand[0] + d[0], cand[1] + d[1])
            sol = _s_project(planes, cand, radius)
    changed = False
    for i in [t for t in sol[1] if t >= 0]:
        d = _s_tie(rows[i], cand)
        if d is not None:
            delta = (delta[0] + d[0], delta[1] + d[1])
            cand = (cand[0] + d[0], cand[1] + d[1])
            changed = True
    if changed:
        sol = _s_project(planes, cand, radius)
    relax = sol[2]
    if relax != 0.0:
        planes = [(p[0], p[1], p[2] - relax) for p in planes]
    active = sorted(t for t in sol[1] if t >= 0)
    vx = vy = 0.0
    null = "plane"
    t = (0.0, 0.0)
    for k in active:
        rx, ry, rho = rows[k]
        rn = math.sqrt(rx * rx + ry * ry)
        if relax != 0.0:
            rho = rho - relax * rn
        residual = rho - (rx * vx + ry * vy)
        if null == "plane":
            s2 = rx * rx + ry * ry
            s = math.sqrt(s2)
            if s > max(PINV_RTOL * s, PINV_ATOL) and s > 0.0:
                vx, vy = vx + rx * (residual / s2), vy + ry * (residual / s2)
                t = (-ry / s, rx / s)
                null = "line"
        elif null == "line":
            s = rx * t[0] + ry * t[1]
            if abs(s) > max(PINV_RTOL * rn, PINV_ATOL):
                vx, vy = vx + t[0] * (residual / s), vy + t[1] * (residual / s)
            if abs(s) > max(PINV_RTOL * rn, PINV_ATOL):
                null = "nothing"

    def proj(x, y):
        if null == "plane":
            return 1.0 * x + 0.0 * y, 0.0 * x + 1.0 * y
        if null == "line":
            p00, p01, p11 = t[0] * t[0], t[0] * t[1], t[1] * t[1]
            return p00 * x + p01 * y, p01 * x + p11 * y
        return 0.0, 0.0

    if active:
        dx, dy = proj(*delta)
        vx, vy = vx + dx, vy + dy
    ex, ey = proj(*v_free)
    vx, vy = vx + ex * 1.0, vy + ey * 1.0
    anchor = sol[0]
    v = _keep_inside_scalar(planes, anchor, (vx, vy), radius)
    return v, len(active)


def _keep_inside_scalar(planes, anchor, v, radius):
    """compose.rs `keep_inside`, one vehicle, every plane strict."""
    s = 1.0
    for nx, ny, b in planes:
        tol = CONSTRAINT_TOLERANCE * (1.0 + abs(b))
        at_v = nx * v[0] + ny * v[1] - b
        if at_v < -tol:
            at_anchor = max(nx * anchor[0] + ny * anchor[1] - b, 0.0)
            denom = at_anchor - at_v
            if denom > 0.0:
                s = min(s, at_anchor / denom)
    if math.isfinite(radius) and math.sqrt(v[0] * v[0] + v[1] * v[1]) > radius * (1.0 + CONSTRAINT_TOLERANCE):
        dx, dy = v[0] - anchor[0], v[1] - anchor[1]
        a2 = anchor[0] * anchor[0] + anchor[1] * anchor[1]
        ad = anchor[0] * dx + anchor[1] * dy
        d2 = dx * dx + dy * dy
        if d2 > 0.0:
            disc = max(ad * ad - d2 * (a2 - radius * radius), 0.0)
            root = (-ad + math.sqrt(disc)) / d2
            if math.isfinite(root):
                s = min(s, max(root, 0.0))
    if s < 1.0:
        s = max(s, 0.0)
        return anchor[0] + (v[0] - anchor[0]) * s, anchor[1] + (v[1] - anchor[1]) * s
    return v


# --- the vectorised composition ------------------------------------------------------------


def _keep_inside(nx, ny, b, valid, ax, ay, vx, vy, radius):
    """compose.rs `keep_inside` over vehicles (padded planes, every plane strict)."""
    s = np.ones_like(vx)
    for i in range(nx.shape[1]):
        cb = b[:, i]
        tol = CONSTRAINT_TOLERANCE * (1.0 + np.abs(cb))
        at_v = nx[:, i] * vx + ny[:, i] * vy - cb
        out = valid[:, i] & (at_v < -tol)
        at_anchor = np.maximum(nx[:, i] * ax + ny[:, i] * ay - cb, 0.0)
        denom = at_anchor - at_v
        use = out & (denom > 0.0)
        s = np.where(use, np.minimum(s, at_anchor / np.where(use, denom, 1.0)), s)
    fin = np.isfinite(radius)
    far = fin & (_norm(vx, vy) > radius * (1.0 + CONSTRAINT_TOLERANCE))
    if far.any():
        dx, dy = vx - ax, vy - ay
        a2 = ax * ax + ay * ay
        ad = ax * dx + ay * dy
        d2 = dx * dx + dy * dy
        use = far & (d2 > 0.0)
        r = np.where(fin, radius, 0.0)
        disc = np.maximum(ad * ad - d2 * (a2 - r * r), 0.0)
        root = (-ad + np.sqrt(disc)) / np.where(use, d2, 1.0)
        use &= np.isfinite(root)
        s = np.where(use, np.minimum(s, np.maximum(root, 0.0)), s)
    cut = s < 1.0
    s = np.maximum(s, 0.0)
    return (
        np.where(cut, ax + (vx - ax) * s, vx),
        np.where(cut, ay + (vy - ay) * s, vy),
    )


def _general(rx, ry, rho, valid, fx, fy, radius, crowded):
    """compose.rs `exact_levels` for the vehicles of the general path, vectorised: padded
    one-row barriers (rx, ry, ρ) of the safety level, the mission's velocity (fx, fy).
    Returns (vx, vy, kept, failed); `failed` vehicles need the scalar fallback."""
    g, m = rx.shape
    rn = _norm(rx, ry)
    rn_ = np.where(valid, rn, 1.0)
    nx, ny, b = rx / rn_, ry / rn_, rho / rn_
    cx, cy = fx.copy(), fy.copy()
    dlx, dly = np.zeros(g), np.zeros(g)

    def solve(sel, cx, cy):
        return _program(nx[sel], ny[sel], b[sel], valid[sel], cx[sel], cy[sel], radius[sel])

    allv = np.arange(g)
    sx, sy, t0, t1, failed = solve(allv, cx, cy)
    # Blocked turn (crowded vehicles with a binding plane), then solve again.
    tight_any = (t0 >= 0) | (t1 >= 0)
    cand = np.nonzero(crowded & tight_any & ~failed)[0]
    if len(cand):
        has, dx, dy = _blocked_turn(sx[cand], sy[cand], cx[cand], cy[cand])
        redo = cand[has]
        if len(redo):
            dlx[redo] += dx[has]
            dly[redo] += dy[has]
            cx[redo] += dx[has]
            cy[redo] += dy[has]
            r = solve(redo, cx, cy)
            sx[redo], sy[redo], t0[redo], t1[redo] = r[0], r[1], r[2], r[3]
            failed[redo] |= r[4]
    # Tie-break on the binding planes, in the order of the solution's tight list.
    changed = np.zeros(g, dtype=bool)
    for t in (t0.copy(), t1.copy()):
        sel = np.nonzero((t >= 0) & ~failed)[0]
        if len(sel) == 0:
            continue
        k = t[sel]
        has, dx, dy = _tie_break(rx[sel, k], ry[sel, k], cx[sel], cy[sel])
        hit = sel[has]
        dlx[hit] += dx[has]
        dly[hit] += dy[has]
        cx[hit] += dx[has]
        cy[hit] += dy[has]
        changed[hit] = True
    redo = np.nonzero(changed)[0]
    if len(redo):
        r = solve(redo, cx, cy)
        sx[redo], sy[redo], t0[redo], t1[redo] = r[0], r[1], r[2], r[3]
        failed[redo] |= r[4]
    # The binding rows as minimal corrections, in level (index) order: the first from the
    # plane, the second on the first's line.
    first = np.where((t0 >= 0) & (t1 >= 0), np.minimum(t0, t1), np.where(t0 >= 0, t0, t1))
    second = np.where((t0 >= 0) & (t1 >= 0), np.maximum(t0, t1), NONE)
    kept = (first >= 0).astype(np.int64) + (second >= 0).astype(np.int64)
    ar = np.arange(g)
    vx, vy = np.zeros(g), np.zeros(g)
    # Projector: 0 plane (identity), 1 line (t tᵀ), 2 nothing.
    null = np.zeros(g, dtype=np.int64)
    tx, ty = np.zeros(g), np.zeros(g)
    f1 = first >= 0
    k1 = np.where(f1, first, 0)
    r1x, r1y, rho1 = rx[ar, k1], ry[ar, k1], rho[ar, k1]
    s2 = r1x * r1x + r1y * r1y
    s = np.sqrt(s2)
    ok1 = f1 & (s > _threshold(s)) & (s > 0.0)
    s2_ = np.where(ok1, s2, 1.0)
    s_ = np.where(ok1, s, 1.0)
    # residual = ρ − J·0 = ρ
    vx = np.where(ok1, 0.0 + r1x * ((rho1 - (r1x * 0.0 + r1y * 0.0)) / s2_), vx)
    vy = np.where(ok1, 0.0 + r1y * ((rho1 - (r1x * 0.0 + r1y * 0.0)) / s2_), vy)
    tx = np.where(ok1, -r1y / s_, tx)
    ty = np.where(ok1, r1x / s_, ty)
    null = np.where(ok1, 1, null)
    f2 = second >= 0
    k2 = np.where(f2, second, 0)
    r2x, r2y, rho2 = rx[ar, k2], ry[ar, k2], rho[ar, k2]
    on_line = f2 & (null == 1)
    residual = rho2 - (r2x * vx + r2y * vy)
    sl = r2x * tx + r2y * ty
    thr = _threshold(_norm(r2x, r2y))
    ok2 = on_line & (np.abs(sl) > thr)
    sl_ = np.where(ok2, sl, 1.0)
    vx = np.where(ok2, vx + tx * (residual / sl_), vx)
    vy = np.where(ok2, vy + ty * (residual / sl_), vy)
    null = np.where(ok2, 2, null)
    p00 = np.where(null == 0, 1.0, np.where(null == 1, tx * tx, 0.0))
    p01 = np.where(null == 0, 0.0, np.where(null == 1, tx * ty, 0.0))
    p11 = np.where(null == 0, 1.0, np.where(null == 1, ty * ty, 0.0))
    act = kept > 0
    vx = np.where(act, vx + (p00 * dlx + p01 * dly), vx)
    vy = np.where(act, vy + (p01 * dlx + p11 * dly), vy)
    vx = vx + (p00 * fx + p01 * fy) * 1.0
    vy = vy + (p01 * fx + p11 * fy) * 1.0
    vx, vy = _keep_inside(nx, ny, b, valid, sx, sy, vx, vy, radius)
    return vx, vy, kept, failed


# --- the simulation ----------------------------------------------------------------------------


class Simulation:
    """The `large` scene stepped as `Simulation::step` steps it (one thread)."""

    def __init__(self, scene: dict):
        self.n = n = scene["vehicles"]
        self.dt = scene["dt"]
        self.P = scene["starts"].copy()  # positions (m)
        self.V = np.zeros((n, 2))  # ground velocities (m/s)
        self.sin = np.zeros(n)  # cached heading trigonometry (heading 0 at the start)
        self.cos = np.ones(n)
        links = scene["links"]
        self.t = links[:, 0].copy()
        self.h = links[:, 1].copy()
        slots = scene["slots"]
        self.zd = slots[self.t] - slots[self.h]  # desired displacements x^f_t − x^f_h (m)
        # Scatter indices of u[t] −= ψ, u[h] += ψ in link order.
        self.scatter = np.stack([self.t, self.h], axis=1).ravel()
        self.leader = l = scene["leader"]
        self.target = np.array(scene["target"], dtype=np.float64)
        self.starts = scene["starts"].copy()
        deg = np.bincount(self.scatter, minlength=n) if len(links) else np.zeros(n, dtype=np.int64)
        if len(links):
            adj = coo_matrix((np.ones(len(links)), (self.t, self.h)), shape=(n, n))
            _, labels = connected_components(adj, directed=False)
        else:
            labels = np.arange(n)
        self.leader_links = deg[l] > 0
        linked = deg > 0
        self.follows = linked & (labels == labels[l])
        self.follows[l] = False
        self.lone = ~linked
        self.lone[l] = False
        # The leader's speed: the mission's, for a leader of followers at most the slowest
        # follower's bound / (1 + headroom); then at most its own bound.
        speed = MISSION_SPEED_MPS
        if self.leader_links:
            speed = min(speed, SPEED_MAX_MPS / (1.0 + FOLLOWER_HEADROOM))
        self.leader_speed = min(speed, SPEED_MAX_MPS)
        self.limit = np.full(n, SPEED_MAX_MPS)
        self.limit[l] = self.leader_speed
        obstacles = scene["obstacles"]
        self.obstacles = obstacles[:, :2].copy()
        self.obstacle_safety = obstacles[:, 3].copy()
        self.obstacle_tree = cKDTree(self.obstacles) if len(obstacles) else None
        self.steps = 0
        self.paths = {"single": 0, "closed_form": 0, "general": 0}
        self.kept = 0  # constraints kept, summed over vehicle-steps
        self.constrained = 0  # vehicle-steps with a constraint kept
        self.scalar_fallbacks = 0  # general-path vehicles composed by the scalar port
        # The lists' skin s (m): 4 steps at twice the speed cap (engine.rs SKIN_STEPS,
        # SPEED_BOUND_FACTOR); the obstacle lists use 2 s.
        self.skin = SKIN_STEPS * self.dt * (SPEED_BOUND_FACTOR * SPEED_MAX_MPS + 0.0)
        self._sep_at = self._obs_at = None
        self._sep_pairs = self._obs_pairs = None
        self.list_builds = 0

    # Stage 1: the formation feedback.
    def feedback(self):
        P = self.P
        zx = P[self.t, 0] - P[self.h, 0]
        zy = P[self.t, 1] - P[self.h, 1]
        px = (zx - self.zd[:, 0]) * FORMATION_GAIN
        py = (zy - self.zd[:, 1]) * FORMATION_GAIN
        w = np.stack([-px, px], axis=1).ravel()
        ux = np.bincount(self.scatter, weights=w, minlength=self.n)
        w = np.stack([-py, py], axis=1).ravel()
        uy = np.bincount(self.scatter, weights=w, minlength=self.n)
        return ux, uy

    # Stage 2: each vehicle's mission task (J = I), its reference and speed limit.
    def mission(self, ux, uy):
        P, l = self.P, self.leader
        ffx, ffy = self.V[l, 0], self.V[l, 1]
        rx = np.where(self.follows, ux + ffx, ux + 0.0)
        ry = np.where(self.follows, uy + ffy, uy + 0.0)
        if self.lone.any():
            rx = np.where(self.lone, 0.0 + TARGET_GAIN * (self.starts[:, 0] - P[:, 0]), rx)
            ry = np.where(self.lone, 0.0 + TARGET_GAIN * (self.starts[:, 1] - P[:, 1]), ry)
        rx[l] = 0.0 + TARGET_GAIN * (self.target[0] - P[l, 0])
        ry[l] = 0.0 + TARGET_GAIN * (self.target[1] - P[l, 1])
        return rx, ry

    # Candidate lists (Verlet, as towfleet's sources keep them): the pairs within reach + skin at
    # the last build, rebuilt with a fresh cKDTree once a pair may have come within reach
    # unlisted. The exact filters below make the result that of a fresh query at every step.
    def _neighbour_candidates(self):
        P = self.P
        if self._sep_at is not None:
            d = P - self._sep_at
            span = d.max(axis=0) - d.min(axis=0)
            # No two vehicles moved more than the displacements' bounding-box diagonal
            # relative to each other (engine.rs `Moved`).
            if not _norm(span[0], span[1]) > self.skin:
                return self._sep_pairs
        self._sep_at = P.copy()
        radius = (SEPARATION_REACH_M + self.skin) * (1.0 + 1e-9)
        self._sep_pairs = cKDTree(P).query_pairs(radius, output_type="ndarray")
        self.list_builds += 1
        return self._sep_pairs

    def _obstacle_candidates(self):
        P = self.P
        skin = OBSTACLE_SKIN_FACTOR * self.skin
        if self._obs_at is not None:
            d = P - self._obs_at
            if not (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]).max() > skin * skin:
                return self._obs_pairs
        self._obs_at = P.copy()
        radius = (OBSTACLE_REACH_M + skin) * (1.0 + 1e-9)
        m = cKDTree(P).sparse_distance_matrix(self.obstacle_tree, radius, output_type="ndarray")
        self._obs_pairs = (m["i"].astype(np.int64), m["j"].astype(np.int64))
        self.list_builds += 1
        return self._obs_pairs

    # Stage 3a: the safety level's rows, per vehicle in stack order.
    def barriers(self):
        P, n = self.P, self.n
        crowded = np.zeros(n, dtype=bool)
        parts = []  # (vehicle, sort key, rx, ry, ρ)
        nobs = len(self.obstacles)
        stride = nobs + n
        reach2 = SEPARATION_REACH_M * SEPARATION_REACH_M
        pairs = self._neighbour_candidates() if n > 1 else np.zeros((0, 2), dtype=np.int64)
        if len(pairs):
            a, b = pairs[:, 0], pairs[:, 1]
            dx = P[b, 0] - P[a, 0]
            dy = P[b, 1] - P[a, 1]
            within = dx * dx + dy * dy <= reach2
            a, b = a[within], b[within]
            crowded[a] = True
            crowded[b] = True
            # Vehicle a's barrier against b: r = p_a − p_b; b's is its negation.
            rx = P[a, 0] - P[b, 0]
            ry = P[a, 1] - P[b, 1]
            dist = _norm(rx, ry)
            on = dist < SEPARATION_SAFETY_M + BAND_M
            a, b, rx, ry, dist = a[on], b[on], rx[on], ry[on], dist[on]
            nx, ny = rx / dist, ry / dist
            rho = BARRIER_GAIN * (SEPARATION_SAFETY_M - dist)
            parts.append((a, a * stride + nobs + b, nx, ny, rho))
            parts.append((b, b * stride + nobs + a, -nx, -ny, rho))
        if self.obstacle_tree is not None:
            i, k = self._obstacle_candidates()
            if len(i):
                cx, cy = self.obstacles[k, 0], self.obstacles[k, 1]
                ex, ey = cx - P[i, 0], cy - P[i, 1]
                near = ex * ex + ey * ey <= OBSTACLE_REACH_M * OBSTACLE_REACH_M
                i, k, cx, cy = i[near], k[near], cx[near], cy[near]
                d = self.obstacle_safety[k] + 0.0
                rx, ry = P[i, 0] - cx, P[i, 1] - cy
                dist = _norm(rx, ry)
                on = ~(dist >= d + 0.0 + BAND_M)
                i, k, rx, ry, dist, d = i[on], k[on], rx[on], ry[on], dist[on], d[on]
                rho = BARRIER_GAIN * ((d + 0.0) - dist)
                parts.append((i, i * stride + k, rx / dist, ry / dist, rho))
        if parts:
            veh = np.concatenate([p[0] for p in parts])
            key = np.concatenate([p[1] for p in parts])
            order = np.argsort(key, kind="stable")
            rows = [np.concatenate([p[c] for p in parts])[order] for c in (2, 3, 4)]
            return crowded, veh[order], rows[0], rows[1], rows[2]
        e = np.zeros(0)
        return crowded, np.zeros(0, dtype=np.int64), e, e, e

    # Stage 3b: the composition of every vehicle's stack.
    def compose(self, crowded, rv, rx, ry, rho, fx, fy):
        n = self.n
        bound = np.where(crowded, SPEED_MAX_MPS, np.inf)
        count = np.bincount(rv, minlength=n)
        has = count > 0
        first = np.cumsum(count) - count
        # Lone equality: the task's own capped velocity, within the crowd's speed bound.
        cx, cy = _cap(fx, fy, bound)
        ox = np.where(crowded, cx, fx)
        oy = np.where(crowded, cy, fy)
        self.paths["single"] += int(np.count_nonzero(~has))
        general = has & (fx * fx + fy * fy > bound * bound)
        # fast_exact: every row slack at v_free.
        vfx, vfy = fx[rv], fy[rv]
        slack = rx * vfx + ry * vfy - rho
        scale = np.abs(rho) + (np.abs(rx) + np.abs(ry)) * (np.abs(vfx) + np.abs(vfy))
        tight_rows = ~(slack > 1e-12 * scale + MIN_POSITIVE)
        ntight = np.bincount(rv, weights=tight_rows, minlength=n)
        closed = has & ~general & (ntight == 0)
        kept = np.zeros(n, dtype=np.int64)
        # fast_exact: exactly one binding row (the vehicle's others slack at v_free); two or
        # more, the general path.
        one = np.nonzero(has & ~general & (ntight == 1))[0]
        general |= has & ~general & (ntight > 1)
        if len(one):
            # The binding row of each (rows are sorted by vehicle, `one` ascending).
            in_one = np.zeros(n, dtype=bool)
            in_one[one] = True
            k = np.nonzero(tight_rows & in_one[rv])[0]
            r_x, r_y, r_rho = rx[k], ry[k], rho[k]
            v_x, v_y = fx[one], fy[one]
            nrm = _norm(r_x, r_y)
            nx, ny, bb = r_x / nrm, r_y / nrm, r_rho / nrm
            bd = bound[one]
            # The other rows of these vehicles (all slack at v_free), as HalfPlane::from_row
            # has them (a zero or non-finite row is no plane, so never in the way).
            orow = np.nonzero(in_one[rv] & ~tight_rows)[0]
            slot = np.full(n, -1, dtype=np.int64)
            slot[one] = np.arange(len(one))
            og = slot[rv[orow]]
            on = _norm(rx[orow], ry[orow])
            oplane = (on > 0.0) & np.isfinite(on) & np.isfinite(rho[orow])
            on_ = np.where(oplane, on, 1.0)
            onx, ony, ob = rx[orow] / on_, ry[orow] / on_, rho[orow] / on_

            def in_the_way(ax, ay):
                """fast_exact's `others_clear` failing: some other plane of the vehicle not
                clear of (ax, ay) by CLEAR_MARGIN (relative to 1 + |b|; NaN is not clear)."""
                clear = onx * ax[og] + ony * ay[og] - ob > CLEAR_MARGIN * (1.0 + np.abs(ob))
                fail = oplane & ~clear
                return np.bincount(og[fail], minlength=len(one)) > 0

            def outside(ax, ay):
                """fast_exact's `inside` failing: not inside the speed bound's disc by the
                relative CLEAR_MARGIN."""
                return ~(np.isinf(bd) | (ax * ax + ay * ay < bd * bd * (1.0 - CLEAR_MARGIN)))

            holds = nx * v_x + ny * v_y >= bb
            closed[one[holds]] = True
            busy = ~holds
            gen = np.zeros(len(one), dtype=bool)
            crowd = crowded[one]
            sx = v_x + nx * (bb - (nx * v_x + ny * v_y))
            sy = v_y + ny * (bb - (nx * v_x + ny * v_y))
            gen |= busy & (outside(sx, sy) | in_the_way(sx, sy))
            blocked, _, _ = _blocked_turn(sx, sy, v_x, v_y)
            gen |= busy & crowd & blocked
            has_tie, tdx, tdy = _tie_break(r_x, r_y, v_x, v_y)
            dlx = 0.0 + tdx
            dly = 0.0 + tdy
            c_x = np.where(has_tie, v_x + tdx, v_x)
            c_y = np.where(has_tie, v_y + tdy, v_y)
            at = nx * c_x + ny * c_y
            gen |= busy & ((at >= bb) | np.isnan(at))
            tx_ = c_x + nx * (bb - (nx * c_x + ny * c_y))
            ty_ = c_y + ny * (bb - (nx * c_x + ny * c_y))
            gen |= busy & has_tie & (outside(tx_, ty_) | in_the_way(tx_, ty_))
            s2 = r_x * r_x + r_y * r_y
            s = np.sqrt(s2)
            ok = (s > _threshold(s)) & (s > 0.0)
            s2_ = np.where(ok, s2, 1.0)
            s_ = np.where(ok, s, 1.0)
            wx = np.where(ok, 0.0 + r_x * ((r_rho - (r_x * 0.0 + r_y * 0.0)) / s2_), 0.0)
            wy = np.where(ok, 0.0 + r_y * ((r_rho - (r_x * 0.0 + r_y * 0.0)) / s2_), 0.0)
            tx = np.where(ok, -r_y / s_, 0.0)
            ty = np.where(ok, r_x / s_, 0.0)
            p00 = np.where(ok, tx * tx, 1.0)
            p01 = np.where(ok, tx * ty, 0.0)
            p11 = np.where(ok, ty * ty, 1.0)
            wx = wx + (p00 * dlx + p01 * dly)
            wy = wy + (p01 * dlx + p11 * dly)
            wx = wx + (p00 * v_x + p01 * v_y) * 1.0
            wy = wy + (p01 * v_x + p11 * v_y) * 1.0
            gen |= busy & ~(np.isfinite(wx) & np.isfinite(wy))
            gen |= busy & (wx * wx + wy * wy > bd * bd)
            gen |= busy & (nx * wx + ny * wy - bb < -CONSTRAINT_TOLERANCE * (1.0 + np.abs(bb)))
            gen |= busy & in_the_way(wx, wy)
            done = busy & ~gen
            ox[one[done]] = wx[done]
            oy[one[done]] = wy[done]
            kept[one[done]] = 1
            closed[one[done]] = True
            general[one[gen]] = True
        self.paths["closed_form"] += int(np.count_nonzero(closed))
        # The general path, vectorised over the vehicles that need it.
        gidx = np.nonzero(general)[0]
        self.paths["general"] += len(gidx)
        if len(gidx):
            cnt = count[gidx]
            m = int(cnt.max())
            slots = np.arange(m)
            valid = slots[None, :] < cnt[:, None]
            ridx = np.where(valid, first[gidx][:, None] + slots[None, :], 0)
            gx, gy, gk, failed = _general(
                rx[ridx], ry[ridx], rho[ridx], valid, fx[gidx], fy[gidx], bound[gidx], crowded[gidx]
            )
            ox[gidx], oy[gidx], kept[gidx] = gx, gy, gk
            for g in np.nonzero(failed)[0].tolist():
                i = int(gidx[g])
                lo = int(first[i])
                hi = lo + int(count[i])
                rows = list(zip(rx[lo:hi].tolist(), ry[lo:hi].tolist(), rho[lo:hi].tolist()))
                v_free = (float(fx[i]), float(fy[i]))
                (vx, vy), k = _general_scalar(rows, v_free, float(bound[i]), bool(crowded[i]))
                ox[i], oy[i], kept[i] = vx, vy, k
                self.scalar_fallbacks += 1
        self.kept += int(kept.sum())
        self.constrained += int(np.count_nonzero(kept))
        return ox, oy

    # Stage 4: the kinematic vehicle step.
    def integrate(self, dx, dy):
        speed = _norm(dx, dy)
        over = speed > SPEED_MAX_MPS
        f = np.where(over, SPEED_MAX_MPS / np.where(over, speed, 1.0), 1.0)
        vx = np.where(over, dx * f, dx)
        vy = np.where(over, dy * f, dy)
        gx, gy = vx + 0.0, vy + 0.0  # + the current (none)
        vn = _norm(vx, vy)
        turn = vn > HEADING_SPEED_THRESHOLD_MPS
        vn_ = np.where(turn, vn, 1.0)
        s = np.where(turn, vy / vn_, self.sin)
        c = np.where(turn, vx / vn_, self.cos)
        self.P[:, 0] += self.dt * gx
        self.P[:, 1] += self.dt * gy
        self.sin, self.cos = s, c
        # The velocity over ground it moved with (``Vehicle::step_over_ground``).
        self.V[:, 0] = gx
        self.V[:, 1] = gy

    def step(self):
        ux, uy = self.feedback()
        qx, qy = self.mission(ux, uy)
        fx, fy = _cap(qx, qy, self.limit)
        crowded, rv, rx, ry, rho = self.barriers()
        dx, dy = self.compose(crowded, rv, rx, ry, rho, fx, fy)
        self.integrate(dx, dy)
        self.steps += 1

    def mix(self) -> dict:
        steps = max(self.n * self.steps, 1)
        return {
            "vehicle_steps": self.n * self.steps,
            "paths": dict(self.paths),
            "constrained_share": self.constrained / steps,
            "kept_per_vehicle_step": self.kept / steps,
            "scalar_fallbacks": self.scalar_fallbacks,
            "list_builds": self.list_builds,
        }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", type=int, default=10_000)
    ap.add_argument(
        "--steps", type=int, default=None, help="steps to run (default: the scene's 300)"
    )
    ap.add_argument(
        "--write-state", metavar="FILE", help="write the final positions and velocities as JSON"
    )
    args = ap.parse_args(argv)
    if not 1 <= args.vehicles <= 100_000:
        ap.error("--vehicles must be between 1 and 100,000")
    t0 = time.perf_counter()
    scene = large_scene(args.vehicles)
    sim = Simulation(scene)
    setup = time.perf_counter() - t0
    steps = scene["steps"] if args.steps is None else args.steps
    t1 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t1
    n = scene["vehicles"]
    report = {
        "workload": "large",
        "implementation": "numpy",
        "vehicles": n,
        "steps": steps,
        "threads": 1,
        "vehicle_steps_per_s": n * steps / max(wall, 1e-12),
        "ns_per_vehicle_step": wall * 1e9 / max(n * steps, 1),
        "wall_time_s": wall,
        "setup_time_s": setup,
        "end_to_end_s": setup + wall,
        "mix": sim.mix(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }
    if args.write_state:
        with open(args.write_state, "w", encoding="utf-8") as f:
            json.dump({"steps": steps, "positions": sim.P.tolist(), "velocities": sim.V.tolist()}, f)
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
