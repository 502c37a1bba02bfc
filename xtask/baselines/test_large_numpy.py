"""Checks of the numpy baseline (large_numpy.py) against towfleet itself.

- the generated scene is bit for bit the one of ``bench::workload("large", Some(N))``: starts,
  formation slots, links (in graph order), obstacles, leader and target, for several N;
- runs follow towfleet's trajectory: after 40 steps of N = 400, 10 steps of N = 10,000 and the
  whole 300 steps of N = 1,000 and of N = 10,000 (the timed run) the positions agree within ``POSITION_TOLERANCE_M`` and every
  composition path is taken as often as in towfleet;
- the scalar port of the general path (the fallback for infeasible levels) composes what the
  vectorised one does.

The reference comes from the Rust example ``dump_workload`` (crates/sim/examples), run through
cargo in release mode (built on first use). Run with ``python3 -m pytest xtask/baselines`` or
``python3 xtask/baselines/test_large_numpy.py`` (no pytest needed), or ``cargo xtask baseline
--check``.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import large_numpy as ln  # noqa: E402

# Positions after the runs agree to this (m). The operations are the same IEEE operations in the
# same order as towfleet's, so the runs agree to the last bit (measured: 0.0 m after 40 steps of
# N = 400, 10 and 300 steps of N = 10,000, 300 steps of N = 1,000, with numpy 2.4.6 and scipy
# 1.17.1 on x86-64 Linux); the tolerance leaves room for a C library whose sine or cosine (the
# blocked turn's) rounds differently, far below anything visible (a vehicle moves up to
# 1.2 m/s · 0.05 s = 6 cm per step).
POSITION_TOLERANCE_M = 1e-9


def dump(vehicles: int, steps: int = 0) -> dict:
    """The Rust side's scene (and state after `steps` steps) of `large` with `vehicles`."""
    cmd = [
        os.environ.get("CARGO", "cargo"),
        "run",
        "--release",
        "-q",
        "-p",
        "towfleet-sim",
        "--example",
        "dump_workload",
        "--",
        "large",
        "--vehicles",
        str(vehicles),
    ]
    if steps:
        cmd += ["--steps", str(steps)]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def same_bits(a, b) -> bool:
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    b = np.ascontiguousarray(np.asarray(b, dtype=np.float64))
    return a.shape == b.shape and bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


def check_scene(n: int) -> None:
    ref = dump(n)
    sc = ln.large_scene(n)
    assert ref["vehicles"] == sc["vehicles"] == n
    assert ref["leader"] == sc["leader"], (ref["leader"], sc["leader"])
    assert same_bits(np.array(ref["starts"]).reshape(n, 2), sc["starts"]), f"starts differ (N = {n})"
    assert same_bits(np.array(ref["slots"]).reshape(n, 2), sc["slots"]), f"slots differ (N = {n})"
    links = np.array(ref["links"], dtype=np.int64).reshape(-1, 2)
    assert np.array_equal(links, sc["links"]), f"links differ (N = {n})"
    obstacles = np.array(ref["obstacles"]).reshape(-1, 4)
    assert same_bits(obstacles, sc["obstacles"]), f"obstacles differ (N = {n})"
    assert same_bits(ref["target"], sc["target"])
    assert ref["dt"] == sc["dt"] and ref["steps"] == sc["steps"]


def run_deviation(n: int, steps: int) -> tuple[float, dict, dict]:
    """Largest position deviation (m) after `steps` steps, and both sides' mixes."""
    ref = dump(n, steps)
    sim = ln.Simulation(ln.large_scene(n))
    for _ in range(steps):
        sim.step()
    rust = np.array(ref["final"]["positions"]).reshape(n, 2)
    return float(np.abs(sim.P - rust).max()), ref["final"]["mix"], sim.mix()


def paths(mix: dict) -> dict:
    """The composition paths taken (vehicle-steps per path, zero counts dropped)."""
    return {k: v for k, v in mix["paths"].items() if v}


def test_scene_is_bitwise_equal():
    for n in (1, 2, 3, 5, 7, 400, 1_000, 10_000):
        check_scene(n)


def test_trajectory_small_scenes():
    for n in (1, 2, 3, 7, 30):
        dev, rust_mix, np_mix = run_deviation(n, 60)
        assert dev <= POSITION_TOLERANCE_M, (n, dev)
        assert paths(rust_mix) == paths(np_mix), n


def test_trajectory_n400():
    dev, rust_mix, np_mix = run_deviation(400, 40)
    print(f"N = 400, 40 steps: max |Δp| = {dev:.3e} m; towfleet paths {rust_mix['paths']}, numpy {np_mix['paths']}")
    assert dev <= POSITION_TOLERANCE_M, dev
    assert paths(rust_mix) == paths(np_mix)


def test_trajectory_n10000():
    dev, rust_mix, np_mix = run_deviation(10_000, 10)
    print(f"N = 10,000, 10 steps: max |Δp| = {dev:.3e} m; towfleet paths {rust_mix['paths']}, numpy {np_mix['paths']}")
    assert dev <= POSITION_TOLERANCE_M, dev
    assert paths(rust_mix) == paths(np_mix)


def test_full_run_n1000():
    """The whole 300-step run at N = 1,000 (about 10 s)."""
    dev, rust_mix, np_mix = run_deviation(1_000, 300)
    print(f"N = 1,000, 300 steps: max |Δp| = {dev:.3e} m")
    assert dev <= POSITION_TOLERANCE_M, dev
    assert paths(rust_mix) == paths(np_mix)


