"""Issue 16, item 4: questions the virtual engineer needs to reach the score that 50
comparisons reach with today's defaults, on a problem where the parameters matter.

Problem: MPC Q, ESC gain and amplitude, the lateral map's two thresholds; the oracle judges the
tuning manoeuvre and the first ``--duration`` seconds of the ESC cycles. For each seed the target
is the default run's best score after 50 comparisons; a variant "reaches" it at the first
question whose best is within ``tie`` of it. The default runs (the targets) are written once to
``--baseline`` and read from there afterwards. Usage::

    python benchmarks/time_halved.py --seeds 10 --baseline docs/data/time_halved_default.json \
        --variant candidates=3 --out docs/data/time_halved_candidates_3.json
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

PARAMS = ("controller.mpc.Q=1:1000", "controller.esc.normalised_gain=0.1:3:log",
          "controller.esc.amplitude=0.002:0.01:log", "controller.lateral.a_kappa=0:4",
          "controller.lateral.a_0=5:15")
SCENARIOS = ("paper-tuning-manoeuvre", "paper-esc-cycles")


def best_scores(seed: int, duration: float, **options) -> dict:
    """Best oracle score after each question of one oracle session, and the samples shown."""
    ps = parse_params(PARAMS)
    options.setdefault("iterations", 50)
    with tempfile.TemporaryDirectory() as tmp:
        with TuningSession.open(Path(tmp) / "s.sqlite", names=ps.names, lower=ps.lower,
                                upper=ps.upper, integer=ps.integer, log=ps.log, seed=seed,
                                scenario=SCENARIOS[0], extra_scenarios=SCENARIOS[1:],
                                duration=duration, **options) as s:
            run_oracle(s, get_oracle("engineer"))
            return {"scores": [float(v) for v in convergence(s)["score"]],
                    "samples": s.n_samples, "questions": s.spec.iterations}


def reached(scores: list[float], target: float, tie: float) -> int | None:
    """First question (1-based) whose best is within ``tie`` of ``target``."""
    for k, v in enumerate(scores, 1):
        if v <= target + tie:
            return k
    return None


def baseline(path: Path, seeds: int, duration: float) -> list[dict]:
    """Today's default runs per seed (read from ``path``, or run and written there)."""
    if path.exists():
        data = json.loads(path.read_text())
        if data["params"] != list(PARAMS) or data["duration"] != duration:
            raise SystemExit(f"{path}: made for another problem; remove it or pick another file")
        if len(data["seeds"]) >= seeds:
            return data["seeds"][:seeds]
    data = {"params": list(PARAMS), "scenarios": list(SCENARIOS), "duration": duration,
            "seeds": []}
    for seed in range(seeds):
        t0 = time.perf_counter()
        run = best_scores(seed, duration)
        data["seeds"].append({"seed": seed, **run, "seconds": time.perf_counter() - t0})
        print(json.dumps({"baseline seed": seed, "target": run["scores"][-1]}), flush=True)
        path.write_text(json.dumps(data, indent=1))
    return data["seeds"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=14.0)
    ap.add_argument("--baseline", type=Path, default=Path("time_halved_default.json"))
    ap.add_argument("--variant", action="append", default=[], help="SessionSpec option=value")
    ap.add_argument("--out", type=Path, default=Path("time_halved.json"))
    ap.add_argument("--second-exploration", type=float, default=None,
                    help="CGLISp.second_exploration for the variant (three-run questions)")
    a = ap.parse_args()
    if a.second_exploration is not None:
        from wheelslip.tune.cglisp import CGLISp

        CGLISp.second_exploration = a.second_exploration
    tie = get_oracle("engineer").tie
    base = baseline(a.baseline, a.seeds, a.duration)
    if not a.variant:
        return
    variant = {k: int(v) for k, v in (x.split("=") for x in a.variant)}
    out = {"params": PARAMS, "scenarios": SCENARIOS, "duration": a.duration, "variant": variant,
           "baseline": str(a.baseline), "tie": tie, "seeds": [],
           "second_exploration": a.second_exploration}
    for b in base:
        t0 = time.perf_counter()
        var = best_scores(b["seed"], a.duration, **variant)
        target = b["scores"][-1]
        row = {"seed": b["seed"], "target": target,
               "default_reaches": reached(b["scores"], target, tie),
               "variant_reaches": reached(var["scores"], target, tie),
               "variant_final": var["scores"][-1], "variant_questions": var["questions"],
               "variant_samples": var["samples"], "variant_scores": var["scores"],
               "seconds": time.perf_counter() - t0}
        out["seeds"].append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "variant_scores"}), flush=True)
        a.out.write_text(json.dumps(out, indent=1))
    r = [s["variant_reaches"] or 51 for s in out["seeds"]]
    d = [s["default_reaches"] or 51 for s in out["seeds"]]
    out["median"] = {"default": float(np.median(d)), "variant": float(np.median(r))}
    a.out.write_text(json.dumps(out, indent=1))
    print(json.dumps(out["median"]))


if __name__ == "__main__":
    main()
