"""Robustness sweeps: one scenario, several controllers, thousands of conditions.

``load_sweep(path)`` reads and validates a sweep TOML file (:mod:`.spec`), ``plan_runs(spec)``
resolves every keyed run (:mod:`.runs`), ``run_sweep(spec, out)`` runs the missing ones on a
process pool or a Dask cluster and stores each as it finishes (:mod:`.execute`, :mod:`.store`),
and ``write_report(spec, out)`` writes ``report.md`` and plots (:mod:`.report`).
"""

from .execute import SweepStats, find_run, open_executor, run_sweep
from .faults import DropoutDriver, FaultsConfig
from .report import write_report
from .runs import Run, execute_run, plan_runs, simulate_run, write_run_config
from .spec import SweepSpec, load_sweep, parse_sweep
from .store import RunStore
from .throughput import sweep_runs_per_s

__all__ = [
    "DropoutDriver",
    "FaultsConfig",
    "Run",
    "RunStore",
    "SweepSpec",
    "SweepStats",
    "execute_run",
    "find_run",
    "load_sweep",
    "open_executor",
    "parse_sweep",
    "plan_runs",
    "run_sweep",
    "simulate_run",
    "sweep_runs_per_s",
    "write_report",
    "write_run_config",
]
