"""Sweep throughput on this machine (``wheelslip bench``): runs of the paper's tuning manoeuvre
per second on local worker processes."""

from __future__ import annotations

import time

from ..errors import SweepError
from .execute import local_workers, open_executor
from .runs import execute_run, plan_runs
from .spec import parse_sweep


def sweep_runs_per_s(workers: int | None = None, n_runs: int | None = None,
                     repeats: int = 2) -> float:
    """Runs of the full paper tuning manoeuvre (MPC+ESC, metrics included) per second on
    ``workers`` local processes (default: all cores), after every worker has warmed up; the best
    of ``repeats`` batches of ``n_runs`` (default 6 per worker); no store, no report."""
    n = local_workers(workers)
    n_runs = n_runs or 6 * n
    mus = [round(0.5 + 0.4 * i / (n_runs + n), 6) for i in range(n_runs + n)]
    spec = parse_sweep({
        "sweep": {"scenario": "paper-tuning-manoeuvre", "controllers": ["mpc-esc"]},
        "parameters": {"road.mu": {"values": mus}},
    }, source="bench")
    runs = plan_runs(spec)
    with open_executor(n) as (ex, _):
        list(ex.map(execute_run, runs[:n]))  # warm-up: one run per worker
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            rows = list(ex.map(execute_run, runs[n:]))
            best = min(best, time.perf_counter() - t0)
            bad = [r for r in rows if r["status"] != "ok"]
            if bad:
                raise SweepError(f"benchmark run failed: {bad[0]['error']}")
    return n_runs / best


def sweep_speedup(n_runs: int = 12) -> float:
    """Throughput on 2 worker processes divided by that on 1 (about 2 on an idle 2-core box)."""
    return sweep_runs_per_s(2, n_runs) / sweep_runs_per_s(1, n_runs)
