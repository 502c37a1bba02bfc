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


def test_skipping_the_tracks_changes_only_the_tracks():
    text = case3_text(duration=5.0)
    runs = []
    for on in (True, False):
        sim = towfleet.Simulation(text)
        sim.set_track_metrics(on)
        while not sim.finished:
            sim.step(100)
        runs.append(sim.finish())
    full, bare = runs
    assert np.array_equal(full["states"], bare["states"])
    assert "tracks_skipped" not in full["summary"] and bare["summary"]["tracks_skipped"] is True
    assert full["summary"]["max_comm_range_m"] > 0.0 and bare["summary"]["max_comm_range_m"] is None
    assert all(p > 0.0 for p in full["summary"]["path_length_m"])
    assert all(p is None for p in bare["summary"]["path_length_m"])

    def untracked(d):
        """The summary without the tracks (at any depth) and the wall time."""
        if isinstance(d, dict):
            skip = ("path_length_m", "stalled", "max_comm_range_m", "tracks_skipped", "wall_time_s")
            return {k: untracked(v) for k, v in d.items() if k not in skip}
        return [untracked(v) for v in d] if isinstance(d, list) else d

    assert untracked(full["summary"]) == untracked(bare["summary"])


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


SAFETY_TOLERANCE_M = 5e-3  # the tolerance: 5 mm inside a safety distance


def test_set_obstacle_moves_it_into_the_way():
    """Obstacle 1 (radius 0.4 m, safety distance 0.5 m) set ahead of the towfish at step 500
    is avoided: every vehicle keeps its safety distance to it where it now is (5 mm), and the
    summary's clearance is the one measured against it."""
    text = case3_text(duration=40.0)
    sim = towfleet.Simulation(text)
    safety = 0.5
    sim.step(500)
    x, y = sim.state()[0, :2]
    centre = [x + 1.2, y + 0.05]
    sim.set_obstacle(1, centre)
    assert sim.obstacle_centres()[1].tolist() == centre
    assert sim.obstacle_centres().shape == (2, 3 - 1)
    worst = np.inf
    while not sim.finished:
        sim.step()
        p = sim.state()[:, :2]
        d = np.hypot(*(p - np.array(centre)).T) - safety
        worst = min(worst, d.min())
    assert worst >= -SAFETY_TOLERANCE_M, worst
    assert worst < 0.5, "no vehicle came near the moved obstacle"
    out = sim.finish()
    assert out["summary"]["min_safety_margin_m"] <= worst
    assert out["summary"]["min_safety_margin_m"] >= -SAFETY_TOLERANCE_M
    assert out["summary"]["reached_target"] is True


def test_set_obstacle_where_it_is_changes_nothing_and_refuses_bad_values():
    text = case3_text(duration=10.0)
    plain, moved = towfleet.Simulation(text), towfleet.Simulation(text)
    plain.step(200)
    moved.step(200)
    moved.set_obstacle(0, moved.obstacle_centres()[0].tolist(), radius=0.4)
    plain.step(10**6)
    moved.step(10**6)
    assert np.array_equal(plain.state(), moved.state())
    with pytest.raises(IndexError):
        moved.set_obstacle(2, [1.0, 1.0])
    for centre, radius in (([float("nan"), 0.0], None), ([1.0, float("inf")], None),
                           ([20.0, 20.0], -1.0), ([20.0, 20.0], float("nan"))):
        with pytest.raises(towfleet.SimulationError):
            moved.set_obstacle(0, centre, radius)
    # Over a vehicle.
    x, y = moved.state()[0, :2]
    with pytest.raises(towfleet.SimulationError, match="inside its safety distance"):
        moved.set_obstacle(0, [x + 0.1, y])
    assert np.array_equal(moved.obstacle_centres(), plain.obstacle_centres())


def _gain_spec(tmp_path, values=(0.5, 1.0, 1.5), repetitions=4):
    spec = tmp_path / "gain.toml"
    spec.write_text(
        f'base = "{CASE3}"\nseed = 3\nrepetitions = {repetitions}\nchunk = 5\n'
        '[set.simulation]\nduration = 3.0\n'
        '[perturb]\nobstacle_centre = { distribution = "normal", sigma = 0.1 }\n'
        f'[[axes]]\nname = "gain"\nfield = "avoidance.gain"\nvalues = {list(values)}\n'
    )
    return spec


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return a == b


def test_sweep_on_threads_equals_one_thread(tmp_path):
    spec = _gain_spec(tmp_path)
    assert towfleet.sweep_runs(spec) == 12
    one = towfleet.sweep(spec, threads=1)
    assert [r["run"] for r in one] == list(range(12))
    assert towfleet.sweep(spec, threads=2) == one
    assert towfleet.sweep(spec) == one  # the machine's parallelism
    assert towfleet.sweep(spec, runs=[7, 2, 7], threads=2) == [one[7], one[2], one[7]]
    with pytest.raises(ValueError):
        towfleet.sweep(spec, threads=0)
    with pytest.raises(towfleet.ConfigError):
        towfleet.sweep(spec, runs=[12])


