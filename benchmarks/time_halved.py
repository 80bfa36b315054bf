"""Issue 16, item 4: comparisons the virtual engineer needs to reach the score that 50
comparisons reach with today's defaults, on a problem where the parameters matter.

Problem: MPC Q, ESC gain and amplitude, the lateral map's two thresholds; the oracle judges the
tuning manoeuvre and the first ``--duration`` seconds of the ESC cycles. For each seed the target
is the default run's best score after 50 comparisons; a variant "reaches" it at the first
comparison whose best is within ``tie`` of it. Usage::

    python benchmarks/time_halved.py --seeds 10 --variant n_initial=6 --out time_halved.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from wheelslip.tune.oracle import get_oracle, run_oracle
from wheelslip.tune.params import parse_params
from wheelslip.tune.session import TuningSession
from wheelslip.tune.session_plots import convergence

PARAMS = ("controller.mpc.Q=1:1000", "controller.esc.gain=10:300:log",
          "controller.esc.amplitude=0.002:0.01:log", "controller.lateral.a_kappa=0:4",
          "controller.lateral.a_0=5:15")
SCENARIOS = ("paper-tuning-manoeuvre", "paper-esc-cycles")


def best_scores(seed: int, duration: float, **options) -> list[float]:
    """Best oracle score after each comparison of one 50-comparison oracle session."""
    ps = parse_params(PARAMS)
    with tempfile.TemporaryDirectory() as tmp:
        with TuningSession.open(Path(tmp) / "s.sqlite", names=ps.names, lower=ps.lower,
                                upper=ps.upper, integer=ps.integer, log=ps.log, seed=seed,
                                scenario=SCENARIOS[0], extra_scenarios=SCENARIOS[1:],
                                duration=duration, iterations=50, **options) as s:
            run_oracle(s, get_oracle("engineer"))
            return [float(v) for v in convergence(s)["score"]]


def reached(scores: list[float], target: float, tie: float) -> int | None:
    """First comparison (1-based) whose best is within ``tie`` of ``target``."""
    for k, v in enumerate(scores, 1):
        if v <= target + tie:
            return k
    return None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=14.0)
    ap.add_argument("--variant", action="append", default=[], help="SessionSpec option=value")
    ap.add_argument("--out", type=Path, default=Path("time_halved.json"))
    a = ap.parse_args()
    tie = get_oracle("engineer").tie
    variant = {k: int(v) for k, v in (x.split("=") for x in a.variant)}
    out = {"params": PARAMS, "scenarios": SCENARIOS, "duration": a.duration, "variant": variant,
           "seeds": []}
    for seed in range(a.seeds):
        t0 = time.perf_counter()
        base = best_scores(seed, a.duration)
        var = best_scores(seed, a.duration, **variant) if variant else base
        row = {"seed": seed, "target": base[-1], "default_reaches": reached(base, base[-1], tie),
               "variant_reaches": reached(var, base[-1], tie), "variant_final": var[-1],
               "seconds": time.perf_counter() - t0}
        out["seeds"].append(row)
        print(json.dumps(row), flush=True)
        a.out.write_text(json.dumps(out, indent=1))
    r = [s["variant_reaches"] or 51 for s in out["seeds"]]
    d = [s["default_reaches"] or 51 for s in out["seeds"]]
    out["median"] = {"default": float(np.median(d)), "variant": float(np.median(r))}
    a.out.write_text(json.dumps(out, indent=1))
    print(json.dumps(out["median"]))


if __name__ == "__main__":
    main()
