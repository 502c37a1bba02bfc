#!/usr/bin/env python3
"""towfleet on the antipodal rings of docs/scripts/rvo2_rings.py, for the comparison table
of docs/crowds.md.

For N in (10, 40, 100), dt in (0.25 s, 0.05 s) and the symmetric or perturbed start (each
start moved by the same offsets as rvo2_rings.py: numpy.random.default_rng(0).uniform(-1e-3,
1e-3, (N, 2))), it writes the ring scenario of configs/crowds/ring-N.toml with that dt and
start, runs `towfleet run --no-plots` on it and reads summary.json: the last arrival, the
smallest body gap (every pair, every step) and the stalls left open.

    cargo build --release -p towfleet
    python3 -m pip install numpy
    python3 docs/scripts/towfleet_rings.py [--bin target/release/towfleet]
"""
import argparse
import json
import math
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import make_crowds  # noqa: E402

DURATION_S = 600.0


def scenario(n, dt, perturbed, avoidance=()):
    text = make_crowds.ring(n, DURATION_S)
    text = text.replace("[avoidance]\n", "[avoidance]\n" + "".join(a + "\n" for a in avoidance))
    text = text.replace("dt = 0.05", f"dt = {dt}").replace("record_every = 4", "record_every = 1000000")
    if perturbed:
        offsets = np.random.default_rng(0).uniform(-1e-3, 1e-3, (n, 2))
        out, i = [], 0
        for line in text.splitlines():
            if line.startswith("initial = ["):
                a = 2.0 * math.pi * i / n
                x = make_crowds.RADIUS_M * math.cos(a) + offsets[i, 0]
                y = make_crowds.RADIUS_M * math.sin(a) + offsets[i, 1]
                x, y = float(x), float(y)
                line = f"initial = [{x!r}, {y!r}, {math.atan2(-y, -x)!r}]"
                i += 1
            out.append(line)
        text = "\n".join(out) + "\n"
    return text


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default="target/release/towfleet")
    ap.add_argument("--avoidance", action="append", default=[],
                    help='an extra [avoidance] line, e.g. "reciprocal = false" (repeatable)')
    args = ap.parse_args()
    print("| N | dt (s) | start | arrived | last arrival (s) | mean arrival (s) | smallest body gap (m) | open stalls |")
    print("|---:|---:|:---|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (10, 40, 100):
            for dt in (0.25, 0.05):
                for perturbed in (False, True):
                    cfg = pathlib.Path(tmp) / "ring.toml"
                    cfg.write_text(scenario(n, dt, perturbed, args.avoidance))
                    out = pathlib.Path(tmp) / "out"
                    subprocess.run([args.bin, "run", str(cfg), "--out", str(out), "--no-plots"],
                                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    s = json.loads((out / "summary.json").read_text())
                    times = [v["arrival_time_s"] for v in s["vehicles"] if v["arrival_time_s"] is not None]
                    last = f"{max(times):.2f}" if len(times) == n else "—"
                    mean = f"{sum(times) / len(times):.2f}" if times else "—"
                    stalls = sum(1 for r in s["stalled"] if r["recovered_s"] is None)
                    print(f"| {n} | {dt} | {'perturbed' if perturbed else 'symmetric'} | "
                          f"{s['arrived']}/{n} | {last} | {mean} | {s['min_vehicle_gap_m']:.3f} | {stalls} |")


if __name__ == "__main__":
    main()