def test_sweep_into_a_folder_writes_what_the_command_line_writes(tmp_path):
    spec = _gain_spec(tmp_path)
    rows = towfleet.sweep(spec)
    out = tmp_path / "folder"
    back = towfleet.sweep(spec, threads=2, out=out, plots=False)
    for name in ("manifest.json", "spec.toml", "base.toml", "results.csv", "aggregate.csv"):
        assert (out / name).is_file(), name
    assert len(list((out / "chunks").glob("chunk-*.csv"))) == 3  # 12 runs, 5 per chunk
    assert len(back) == len(rows)
    for b, r in zip(back, rows):
        assert list(b) == list(r)
        for key in r:
            nonfinite = isinstance(r[key], float) and not np.isfinite(r[key])
            assert _same(b[key], r[key]) or (b[key] is None and nonfinite), key
    # Again into the same folder: every chunk is there, nothing runs, the rows are the same.
    before = (out / "results.csv").read_bytes()
    assert towfleet.sweep(spec, out=out, plots=False) == back
    assert (out / "results.csv").read_bytes() == before
    with pytest.raises(ValueError):
        towfleet.sweep(spec, runs=[0], out=out)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not a towfleet sweep folder"):
        towfleet.sweep(spec, out=other)
    if BIN.exists():
        cli = tmp_path / "cli"
        subprocess.run([str(BIN), "sweep", str(spec), "--out", str(cli), "--no-plots"],
                       check=True, capture_output=True)
        assert (cli / "results.csv").read_bytes() == before
        assert (cli / "aggregate.csv").read_bytes() == (out / "aggregate.csv").read_bytes()


def test_long_calls_release_the_gil(tmp_path):
    """While `step`, `run` and `sweep` run on another thread, this one keeps running Python."""
    import threading

    def endless(duration):  # Case 3 going on after the target: `duration` s of steps
        return case3_text(duration=duration).replace(
            "formed_threshold = 0.05  # m", "formed_threshold = 0.05  # m\nstop_at_target = false")

    spec = _gain_spec(tmp_path, values=(0.5, 1.0, 1.5, 2.0), repetitions=10)
    sim = towfleet.Simulation(endless(2000.0))  # 200,000 steps, about 0.4 s
    calls = [lambda: sim.step(10**6), lambda: towfleet.run(endless(600.0)),
             lambda: towfleet.sweep(spec, threads=1)]
    for call in calls:
        t = threading.Thread(target=call)
        count = 0
        t.start()
        while t.is_alive():
            count += 1
        t.join()
        assert count > 1000, count
    # The simulation was stepped on the other thread: it is usable on this one.
    assert sim.finished and sim.steps == 200_000 and sim.step() == 0
    assert sim.state().shape == (3, 6)


def test_parse_and_type_errors_name_their_key():
    bad = case3_text().replace("gain = 1.0               # 1/s\ntie", "gain = \"x\"\ntie")
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.run(bad)
    assert e.value.field == "avoidance.gain"
    bad = case3_text().replace("radius = 0.4             # m", "radius = 0.4.0")
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.check(bad)
    assert e.value.field == "obstacles[0].radius"
    assert e.value.line == bad.splitlines().index("radius = 0.4.0") + 1
    bad = case3_text().replace("speed = 1.0              # m/s,", "speeed = 1.0  # m/s,")
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.check(bad)
    assert e.value.field == "mission.speeed"


def test_sweep_spec_parse_errors_name_their_key(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text(f'base = "{CASE3}"\nseed = "one"\n')
    with pytest.raises(towfleet.ConfigError) as e:
        towfleet.sweep_runs(spec)
    assert e.value.field == "seed" and e.value.line == 2


def test_ctrl_c_stops_a_sweep():
    """A KeyboardInterrupt (here `_thread.interrupt_main`, as Ctrl-C) during a sweep stops it
    after the runs under way and is raised from `sweep`."""
    import signal

    # `interrupt_main` does nothing unless SIGINT has a Python handler: make it Python's
    # default (an earlier test's library may have replaced it), and restore it afterwards.
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _ctrl_c_stops_a_sweep(before)
    finally:
        signal.signal(signal.SIGINT, before)


def _ctrl_c_stops_a_sweep(before):
    import _thread
    import threading
    import time

    spec = ROOT / "python" / "tests" / "data" / "dask-sweep.toml"  # 200 runs, 0.25 s or more
    # The interrupt comes from a timer thread 0.1 s in. On a loaded machine that thread can be
    # scheduled only after the sweep has ended (once seen in CI: "DID NOT RAISE"); then the
    # premise failed, not the sweep: the interrupt is raised by the test's next bytecodes, and
    # the attempt is repeated. An interrupt that came during the sweep must be raised by it.
    for attempt in range(3):
        fired = []

        def interrupt():
            _thread.interrupt_main()
            fired.append(time.perf_counter())

        timer = threading.Timer(0.1, interrupt)
        start = time.perf_counter()
        timer.start()
        try:
            towfleet.sweep(spec, threads=1)
        except KeyboardInterrupt:
            timer.join()
            stopped = time.perf_counter() - start
            break
        ended = None  # None: interrupted at once, so after the sweep
        try:
            ended = time.perf_counter()
            timer.join()
            time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        timer.join()
        assert ended is None or fired[0] >= ended - 0.01, (
            f"attempt {attempt}: interrupted {fired[0] - start:.3f} s in, during the sweep "
            f"(it ended {ended - start:.3f} s in), and not raised by it; SIGINT's handler "
            f"before the test: {before!r}"
        )
    else:
        pytest.fail("in 3 attempts the timer fired only after the sweep had ended")
    start = time.perf_counter()
    whole = towfleet.sweep(spec, threads=1)
    assert len(whole) == 200
    whole_s = time.perf_counter() - start
    assert stopped < 0.8 * whole_s, f"stopped after {stopped:.2f} s, the whole takes {whole_s:.2f} s"
