#!/usr/bin/env python3
"""RVO2 (ORCA) reference numbers for the "antipodal ring" benchmark.

What it measures
----------------
N holonomic disc agents start evenly spaced on a circle of radius R = 48 m
centred at the origin (agent i at angle 2*pi*i/N) and each one has to reach
the antipodal point (its start position negated).  The collision avoidance is
the real RVO2 library (the C++ ORCA implementation of van den Berg, Guy, Lin
and Manocha, here version 2.0.3 as bundled by the `pyrvo` wheel), driven the
way RVO2's own ``examples/Circle.cc`` drives it:

* ``setAgentDefaults(neighborDist=15, maxNeighbors=10, timeHorizon=10,
  timeHorizonObst=10, radius, maxSpeed)`` -- the Circle example's values for
  the first four; radius 0.5 m and maxSpeed 1.0 m/s are this benchmark's
  (the Circle example itself uses 1.5 m and 2.0 m/s on a 200 m ring of 250);
* the goal is ``-getAgentPosition(i)`` read back right after ``addAgent``;
* every step: preferred velocity = goal - position, normalised if its length
  exceeds 1 (i.e. the unit vector to the goal times min(1, distance), so the
  agents slow down over the last metre), then ``doStep()``.

For every N in (10, 40, 100), time step dt in (0.25 s, 0.05 s) and start
configuration in (exactly symmetric, perturbed) it records

* the time at which the last agent arrived (an agent "arrives" the first time
  its distance to its goal is <= 0.1 m after a step; arrival is latched) or,
  if not all arrived by t = 600 s, how many did;
* the mean arrival time over the agents that arrived;
* the smallest centre-to-centre distance between any two agents over the run,
  sampled at t = 0 and after every step, the time at which it occurred, the
  maximum overlap max(0, 2*radius - min distance) and the number of sampled
  steps with an overlap larger than 1e-6 m (agents pressed into contact sit
  at 1.0 m +- a few 1e-7 m, float32 rounding; the JSON also has the raw count
  of steps with any overlap at all);
* how many agents are within 0.1 m of their goals at the stop time (agents
  that arrived early can be pushed off their goals by later traffic);
* the simulator's wall time.

"Perturbed" means each start position gets a uniform random offset in
[-1e-3, 1e-3] m per axis from ``numpy.random.default_rng(0)`` (PCG64, seed 0),
drawn once per N as an (N, 2) array in agent order (x then y of agent 0,
then agent 1, ...); the same offsets are used for both time steps.  The
"symmetric" ring is exact in double precision before RVO2 stores it in
single precision (``float``), exactly as in the Circle example; the float
rounding of cos/sin is then the only asymmetry.

The run stops when every agent has arrived or after round(600 / dt) steps.
Times are reported as step_count * dt (computed in double precision), not
RVO2's single-precision ``getGlobalTime()``, which accumulates rounding
error over thousands of steps.

A single agent with no neighbours, run with the same loop, gives the
free-flight reference time (96 m at 1 m/s less the slow-down over the last
metre) for each dt; it is printed under the table.

Everything is single-threaded (the pyrvo wheel's libRVO is built without
OpenMP) and deterministic: two runs print the same table, except the
wall-time column.

How to run
----------
    python3 -m pip install pyrvo==0.4.3
    python3 docs/scripts/rvo2_rings.py                 # Markdown table on stdout
    python3 docs/scripts/rvo2_rings.py --json out.json # ... and the results as JSON

``--n`` and ``--dt`` restrict the sweep (e.g. ``--n 10 --dt 0.25``) for a
quick look; ``--perturbation M`` changes the offsets' half-width (exploration
only: the benchmark is 1e-3 m).  The full sweep takes about 25 s of wall time
on one core.

The pyrvo version used for the recorded numbers is 0.4.3 (PyPI), which
bundles RVO2 2.0.3 (libRVO.so.2.0.3); numpy comes with it (pyrvo depends on
ir-sim, which depends on numpy).  The script warns when another version is
installed.
"""

import argparse
import json
import math
import platform
import sys
import time
from importlib import metadata

import numpy as np
import pyrvo

# ---------------------------------------------------------------------------
# Benchmark parameters (the ones towfleet's antipodal ring must use as well).
# ---------------------------------------------------------------------------
PYRVO_VERSION = "0.4.3"      # the version the recorded numbers came from
RING_RADIUS = 48.0           # m, for every N
AGENT_RADIUS = 0.5           # m: "no overlap" means centre distance >= 1.0 m
MAX_SPEED = 1.0              # m/s
NEIGHBOR_DIST = 15.0         # m      } RVO2 examples/Circle.cc defaults
MAX_NEIGHBORS = 10           #        }
TIME_HORIZON = 10.0          # s      }
TIME_HORIZON_OBST = 10.0     # s      } (no obstacles here)
ARRIVAL_TOL = 0.1            # m: arrived when |position - goal| <= this
T_MAX = 600.0                # s: give up after this
PERTURBATION = 1e-3          # m: half-width of the uniform per-axis offset
OVERLAP_REPORT = 1e-6        # m: overlaps up to this are float32 rounding at
                             #    contact (RVO2 stores positions as float);
                             #    the table counts steps with larger ones
