"""Tests of the towfleet Python module (issue 16): run, check, the stepping API, errors, sweep.

Run by .ci/run against the wheel installed in target/py-venv. The comparison with the command
line uses the release binary (TOWFLEET_BIN, default target/release/towfleet, built by the
CI's main job); it is skipped when that binary is missing.
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import towfleet

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE3 = ROOT / "configs" / "paper" / "case3.toml"
BIN = pathlib.Path(os.environ.get("TOWFLEET_BIN", ROOT / "target" / "release" / "towfleet"))


def case3_text(duration=None):
    text = CASE3.read_text()
    if duration is not None:
        text = text.replace("duration = 60.0", f"duration = {duration}")
    return text


@pytest.fixture(scope="module")
def case3():
    return towfleet.run(case3_text())


def test_run_shapes_and_summary(case3):
    s = case3["summary"]
    for key in ("reached_target", "time_to_target_s", "formation_time_s",
                "min_safety_margin_m", "min_vehicle_separation_m", "steps", "vehicles"):
        assert key in s, key
    assert s["reached_target"] is True
    times, states = case3["times"], case3["states"]
    assert isinstance(times, np.ndarray) and times.ndim == 1
    assert states.shape == (times.shape[0], 3, 6)
    assert states.dtype == np.float64
    assert case3["names"] == ["towfish", "auv1", "auv2"]
    # The start is the scenario's initial poses.
    assert states[0, 0, :3].tolist() == [3.0, 0.0, 0.0]
    # The towfish ends at the target (15, 0) within the tolerance.
    assert np.hypot(states[-1, 0, 0] - 15.0, states[-1, 0, 1]) < 0.11


def test_default_is_the_embedded_case3(case3):
    d = towfleet.run()
    assert d["summary"]["time_to_target_s"] == case3["summary"]["time_to_target_s"]
    assert np.array_equal(d["states"], case3["states"])


@pytest.mark.skipif(not BIN.exists(), reason="no release towfleet binary (TOWFLEET_BIN)")
def test_summary_equals_the_command_line(case3, tmp_path):
    out = tmp_path / "run"
    subprocess.run([str(BIN), "run", str(CASE3), "--out", str(out), "--no-plots"],
                   check=True, capture_output=True)
    cli = json.loads((out / "summary.json").read_text())
    py = case3["summary"]
    assert set(cli) == set(py)
    for key in ("time_to_target_s", "formation_time_s", "min_safety_margin_m",
                "min_vehicle_separation_m", "final_formation_error_m", "steps",
                "reached_target", "vehicles"):
        assert py[key] == cli[key], key
    # The trajectory too: trajectory.csv's last row of the towfish.
    rows = [line.split(",") for line in (out / "trajectory.csv").read_text().splitlines()[1:]]
    last = [r for r in rows if r[1] == "towfish"][-1]
    assert float(last[2]) == case3["states"][-1, 0, 0]


def test_stepping_equals_run():
    text = case3_text(duration=5.0)
    whole = towfleet.run(text)
    sim = towfleet.Simulation(text)
    assert sim.time == 0.0 and sim.names == ["towfish", "auv1", "auv2"]
    assert np.array_equal(sim.state(), whole["states"][0])
    taken = 0
    while not sim.finished:
        taken += sim.step(37)
    assert taken == whole["summary"]["steps"] == sim.steps
    assert np.array_equal(sim.state(), whole["states"][-1])
    done = sim.finish()
    assert np.array_equal(done["states"], whole["states"])
    assert done["summary"]["time_to_target_s"] == whole["summary"]["time_to_target_s"]
    with pytest.raises(towfleet.SimulationError):
        sim.step()


def test_set_target_moves_the_leader():
    text = case3_text(duration=60.0)
    sim = towfleet.Simulation(text)
    sim.step(100)
    sim.set_target("towfish", [0.0, 12.0])
    sim.step(10**6)
    x, y = sim.state()[0, :2]
    assert np.hypot(x - 0.0, y - 12.0) < 0.11, (x, y)
    by_index = towfleet.Simulation(text)
    by_index.step(100)
    by_index.set_target(0, [0.0, 12.0])
    by_index.step(10**6)
    assert np.array_equal(by_index.state(), sim.state())
    with pytest.raises(IndexError):
        sim.set_target("nobody", [1.0, 1.0])
    with pytest.raises(IndexError):
        sim.set_target(7, [1.0, 1.0])
    with pytest.raises(towfleet.SimulationError):
        sim.set_target(0, [float("nan"), 1.0])


def test_check_accepts_and_refuses():
    assert towfleet.check(case3_text()) == "paper-case3"
    assert towfleet.check() == "paper-case3"
    bad = case3_text().replace("radius = 0.4             # m", "radius = -0.4")
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.check(bad)
    err = e.value
    assert isinstance(err, ValueError)
    assert err.file == "<string>"
    assert err.field == "obstacles[0].radius"
    assert err.line == bad.splitlines().index("radius = -0.4") + 1
    assert err.message == str(err)
    assert f"<string>:{err.line}: obstacles[0].radius" in err.message


def test_parse_errors_carry_the_line():
    bad = case3_text().replace("gain = 1.0               # 1/s\ntie", "gain = \"x\"\ntie")
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.run(bad)
    assert e.value.line == bad.splitlines().index('gain = "x"') + 1
    assert "gain" in e.value.message
    with pytest.raises(TypeError):
        towfleet.run(42)


def test_dict_config():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    d = tomllib.loads(case3_text(duration=5.0))
    a = towfleet.run(d)
    b = towfleet.run(case3_text(duration=5.0))
    assert np.array_equal(a["states"], b["states"])
    d["obstacles"][1]["radius"] = -1.0
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.check(d)
    assert e.value.file == "<dict>" and e.value.field == "obstacles[1].radius"
    assert e.value.line is not None


def test_sweep(tmp_path):
    spec = tmp_path / "gain.toml"
    spec.write_text(
        f'base = "{CASE3}"\nseed = 1\nrepetitions = 1\n'
        '[set.simulation]\nduration = 3.0\n'
        '[[axes]]\nname = "gain"\nfield = "avoidance.gain"\nvalues = [0.5, 1.0]\n'
    )
    rows = towfleet.sweep(spec)
    assert [r["run"] for r in rows] == [0, 1]
    assert all(r["status"] == "ok" for r in rows), rows
    assert [r["gain"] for r in rows] == [0.5, 1.0]
    assert towfleet.sweep(str(spec), runs=[1]) == rows[1:]
    spec.write_text(spec.read_text().replace("avoidance.gain", "avoidance.nothing"))
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.sweep(spec)
    assert e.value.field is not None and e.value.line is not None
