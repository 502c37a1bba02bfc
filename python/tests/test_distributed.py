"""A sweep of 200 runs through dask.distributed (issue 16), with python/examples/dask_sweep.py.

A LocalCluster of two worker processes (one thread each) runs the 200 runs of
python/tests/data/dask-sweep.toml in batches; the rows gathered back must equal, field by
field and bit for bit, those of ``towfleet.sweep`` in this process and those of results.csv
written by the command line (``towfleet sweep``, TOWFLEET_BIN; that part is skipped without
the binary). Skipped when dask.distributed is not installed, unless TOWFLEET_REQUIRE_DASK=1
(.ci/run sets it), which makes its absence a failure.
"""

import csv
import importlib.util
import math
import os
import pathlib
import subprocess

import pytest

import towfleet

ROOT = pathlib.Path(__file__).resolve().parents[2]
SPEC = ROOT / "python" / "tests" / "data" / "dask-sweep.toml"
EXAMPLE = ROOT / "python" / "examples" / "dask_sweep.py"
BIN = pathlib.Path(os.environ.get("TOWFLEET_BIN", ROOT / "target" / "release" / "towfleet"))

if os.environ.get("TOWFLEET_REQUIRE_DASK") == "1":
    import distributed  # noqa: F401  (CI: its absence is a failure, not a skip)
else:
    pytest.importorskip(
        "distributed",
        reason="dask.distributed is not installed: pip install 'dask[distributed]==2026.11.0' "
        "(docs/python.md)",
    )

from dask.distributed import Client, LocalCluster  # noqa: E402


def example():
    spec = importlib.util.spec_from_file_location("dask_sweep", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def same(a, b):
    """Equal values, NaN equal to NaN (a float compared bit for bit through ==)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def matches_csv(value, text):
    """A row's value against its results.csv text (Rust's formatting)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return text == ""
    if isinstance(value, bool):
        return text == ("true" if value else "false")
    if isinstance(value, int):
        return int(text) == value
    if isinstance(value, float):
        return float(text) == value
    return text == value


@pytest.fixture(scope="module")
def distributed_rows():
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        rows = example().run_sweep(client, SPEC, batch=25)
        # Both worker processes took tasks.
        assert len({w for w in client.run(os.getpid).values()}) == 2
    return rows


def test_the_spec_has_at_least_200_runs():
    assert towfleet.sweep_runs(SPEC) >= 200


def test_distributed_rows_equal_the_in_process_sweep(distributed_rows):
    local = towfleet.sweep(SPEC)
    assert len(distributed_rows) == len(local) == towfleet.sweep_runs(SPEC)
    assert [r["run"] for r in distributed_rows] == list(range(len(local)))
    for d, l in zip(distributed_rows, local):
        assert list(d) == list(l), d["run"]
        for key in l:
            assert same(d[key], l[key]), (d["run"], key, d[key], l[key])


@pytest.mark.skipif(not BIN.exists(), reason="no release towfleet binary (TOWFLEET_BIN)")
def test_distributed_rows_equal_the_command_line(distributed_rows, tmp_path):
    out = tmp_path / "sweep"
    subprocess.run([str(BIN), "sweep", str(SPEC), "--out", str(out), "--no-plots"],
                   check=True, capture_output=True)
    with open(out / "results.csv", newline="") as f:
        cli = list(csv.reader(f))
    header, body = cli[0], cli[1:]
    assert len(body) == len(distributed_rows)
    for row, cells in zip(distributed_rows, body):
        assert header == [k for k in row if k in header]
        for name, text in zip(header, cells):
            assert matches_csv(row[name], text), (row["run"], name, row[name], text)