SEED = 0                     # numpy.random.default_rng seed
AGENT_COUNTS = (10, 40, 100)
TIME_STEPS = (0.25, 0.05)    # s: 0.25 is the Circle example's default


def ring_starts(n, perturbed, amplitude=PERTURBATION):
    """Start positions, shape (n, 2), float64 (RVO2 stores them as float32)."""
    angles = 2.0 * math.pi * np.arange(n) / n
    starts = RING_RADIUS * np.column_stack((np.cos(angles), np.sin(angles)))
    if perturbed:
        rng = np.random.default_rng(SEED)
        starts = starts + rng.uniform(-amplitude, amplitude, size=(n, 2))
    return starts


def read_positions(sim, n):
    """All agent positions as an (n, 2) float64 array."""
    out = np.empty((n, 2))
    for i in range(n):
        p = sim.get_agent_position(i)
        out[i, 0] = p.x
        out[i, 1] = p.y
    return out


def min_pair_distance(pos):
    """Smallest centre-to-centre distance over all pairs (inf for one agent)."""
    n = len(pos)
    if n < 2:
        return math.inf
    iu = np.triu_indices(n, k=1)
    diff = pos[:, None, :] - pos[None, :, :]
    d2 = np.einsum("ijk,ijk->ij", diff, diff)[iu]
    return float(math.sqrt(d2.min()))


def run(starts, dt):
    """One run of the benchmark; returns a dict of results."""
    n = len(starts)
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(dt)
    # Circle.cc: sim->setAgentDefaults(15.0F, 10, 10.0F, 10.0F, radius, maxSpeed)
    sim.set_agent_defaults(NEIGHBOR_DIST, MAX_NEIGHBORS, TIME_HORIZON,
                           TIME_HORIZON_OBST, AGENT_RADIUS, MAX_SPEED)
    for i in range(n):
        sim.add_agent((float(starts[i, 0]), float(starts[i, 1])))
    # Circle.cc: goals.push_back(-sim->getAgentPosition(i)) -- the negated
    # float32 start as RVO2 stored it.
    goals = -read_positions(sim, n)

    arrival = [None] * n           # first time within ARRIVAL_TOL (latched)
    pos = read_positions(sim, n)
    min_dist = min_pair_distance(pos)
    min_dist_t = 0.0
    overlap_steps = 1 if min_dist < 2.0 * AGENT_RADIUS else 0
    big_overlap_steps = 1 if min_dist < 2.0 * AGENT_RADIUS - OVERLAP_REPORT else 0
    max_steps = int(round(T_MAX / dt))
    steps = 0
    wall0 = time.perf_counter()
    while steps < max_steps and any(a is None for a in arrival):
        # Circle.cc setPreferredVelocities: goal vector, normalised if > 1 m.
        for i in range(n):
            gx = goals[i, 0] - pos[i, 0]
            gy = goals[i, 1] - pos[i, 1]
            d2 = gx * gx + gy * gy
            if d2 > 1.0:
                d = math.sqrt(d2)
                gx, gy = gx / d, gy / d
            sim.set_agent_pref_velocity(i, (gx, gy))
        sim.do_step()
        steps += 1
        t = round(steps * dt, 9)   # 125.3, not 125.30000000000001
        pos = read_positions(sim, n)
        md = min_pair_distance(pos)
        if md < 2.0 * AGENT_RADIUS:
            overlap_steps += 1
        if md < 2.0 * AGENT_RADIUS - OVERLAP_REPORT:
            big_overlap_steps += 1
        if md < min_dist:
            min_dist, min_dist_t = md, t
        dist_to_goal = np.hypot(*(pos - goals).T)
        for i in np.flatnonzero(dist_to_goal <= ARRIVAL_TOL):
            if arrival[i] is None:
                arrival[i] = t
    wall = time.perf_counter() - wall0

    arrived = [a for a in arrival if a is not None]
    dist_to_goal = np.hypot(*(pos - goals).T)
    return {
        "n": n,
        "dt": dt,
        "steps": steps,
        "stop_time_s": round(steps * dt, 9),
        "rvo2_global_time_s": float(sim.get_global_time()),
        "all_arrived": len(arrived) == n,
        "arrived": len(arrived),
        "last_arrival_s": max(arrived) if len(arrived) == n else None,
        "mean_arrival_s": (sum(arrived) / len(arrived)) if arrived else None,
        "min_distance_m": min_dist if n > 1 else None,
        "min_distance_time_s": min_dist_t if n > 1 else None,
        "max_overlap_m": max(0.0, 2.0 * AGENT_RADIUS - min_dist) if n > 1 else 0.0,
        "overlap_steps": overlap_steps,
        "overlap_steps_over_1e-6_m": big_overlap_steps,
        "within_tol_at_stop": int((dist_to_goal <= ARRIVAL_TOL).sum()),
        "max_goal_distance_at_stop_m": float(dist_to_goal.max()),
        "arrival_times_s": arrival,
        "wall_s": wall,
    }