def test_full_run_n10000():
    """The timed run itself: all 300 steps at N = 10,000 (about 10 s), the same trajectory and
    the same composition paths (the closed form of one binding row among several included)."""
    dev, rust_mix, np_mix = run_deviation(10_000, 300)
    print(f"N = 10,000, 300 steps: max |Δp| = {dev:.3e} m; paths {np_mix['paths']}")
    assert dev <= POSITION_TOLERANCE_M, dev
    assert paths(rust_mix) == paths(np_mix)


def test_scalar_port_agrees_with_the_vectorised_general_path():
    """The scalar fallback and the vectorised general path compose the same velocities."""
    sim = ln.Simulation(ln.large_scene(400))
    for _ in range(5):
        sim.step()
    ux, uy = sim.feedback()
    fx, fy = ln._cap(*sim.mission(ux, uy), sim.limit)
    crowded, rv, rx, ry, rho = sim.barriers()
    count = np.bincount(rv, minlength=sim.n)
    first = np.cumsum(count) - count
    idx = np.nonzero(count >= 2)[0]
    assert len(idx) > 10
    m = int(count[idx].max())
    valid = np.arange(m)[None, :] < count[idx][:, None]
    ridx = np.where(valid, first[idx][:, None] + np.arange(m)[None, :], 0)
    bound = np.where(crowded, ln.SPEED_MAX_MPS, np.inf)
    gx, gy, _, failed = ln._general(rx[ridx], ry[ridx], rho[ridx], valid, fx[idx], fy[idx], bound[idx], crowded[idx])
    for g, i in enumerate(idx.tolist()):
        if failed[g]:
            continue
        lo, hi = int(first[i]), int(first[i] + count[i])
        rows = list(zip(rx[lo:hi].tolist(), ry[lo:hi].tolist(), rho[lo:hi].tolist()))
        (vx, vy), _ = ln._general_scalar(rows, (float(fx[i]), float(fy[i])), float(bound[i]), bool(crowded[i]))
        assert (vx, vy) == (float(gx[g]), float(gy[g])), (i, (vx, vy), (gx[g], gy[g]))


def test_vectorised_program_matches_the_scalar_port():
    """Random level problems (1–6 planes, with and without a speed disc, feasible or not): the
    vectorised program gives the scalar port's solution and tight set bit for bit, and fails
    exactly where it does. Includes planes through one point (the closing interval)."""
    rng = np.random.default_rng(17)
    g, m = 3000, 6
    ang = rng.uniform(-np.pi, np.pi, (g, m))
    nx, ny = np.cos(ang), np.sin(ang)
    b = rng.normal(0.0, 0.6, (g, m))
    # Every 5th problem: all its lines through one point (an interval closing to a point).
    q = rng.normal(0.0, 0.3, (g, 2))
    through = np.arange(g) % 5 == 0
    b[through] = (nx * q[:, :1] + ny * q[:, 1:])[through]
    count = rng.integers(1, m + 1, g)
    valid = np.arange(m)[None, :] < count[:, None]
    px, py = rng.normal(0.0, 1.0, g), rng.normal(0.0, 1.0, g)
    radius = np.where(np.arange(g) % 2 == 0, 1.2, np.inf)
    vx, vy, t0, t1, failed = ln._program(nx, ny, b, valid, px, py, radius)
    for k in range(g):
        planes = [(float(nx[k, i]), float(ny[k, i]), float(b[k, i])) for i in range(count[k])]
        res = ln._s_program(planes, float(radius[k]), ("closest", (float(px[k]), float(py[k]))))
        if res[0] == "fail":
            assert failed[k], k
            continue
        assert not failed[k], k
        (sx, sy), tight = res
        assert (sx, sy) == (float(vx[k]), float(vy[k])), (k, (sx, sy), (vx[k], vy[k]))
        assert list(tight) == [int(t0[k]), int(t1[k])], (k, tight, t0[k], t1[k])
    assert failed.any() and not failed.all()


def test_infeasible_level_is_relaxed_as_planar_rs_does():
    """planar.rs's `infeasible_pair_splits_the_violation`: y ≥ 1 and −y ≥ 1, preferred
    (0.4, 0.7): relaxed by t* = 1 to (0.4, 0); the vectorised program hands it to the scalar
    port. (The scene itself never met an infeasible level in the runs checked here.)"""
    planes = [(0.0, 1.0, 1.0), (0.0, -1.0, 1.0)]
    v, _, t = ln._s_project(planes, (0.4, 0.7), float("inf"))
    assert abs(t - 1.0) < 1e-6 and abs(v[0] - 0.4) < 1e-6 and abs(v[1]) < 1e-6, (v, t)
    a = lambda *x: np.array([x])  # noqa: E731
    one = np.ones((1, 2), bool)
    p, inf = (np.array([0.4]), np.array([0.7])), np.array([np.inf])
    *_, failed = ln._program(a(0.0, 0.0), a(1.0, -1.0), a(1.0, 1.0), one, *p, inf)
    assert failed[0]


if __name__ == "__main__":
    failures = 0
    for name, fn in list(globals().items()):
        if name.startswith("test_") and callable(fn):
            try:
                fn()
                print(f"ok   {name}")
            except AssertionError as e:
                failures += 1
                print(f"FAIL {name}: {e}")
    sys.exit(1 if failures else 0)
