"""The issue's acceptance figures for one or more cars, default settings: every activation's
overshoot, slip RMS and peak, the ESC's event-end error from the 5th event, loss of control,
the launch's time to the reference and the stability layer in steady cornering.

    python benchmarks/any_car.py [CAR.toml ...] [--controller mpc-esc] [--json out.json]

No file: the default car. Prints one block per car.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import wheelslip as ws
from wheelslip.setup.config import scenario_config
from wheelslip.sim.metrics import compute_metrics

MANOEUVRES = ("paper-esc-cycles", "paper-tuning-manoeuvre", "paper-braking-mu-drop")


def launch_figures(cfg, controller: str) -> dict:
    """Time from the driver's first request until the mean rear slip first reaches 90 % of the
    reference under control, the torque then, and loss of control."""
    sc = ws.get_scenario("launch")
    res = ws.simulate(sc, controller=controller, config=cfg)
    m = compute_metrics(res, scenario_config(cfg, sc))
    out = {"lost": m["lost_control"],
           "slip_max_pct": 100 * max(m["kappa_max_RL"], m["kappa_max_RR"])}
    if controller == "none":
        return out
    active = res["ctrl_active"] > 0.5
    k = 0.5 * (res["kappa_RL"] + res["kappa_RR"])
    ref = res["kappa_ref"]
    asked = np.flatnonzero(res["torque_request"] > 0.0)
    if asked.size:
        a = asked[0]
        reached = np.flatnonzero((k[a:] >= 0.9 * ref[a:]) & active[a:])
        out["t_reach_s"] = float(reached[0] * res.dt) if reached.size else None
        out["torque_at_1s"] = float(res["motor_torque_cmd"][int(1.0 / res.dt)])
        out["slip_rms_pp"] = 100 * (m.get("slip_rms_error") or 0.0)
        out["overshoot_pp"] = m.get("overshoot_onset_pp")
    return out


def car_figures(path: str | None, controller: str) -> dict:
    cfg = ws.load_config(path or None)
    out: dict = {"car": path or "default"}
    for name in MANOEUVRES:
        sc = ws.get_scenario(name)
        res = ws.simulate(sc, controller=controller, config=cfg)
        m = compute_metrics(res, scenario_config(cfg, sc))
        out[name] = {
            "overshoot_onset_pp": m.get("overshoot_onset_pp"),
            "slip_peak_pp": m.get("slip_peak_pp"),
            "slip_rms_pp": 100 * (m.get("slip_rms_error") or 0.0),
            "esc_end_max_pp": (None if m.get("esc_event_end_error_max") is None
                               else 100 * m["esc_event_end_error_max"]),
            "kappa_hat_final": m.get("kappa_hat_final"),
            "kappa_opt_true": m.get("kappa_opt_true"),
            "lost": m["lost_control"],
            "stability_min": (float(np.min(res["ctrl_stability_scale"]))
                              if "ctrl_stability_scale" in res else None),
        }
    out["launch"] = launch_figures(cfg, controller)
    res = ws.simulate("step-steer", controller=controller, config=cfg)
    out["step-steer"] = {"stability_min": float(np.min(res["ctrl_stability_scale"]))
                         if "ctrl_stability_scale" in res else None}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("cars", nargs="*")
    ap.add_argument("--controller", default="mpc-esc")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = [car_figures(p, a.controller) for p in (a.cars or [""])]
    for r in rows:
        print(f"== {r['car']} [{a.controller}]")
        for k, v in r.items():
            if k == "car":
                continue
            print(f"  {k:24s} " + ", ".join(
                f"{kk}={vv:.3g}" if isinstance(vv, float) else f"{kk}={vv}"
                for kk, vv in v.items()))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
