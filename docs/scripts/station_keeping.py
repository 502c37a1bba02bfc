#!/usr/bin/env python3
"""Station keeping of one marine vehicle per preset (docs/config.md, "Station keeping").

Each vehicle is sent 10 m to a target with `stop_at_target = false` for 200 s, in still water
and in a constant current of 0.3·u_max at 115° to the course; the table gives the largest and
the final distance to the target from 30 s after its arrival.

Usage: python3 docs/scripts/station_keeping.py [TOWFLEET_BINARY]
(default ./target/release/towfleet; Python 3 standard library only).
"""
import csv, json, math, os, subprocess, sys, tempfile

BIN = sys.argv[1] if len(sys.argv) > 1 else "./target/release/towfleet"
U_MAX = {"paper_default": 1.0, "towfish": 1.0, "small_auv": 2.0, "cybership2": 0.3}


def config(preset, fraction, angle=2.0):
    text = f'''name = "station-{preset}"
[simulation]
dt = 0.01
duration = 200.0
[mission]
target = [10.0, 0.0]
speed = {U_MAX[preset]}
target_tolerance = 0.1
stop_at_target = false
[[vehicles]]
name = "v"
role = "leader"
model = "marine"
preset = "{preset}"
initial = [0.0, 0.0, 0.0]
'''
    c = fraction * U_MAX[preset]
    if c > 0:
        text += f'[current]\nkind = "constant"\nvelocity = [{c * math.cos(angle)}, {c * math.sin(angle)}]\n'
    return text


def measure(preset, fraction, angle=2.0):
    with tempfile.TemporaryDirectory() as d:
        cfg, out = os.path.join(d, "c.toml"), os.path.join(d, "out")
        open(cfg, "w").write(config(preset, fraction, angle))
        subprocess.run([BIN, "run", cfg, "--out", out, "--no-plots"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        arrival = json.load(open(os.path.join(out, "summary.json")))["vehicles"][0]["arrival_time_s"]
        if arrival is None:
            return "not reached"
        d = [math.hypot(float(r["x"]) - 10.0, float(r["y"]))
             for r in csv.DictReader(open(os.path.join(out, "trajectory.csv")))
             if float(r["t"]) >= arrival + 30.0]
        return f"{max(d):.3f} m / {d[-1]:.3f} m"


print("| preset | still water: largest / at the end | current 0.3·u_max at 115° |")
print("|---|---|---|")
for p in U_MAX:
    print(f"| `{p}` | {measure(p, 0.0)} | {measure(p, 0.3)} |")
print("\ncybership2, current 0.3·u_max along (0°) and against (180°) the course:",
      measure("cybership2", 0.3, 0.0), "and", measure("cybership2", 0.3, math.pi))
