"""The first run after installation, phase by phase: ``wheelslip simulate paper-esc-cycles
--controller mpc-esc`` with a fresh numba cache and a fresh C-controller cache (a new temporary
``NUMBA_CACHE_DIR`` and ``WHEELSLIP_CACHE_DIR`` per run), in a child process.

Phases (wall seconds, in the order the CLI meets them): ``import`` (the modules the CLI's simulate
imports), ``plant`` (build the plant and reset it: compiles or loads the right-hand side and the
RK4), ``c_build`` (generate and compile the C controller), ``loop`` (``simulate``: compiles or loads
the closed loop and runs 100 s), ``metrics`` (the first ``compute_metrics``: the tire-array kernel
of the ESC truth), ``save`` (``save_run`` with the plots). ``--warm`` runs a second child on the
same caches (the cached figures). Usage::

    python benchmarks/cold_start.py [--runs 3] [--warm]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, sys, time
t = {}
t0 = time.perf_counter()
from wheelslip.scenarios import get_scenario
from wheelslip.sim import c_controller
from wheelslip.setup.config import load_config
from wheelslip.sim.metrics import compute_metrics, summary_line
from wheelslip.setup import resolve
from wheelslip.sim.runner import build_plant, simulate
from wheelslip.save import save_run
t1 = time.perf_counter(); t["import"] = t1 - t0
cfg = load_config()
sc = get_scenario("paper-esc-cycles")
setup = resolve(cfg, sc, "mpc-esc")
plant = build_plant(setup)
plant.reset(vx0=sc.vx0, seed=0)
t2 = time.perf_counter(); t["plant"] = t2 - t1
c_controller.cached_controller(setup.params)
t3 = time.perf_counter(); t["c_build"] = t3 - t2
res = simulate(sc, controller="mpc-esc", config=cfg)
t4 = time.perf_counter(); t["loop"] = t4 - t3
assert res.meta["loop"].startswith("compiled"), res.meta["loop"]
m = compute_metrics(res, cfg)
t5 = time.perf_counter(); t["metrics"] = t5 - t4
save_run(res, cfg, sys.argv[1], plots=True)
t6 = time.perf_counter(); t["save"] = t6 - t5
t["in_process"] = t6 - t0
print(json.dumps(t))
"""


def one_run(cache: str, out: str) -> dict[str, float]:
    """Phase times of one child process on the caches under ``cache``; ``total`` includes the
    interpreter's start."""
    env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(cache, "numba"),
               WHEELSLIP_CACHE_DIR=os.path.join(cache, "ws"))
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", CHILD, out], env=env, capture_output=True,
                       text=True, check=True)
    total = time.perf_counter() - t0
    t = json.loads(p.stdout.strip().splitlines()[-1])
    t["total"] = total
    return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--warm", action="store_true", help="also a second run on the same caches")
    a = ap.parse_args()
    rows: dict[str, list[dict[str, float]]] = {"cold": [], "warm": []}
    for _ in range(a.runs):
        with tempfile.TemporaryDirectory(prefix="wheelslip-cold-") as d:
            rows["cold"].append(one_run(d, os.path.join(d, "out")))
            print("cold", json.dumps({k: round(v, 2) for k, v in rows["cold"][-1].items()}),
                  flush=True)
            if a.warm:
                rows["warm"].append(one_run(d, os.path.join(d, "out")))
                print("warm", json.dumps({k: round(v, 2) for k, v in rows["warm"][-1].items()}),
                      flush=True)
    for kind, rs in rows.items():
        if rs:
            med = {k: round(statistics.median(r[k] for r in rs), 2) for k in rs[0]}
            print(f"{kind} median of {len(rs)}:", json.dumps(med))


if __name__ == "__main__":
    main()
