"""Issue 9: where the acceleration peaks in the ECU's slip, against the tire's true optimal slip.

The ESC maximises the measured a_x over the slip the ECU computes from its wheel speeds (front
wheels as the vehicle speed, one fixed radius). This runs the first traction event of
``paper-esc-cycles`` with the fixed-reference MPC at a ladder of references and reports, per
reference, the slip the ECU measured, the true rear slip and the car's mean a_x at matched speeds,
then the reference at which a_x peaks and the truth (``sim.esc_truth.true_optimal_slip``). The gap
between the two is what any estimator working in the ECU's slip inherits. Usage::

    python benchmarks/esc_coordinates.py                      # default car
    python benchmarks/esc_coordinates.py --set tire.LKX=0.6   # dotted overrides, TOML values

About 15 s per reference on one core.
"""

from __future__ import annotations

import argparse
import tomllib

import numpy as np

from wheelslip.scenarios import get_scenario
from wheelslip.setup.config import load_config
from wheelslip.sim.esc_truth import true_optimal_slip
from wheelslip.sim.metrics import paper_kappa
from wheelslip.sim.runner import simulate

SCENARIO = "paper-esc-cycles"
T_END = 13.0  #: the first traction event ends at 13.3 s (s)
SPEEDS = np.arange(30.0, 58.0, 4.0)  #: matched speeds for a_x (m/s)


def _overrides(items: list[str]) -> dict:
    out: dict = {}
    for item in items:
        key, _, value = item.partition("=")
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = tomllib.loads(f"x = {value}")["x"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], help="dotted override, e.g. tire.LKX=0.6")
    ap.add_argument("--step", type=float, default=0.001, help="reference ladder step (-)")
    args = ap.parse_args()
    cfg = load_config(overrides=_overrides(args.set))
    sc = get_scenario(SCENARIO)
    base = simulate(sc, controller="mpc", config=cfg, duration=T_END)
    active = base["ctrl_active"] > 0.5
    truth = float(np.nanmedian(true_optimal_slip(base, cfg.make_tire(),
                                                 base["torque_request"] < 0)[active]))
    refs = truth + args.step * np.arange(-3, 6)
    ax_at = []
    print(f"{SCENARIO}, first traction event, 30-58 m/s; true optimum {100 * truth:.3f} %")
    for k in refs:
        over = _overrides(args.set + [f"controller.supervisor.kappa_fixed={k}"])
        res = simulate(sc, controller="mpc", config=load_config(overrides=over), duration=T_END)
        v = res["vx"]
        on = (res["ctrl_active"] > 0.5) & (v > SPEEDS[0] - 1) & (v < SPEEDS[-1] + 1)
        true_k = float(np.mean(0.5 * (paper_kappa(res, "RL") + paper_kappa(res, "RR"))[on]))
        ecu_k = float(np.mean(res["ctrl_kappa_est"][on]))
        ax_at.append([np.mean(res["ax"][(v > s - 1) & (v < s + 1) & on]) for s in SPEEDS])
        print(f"  reference {100 * k:.2f} %: ECU slip {100 * ecu_k:.3f} %, true slip "
              f"{100 * true_k:.3f} % (ECU - true {100 * (ecu_k - true_k):+.3f} pp), mean a_x "
              f"{np.mean(ax_at[-1]):.4f} m/s^2")
    peak = refs[np.argmax(np.mean(ax_at, axis=1))]
    print(f"a_x peaks at the reference {100 * peak:.2f} %: {100 * (peak - truth):+.2f} pp from "
          f"the true optimum (ladder step {100 * args.step:.2f} pp)")


if __name__ == "__main__":
    main()
