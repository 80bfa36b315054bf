"""Figures of the multi-motor example cars in closed loop (mpc-esc, default settings): per
motor the slip RMS error, the largest overshoot over its activations and the optimal-slip
estimate's largest event-end error from the third event on (against the optimum at that motor's
wheels' load and friction), the speed estimate's error, and in the split-friction launch the
lateral offset after 50 m. Prints a markdown table
(docs/controllers.md, "Cars with more than one motor"); slip RMS also above 3 m/s::

    python benchmarks/multi_motor.py [--json]

About half a minute on the 2-core machine."""

from __future__ import annotations

import json
import platform
import sys
import warnings
from pathlib import Path

import numpy as np

import wheelslip as ws
from wheelslip.setup.config import load_config
from wheelslip.sim.series import paper_kappa

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CARS = ("fs_4wd_car.toml", "gt_axle_car.toml")
MANOEUVRES = ("launch", "paper-tuning-manoeuvre", "paper-braking-mu-drop", "paper-esc-cycles",
              str(EXAMPLES / "manoeuvres" / "split_launch.toml"))
#: Speed below which the speed error is not counted (m/s): a slip ratio, and a relative speed
#: error, mean little at walking pace.
V_FLOOR = 3.0


def _rms_above(res, motor: str, v_min: float) -> float | None:
    """Slip RMS error of ``motor``'s wheels while it is active and the car above ``v_min``: at
    walking pace a slip ratio's error means little (0.1 m/s of slip speed is 17 % at 0.6 m/s;
    the one-motor cars' launch RMS is 2-4 pp over the whole run for that reason)."""
    act = (res[f"ctrl_{motor}_active"] > 0.5) & (res["vx"] > v_min)
    if not act.any():
        return None
    err = np.column_stack([paper_kappa(res, w) for w in res.meta["motors"][motor]])
    err = err - res[f"ctrl_{motor}_kappa_ref"][:, None]
    return float(np.sqrt(np.mean(err[act] ** 2)))


def figures(car: str, manoeuvre: str) -> dict:
    cfg = load_config(EXAMPLES / car)
    res = ws.simulate(manoeuvre, controller="mpc-esc", config=cfg)
    m = ws.compute_metrics(res, cfg)
    vx, ve, t = res["vx"], res["vx_est"], res.t
    use = (vx > V_FLOOR) & (t > t[0] + 0.5)
    out = {"car": car, "manoeuvre": Path(manoeuvre).stem, "lost": bool(m.get("lost_control")),
           "speed_error_pct": float(100 * np.max(np.abs(ve[use] - vx[use]) / vx[use]))
           if use.any() else None}
    for name in res.meta["motors"]:
        out[f"rms_{name}"] = m.get(f"slip_rms_error_{name}")
        out[f"rms_moving_{name}"] = _rms_above(res, name, V_FLOOR)
        out[f"over_{name}"] = m.get(f"overshoot_onset_pp_{name}")
        errs = m.get(f"esc_event_end_errors_{name}") or []
        out[f"esc_{name}"] = max(map(abs, errs[2:])) if len(errs) > 2 else None
    x, y = res["x"] - res["x"][0], res["y"] - res["y"][0]
    if manoeuvre.endswith("split_launch.toml") and x[-1] >= 50.0:
        i = int(np.searchsorted(x, 50.0))
        out["lateral_at_50m_m"] = float(np.max(np.abs(y[: i + 1])))
    return out


def main(as_json: bool) -> None:
    warnings.simplefilter("ignore")
    rows = [figures(c, sc) for c in CARS for sc in MANOEUVRES]
    if as_json:
        print(json.dumps({"machine": platform.node(), "rows": rows}, indent=1))
        return
    print(f"machine: {platform.node()} ({platform.processor() or platform.machine()})")
    print("| car | manoeuvre | slip RMS per motor (pp) | the same above 3 m/s | "
          "overshoot per motor (pp) | ESC error after two events per motor (pp) | "
          "speed error (%) | lateral at 50 m (m) | lost |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        names = [k[5:] for k in r if k.startswith("over_")]
        rms = " / ".join(f"{n} {100 * r['rms_' + n]:.2f}" if r["rms_" + n] is not None
                         else f"{n} -" for n in names)
        moving = " / ".join(f"{100 * r['rms_moving_' + n]:.2f}"
                            if r["rms_moving_" + n] is not None else "-" for n in names)
        over = " / ".join(f"{r['over_' + n]:.1f}" if r["over_" + n] is not None else "-"
                          for n in names)
        esc = " / ".join(f"{100 * r['esc_' + n]:.2f}" if r["esc_" + n] is not None else "-"
                         for n in names)
        spd = f"{r['speed_error_pct']:.2f}" if r["speed_error_pct"] is not None else "-"
        lat = f"{r['lateral_at_50m_m']:.2f}" if "lateral_at_50m_m" in r else "-"
        print(f"| {r['car']} | {r['manoeuvre']} | {rms} | {moving} | {over} | {esc} | {spd} | "
              f"{lat} | "
              f"{'yes' if r['lost'] else 'no'} |")


if __name__ == "__main__":
    main("--json" in sys.argv[1:])
