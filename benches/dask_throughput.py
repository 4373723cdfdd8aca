"""Throughput per core of a study on 2 Dask workers against one process (#27).

    python benches/dask_throughput.py [--trials 400] [--repeat 3]

Runs the same study (industrial6, chain and circle, two σ) three ways:
one process on one thread (`axcal.study(..., threads=1)`), and a Dask
LocalCluster of 2 worker processes × 1 thread (`executor=client.get_executor()`,
16 shards, `threads=1`), timing only the study call (the cluster is started
before). Prints trials per second per core for each and their ratio (the
issue asks ≥ 0.9), the best of `--repeat` runs each, and checks that the two
tables are byte-identical. On a shared, loaded machine the wall-clock
figures measure the load as much as axcal (two workers cannot have two
cores when others use them): the CPU time the work took (the process's for
the single run; the scheduler's client side plus both workers' for Dask,
from getrusage) is printed beside them, as trials per CPU-second, which
counts every overhead of the distributed run (pickling, scheduling, the
workers' Python) but not the machine's other load.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import axcal


def study_config(trials: int) -> dict:
    return {
        "seed": 5,
        "trials": trials,
        "estimators": ["circle", "chain"],
        "robot": "industrial6",
        "validation_poses": 10,
        "grid": {"sigma": [0.01, 0.04], "poses": [12]},
    }


def cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def best_of(repeat: int, run, cpu) -> tuple:
    """(best wall seconds, CPU seconds of that run, result)."""
    best, best_cpu, out = float("inf"), 0.0, None
    for _ in range(repeat):
        c0, t0 = cpu(), time.perf_counter()
        out = run()
        t, c = time.perf_counter() - t0, cpu() - c0
        if t < best:
            best, best_cpu = t, c
    return best, best_cpu, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=400, help="trials per grid point (2 grid points)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--shards", type=int, default=16)
    a = ap.parse_args()
    from dask.distributed import Client, LocalCluster

    cfg = study_config(a.trials)
    total = 2 * a.trials
    t1, c1, single = best_of(a.repeat, lambda: axcal.study(cfg, threads=1), cpu_seconds)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, Client(cluster) as client:
        ex = client.get_executor()
        axcal.study({**cfg, "trials": 10}, executor=ex, shards=2, threads=1)  # workers import axcal once
        cpu_all = lambda: cpu_seconds() + sum(client.run(cpu_seconds).values())  # noqa: E731
        t2, c2, dist = best_of(a.repeat, lambda: axcal.study(cfg, executor=ex, shards=a.shards, threads=1), cpu_all)
    assert dist.csv == single.csv, "the Dask table differs from the single-process one"
    per_core_1 = total / t1
    per_core_2 = total / t2 / 2
    load = os.getloadavg()
    print(f"{total} trials; load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores")
    print(f"one process, 1 thread:     {t1:7.2f} s  {per_core_1:8.1f} trials/s/core   {total / c1:8.1f} trials/CPU-s")
    print(f"2 Dask workers x 1 thread: {t2:7.2f} s  {per_core_2:8.1f} trials/s/core   {total / c2:8.1f} trials/CPU-s ({a.shards} shards)")
    print(f"ratio Dask / one process: per core (wall) {per_core_2 / per_core_1:.3f}, per CPU-second {c1 / c2:.3f}  (tables byte-identical)")


if __name__ == "__main__":
    main()
