"""A towfleet sweep on a dask.distributed cluster (issue 16; docs/python.md).

The runs of a sweep spec are split into batches of consecutive run indices, and each batch is
one task: ``towfleet.sweep(spec, runs=batch, threads=1)`` on a worker, one thread per task
(give the workers ``threads_per_worker=1`` and as many processes as cores). Every run is
deterministic (its seed is its index's, docs/sweeps.md), so the rows gathered back, in run
order, are those of ``towfleet.sweep(spec)`` and of ``towfleet sweep SPEC``'s results.csv,
field for field, whichever worker computed them.

    # on this machine: a LocalCluster of 2 worker processes
    python python/examples/dask_sweep.py python/tests/data/dask-sweep.toml --csv rows.csv
    # on a running cluster (towfleet installed on every worker, the spec and its base
    # scenario at the same path on every worker)
    python python/examples/dask_sweep.py /shared/spec.toml --scheduler tcp://host:8786

Requires ``dask[distributed]`` (the version .ci/run pins) beside towfleet.
"""

import argparse
import csv
import functools
import os
import sys
import time

import towfleet

#: Runs per task (default 25): a task costs a spec load on the worker (milliseconds) and a
#: round trip to the scheduler, so runs of a few milliseconds are batched.
DEFAULT_BATCH = 25


def batches(runs, size):
    """Consecutive run indices 0 .. runs-1, ``size`` per batch (the last may be shorter)."""
    if size < 1:
        raise ValueError("batch: at least 1 run")
    return [list(range(k, min(k + size, runs))) for k in range(0, runs, size)]


def run_sweep(client, spec, batch=DEFAULT_BATCH):
    """Runs every run of the sweep spec file ``spec`` on ``client``'s cluster; returns the
    rows (dicts keyed by results.csv's header) in run order."""
    spec = os.path.abspath(os.fspath(spec))
    runs = towfleet.sweep_runs(spec)
    # towfleet.sweep pickles by reference: the workers import their own towfleet.
    task = functools.partial(towfleet.sweep, spec, threads=1)
    futures = client.map(task, batches(runs, batch), pure=False)
    return [row for part in client.gather(futures) for row in part]


def write_csv(rows, path):
    """The rows as CSV (Python's formatting of the values; results.csv is Rust's)."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("spec", help="sweep spec file (TOML, docs/sweeps.md)")
    p.add_argument("--scheduler", help="a running scheduler's address (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (2)")
    p.add_argument("--batch", type=int, default=DEFAULT_BATCH, help="runs per task (25)")
    p.add_argument("--csv", help="write the rows to this CSV file")
    args = p.parse_args(argv)

    from dask.distributed import Client, LocalCluster

    start = time.perf_counter()
    if args.scheduler:
        with Client(args.scheduler) as client:
            rows = run_sweep(client, args.spec, args.batch)
    else:
        with LocalCluster(n_workers=args.workers, processes=True, threads_per_worker=1,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            rows = run_sweep(client, args.spec, args.batch)
    elapsed = time.perf_counter() - start
    ok = sum(r["status"] == "ok" for r in rows)
    success = sum(bool(r["success"]) for r in rows)
    print(f"{len(rows)} runs in {elapsed:.1f} s: {ok} ok, {success} successful")
    if args.csv:
        write_csv(rows, args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