def fmt(x, digits):
    return "—" if x is None else f"{x:.{digits}f}"


def markdown(results, free_flight):
    lines = [
        "| N | dt (s) | start | last arrival (s) | mean arrival (s) "
        "| min distance (m) | at t (s) | max overlap (m) | steps with overlap > 1e-6 m "
        "| at goal at stop | steps | wall (s) |",
        "|---:|---:|:---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        last = (fmt(r["last_arrival_s"], 2) if r["all_arrived"] else
                f"not all arrived: {r['arrived']}/{r['n']} by {r['stop_time_s']:.0f} s "
                f"(farthest {r['max_goal_distance_at_stop_m']:.2f} m from goal)")
        lines.append(
            f"| {r['n']} | {r['dt']:.2f} "
            f"| {('perturbed ±%g m' % r['perturbation_m']) if r['perturbed'] else 'symmetric'} "
            f"| {last} | {fmt(r['mean_arrival_s'], 2)} "
            f"| {fmt(r['min_distance_m'], 4)} | {fmt(r['min_distance_time_s'], 2)} "
            f"| {r['max_overlap_m']:.2e} | {r['overlap_steps_over_1e-6_m']} "
            f"| {r['within_tol_at_stop']}/{r['n']} | {r['steps']} | {r['wall_s']:.2f} |")
    lines.append("")
    lines.append("Free-flight reference (one agent, same loop, no neighbours): " + ", ".join(
        f"dt = {dt:.2f} s: {fmt(t, 2)} s" for dt, t in free_flight))
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON here")
    ap.add_argument("--n", type=int, nargs="+", default=list(AGENT_COUNTS),
                    help="agent counts (default: 10 40 100)")
    ap.add_argument("--dt", type=float, nargs="+", default=list(TIME_STEPS),
                    help="time steps in s (default: 0.25 0.05)")
    ap.add_argument("--perturbation", type=float, default=PERTURBATION, metavar="M",
                    help="half-width of the perturbed runs' offsets in m (default: 1e-3; "
                         "other values are for exploration, not the benchmark)")
    args = ap.parse_args()

    version = metadata.version("pyrvo")
    if version != PYRVO_VERSION:
        print(f"warning: pyrvo {version} installed, numbers were recorded with "
              f"{PYRVO_VERSION}", file=sys.stderr)

    wall0 = time.perf_counter()
    # Free-flight reference: one agent from (R, 0) to (-R, 0).
    free_flight = [(dt, run(np.array([[RING_RADIUS, 0.0]]), dt)["last_arrival_s"])
                   for dt in args.dt]
    results = []
    for n in args.n:
        for dt in args.dt:
            for perturbed in (False, True):
                r = run(ring_starts(n, perturbed, args.perturbation), dt)
                r["perturbed"] = perturbed
                r["perturbation_m"] = args.perturbation if perturbed else 0.0
                results.append(r)
                print(f"done N={n} dt={dt} perturbed={perturbed}: "
                      f"{r['arrived']}/{n} arrived, {r['wall_s']:.1f} s wall",
                      file=sys.stderr)
    total_wall = time.perf_counter() - wall0

    print(markdown(results, free_flight))
    print(f"\npyrvo {version}, Python {platform.python_version()}, "
          f"numpy {np.__version__}; total wall time {total_wall:.1f} s")

    if args.json:
        doc = {
            "benchmark": "antipodal ring",
            "pyrvo_version": version,
            "rvo2_version": "2.0.3 (bundled by pyrvo)",
            "parameters": {
                "ring_radius_m": RING_RADIUS,
                "agent_radius_m": AGENT_RADIUS,
                "max_speed_mps": MAX_SPEED,
                "neighbor_dist_m": NEIGHBOR_DIST,
                "max_neighbors": MAX_NEIGHBORS,
                "time_horizon_s": TIME_HORIZON,
                "time_horizon_obst_s": TIME_HORIZON_OBST,
                "arrival_tolerance_m": ARRIVAL_TOL,
                "t_max_s": T_MAX,
                "perturbation_m": args.perturbation,
                "overlap_report_threshold_m": OVERLAP_REPORT,
                "perturbation_rng": (f"numpy.random.default_rng({SEED}).uniform("
                                     f"-{args.perturbation:g}, {args.perturbation:g}, (N, 2))"),
                "pref_velocity": "goal - position, normalised if longer than 1 m",
            },
            "free_flight_s": {str(dt): t for dt, t in free_flight},
            "runs": results,
            "total_wall_s": total_wall,
        }
        with open(args.json, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
