"""One mpc-esc run with its metrics, as the ESC's closed-loop tests judge it."""

from __future__ import annotations

from typing import Any

from wheelslip.scenarios import get_scenario
from wheelslip.setup.config import load_config, scenario_config
from wheelslip.sim.metrics import compute_metrics
from wheelslip.sim.result import SimResult
from wheelslip.sim.runner import simulate

CYCLES = "paper-esc-cycles"
TUNING = "paper-tuning-manoeuvre"


def run_mpc_esc(scenario: str, overrides: dict, seed: int | None = None
                ) -> tuple[SimResult, dict[str, Any]]:
    """``scenario`` with ``mpc-esc`` on the default car with ``overrides`` (a config dict), and
    the run's metrics against the scenario's own road (the truth of the ESC metrics)."""
    cfg = load_config(overrides=overrides)
    res = simulate(scenario, controller="mpc-esc", config=cfg, seed=seed)
    return res, compute_metrics(res, scenario_config(cfg, get_scenario(scenario)))
