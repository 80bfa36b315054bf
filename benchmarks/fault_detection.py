"""Sensor fault detection, measured: every fault kind of docs/faults.md on every channel, with its
onset during a launch, a regenerative braking and a corner; and the false-alarm check (every
example car through every built-in scenario, plus split friction and locking fronts, with sensor
noise: fault_code must stay 0).

    PYTHONPATH=src python benchmarks/fault_detection.py detect [--json out.json]
    PYTHONPATH=src python benchmarks/fault_detection.py false-alarms [--json out.json]
    PYTHONPATH=src python benchmarks/fault_detection.py markdown --json out.json  # docs' table

The faults are injected here, in the Python loop, by editing the Measurement the controller sees
(:class:`Injected`); the plant is not touched. Detection time: from the onset, or for a fault
that only shows once the car does something (a steering sensor stuck before the driver steers),
from then (``observable``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

import numpy as np

import wheelslip as ws
from wheelslip.control.diagnosis import fault_names
from wheelslip.setup import load_config
from wheelslip.sim.metrics import compute_metrics

WHEELS = ("FL", "FR", "RL", "RR")
CARS = {"default": None, "gt_car": "examples/gt_car.toml", "fs_car": "examples/fs_car.toml",
        "light_car": "examples/light_car.toml", "heavy_car": "examples/heavy_car.toml"}


@dataclasses.dataclass
class SensorFault:
    """One fault: ``channel`` ("FL".."RR", "ax", "ay", "yaw", "steer"), ``kind`` ("stuck",
    "zero", "gain", "sign", "noise", "offset"), from ``t0`` (s) on, ``value`` (the gain's
    share low, the offset, the noise's standard deviation)."""

    channel: str
    kind: str
    t0: float
    value: float = 0.0
    seed: int = 1


class Injected:
    """A controller that sees the measurement with ``fault`` applied (the controller
    interface: ``reset``, ``step``, ``diagnostics``)."""

    def __init__(self, ctrl: Any, fault: SensorFault, radius: float) -> None:
        self.ctrl, self.fault, self.radius = ctrl, fault, radius
        self.name = getattr(ctrl, "name", "injected")
        self.reset()

    def reset(self) -> None:
        self.ctrl.reset()
        self.held: float | None = None
        self.rng = np.random.default_rng(self.fault.seed)

    def _apply(self, x: float) -> float:
        f = self.fault
        if f.kind == "stuck":
            if self.held is None:
                self.held = x
            return self.held
        if f.kind == "zero":
            return 0.0
        if f.kind == "gain":
            return x * (1.0 - f.value)
        if f.kind == "sign":
            return -x
        if f.kind == "noise":
            return x + f.value * float(self.rng.standard_normal())
        if f.kind == "offset":
            return x + f.value
        raise ValueError(f"fault kind {f.kind!r}")

    def step(self, m):
        f = self.fault
        if m.t + 1e-9 >= f.t0:
            w = np.array(m.wheel_speed, dtype=float)
            m = dataclasses.replace(m, wheel_speed=w)
            if f.channel in WHEELS:
                i = WHEELS.index(f.channel)
                w[i] = self._apply(w[i])
                if i < 2:
                    m.vx_est = 0.5 * (w[0] + w[1]) * self.radius
            elif f.channel == "ax":
                m.ax = self._apply(m.ax)
            elif f.channel == "ay":
                m.ay = self._apply(m.ay)
            elif f.channel == "yaw":
                m.yaw_rate = self._apply(m.yaw_rate)
            elif f.channel == "steer":
                m.steering = self._apply(m.steering)
        return self.ctrl.step(m)

    @property
    def diagnostics(self):
        return self.ctrl.diagnostics


def run_fault(scenario: str, fault: SensorFault | None, config=None, controller="mpc-esc",
              seed: int = 3, duration: float | None = None):
    """The closed loop with ``fault`` injected (None: none); returns the SimResult."""
    cfg = config if config is not None else load_config()
    from wheelslip.setup.resolve import resolve

    setup = resolve(cfg, ws.get_scenario(scenario))
    ctrl = ws.make_controller(controller, setup.controller)
    if fault is not None:
        ctrl = Injected(ctrl, fault, cfg.vehicle.sensors.wheel_radius)
    return ws.simulate(scenario, controller_obj=ctrl, config=cfg, seed=seed, duration=duration)


def detection(res, t0: float) -> tuple[float | None, int]:
    """(seconds from ``t0`` to the first sample with a fault bit, the code at the end)."""
    code = res.channels["ctrl_fault_code"]
    hit = np.nonzero(code != 0)[0]
    if hit.size == 0:
        return None, 0
    return float(res.t[hit[0]] - t0), int(code[-1])


#: (situation, scenario, onset (s), duration (s)): a launch, a regenerative braking at the
#: limit, a steady corner.
SITUATIONS = (
    ("launch", "launch", 2.0, 4.0),
    ("braking", "paper-braking-mu-drop", 2.0, 4.0),
    ("corner", "step-steer", 2.5, 4.5),
    ("turn-in", "paper-tuning-manoeuvre", 7.5, 10.5),
)
#: (channel, kind, value) of every injected fault.
FAULT_LIST = tuple(
    [(w, k, v) for w in WHEELS for k, v in (("stuck", 0.0), ("zero", 0.0), ("gain", 0.03),
                                          ("sign", 0.0), ("noise", 15.0), ("noise", 5.0),
                                          ("noise", 3.0))]
    + [("ax", "offset", 2.0), ("ax", "offset", -2.0), ("ay", "offset", 2.0),
       ("yaw", "offset", 0.1), ("yaw", "stuck", 0.0), ("yaw", "zero", 0.0), ("yaw", "sign", 0.0),
       ("steer", "stuck", 0.0), ("steer", "zero", 0.0)]
)


def observable(res, f: SensorFault) -> float:
    """When the fault first makes a difference the checks can see (s): a stuck value once the
    truth has left it by the check's tolerance, a yaw-rate or steering fault once the car
    turns; the onset for the others."""
    d = ws.make_controller("mpc-esc").config.diagnosis
    k0 = int(round(f.t0 / (res.t[1] - res.t[0])))
    t, yaw = res.t[k0:], res.channels["yaw_rate"][k0:]
    if f.channel in WHEELS and f.kind == "stuck":
        moved = np.abs(res.channels["vx"][k0:] - res.channels["vx"][k0]) > d.stuck_speed_change
    elif f.channel == "yaw" and f.kind == "stuck":
        moved = np.abs(yaw - yaw[0]) > d.yaw_rate_tolerance
    elif f.channel == "yaw" and f.kind in ("zero", "sign"):
        moved = np.abs(yaw) * (2.0 if f.kind == "sign" else 1.0) > d.yaw_rate_tolerance
    elif f.channel == "steer":
        moved = np.abs(yaw) > d.steering_yaw_rate_min
    elif f.channel in WHEELS and f.kind == "gain":  # beyond the low-wheel check's tolerance
        vx = res.channels["vx"][k0:]
        moved = (f.value - d.ratio_tolerance) * vx > d.speed_tolerance
    else:
        return f.t0
    hit = np.nonzero(moved)[0]
    return float(t[hit[0]]) if hit.size else float("inf")


def detect_table(situations=SITUATIONS, faults=FAULT_LIST) -> list[dict[str, Any]]:
    rows = []
    for name, scen, t0, dur in situations:
        for ch, kind, val in faults:
            f = SensorFault(ch, kind, t0, val)
            res = run_fault(scen, f, duration=dur)
            dt, code = detection(res, t0)
            t_obs = observable(res, f)
            m = compute_metrics(res)
            dto = None if dt is None or not np.isfinite(t_obs) else dt + t0 - t_obs
            rows.append({"situation": name, "channel": ch, "kind": kind, "value": val,
                         "detected_s": dt, "observable_t": t_obs, "from_observable_s": dto,
                         "code": code, "names": fault_names(code),
                         "lost_control": bool(m.get("lost_control"))})
            print(f"{name:8s} {ch:5s} {kind:6s} {val:6g}  "
                  f"{'-' if dt is None else f'{dt:.3f} s':>8s} "
                  f"{'-' if dto is None else f'{dto:.3f} s':>8s} (obs {t_obs:.3f})  {code:6d} "
                  f"{','.join(fault_names(code)):40s} lost={m.get('lost_control')}", flush=True)
    return rows


#: Road variants beyond the built-in scenarios: split friction in a braking and in the
#: tuning manoeuvre's corner, and a hard hydraulic stop that locks the fronts.
ROADS = {
    "split-braking": ("paper-braking-mu-drop",
                      {"road": {"mu": 0.6, "time_steps": [[3.0, 0.8, 0.2]]}}),
    "split-corner": ("paper-tuning-manoeuvre",
                     {"road": {"mu": 0.6, "time_steps": [[5.0, 0.8, 0.2], [7.0, 0.2, 0.8],
                                              [9.0, 0.6, 0.6]]}}),
    "low-grip": ("paper-tuning-manoeuvre", {"road": {"mu": 0.6, "time_steps": [[1.0, 0.3, 0.3]]}}),
    "drop-0.1": ("paper-tuning-manoeuvre", {"road": {"mu": 0.6, "time_steps": [[5.0, 0.1, 0.1],
                                                                    [7.0, 1.0, 1.0]]}}),
}


def false_alarms(cars=CARS, controllers=("mpc-esc", "pid-smc", "mpc", "pid"),
                 noise: float = 0.05) -> list[dict[str, Any]]:
    """fault_code over every car x built-in scenario x controller (and ROADS), with wheel
    noise ``noise`` rad/s."""
    from wheelslip.config import deep_merge
    from wheelslip.setup.config import Config

    rows = []
    from wheelslip.scenarios.registry import list_scenarios

    scenarios = [s.name for s in list_scenarios()]
    runs = [(s, s, {}) for s in scenarios] + [(k, s, ch) for k, (s, ch) in ROADS.items()]
    for car, path in cars.items():
        base = load_config(path) if path else load_config()
        for label, scen, change in runs:
            data = deep_merge(base.model_dump(exclude_unset=True),
                              {"vehicle": {"sensors": {"wheel_speed_noise": noise}}, **change})
            cfg = Config.model_validate(data)
            for c in controllers:
                res = ws.simulate(scen, controller=c, config=cfg, seed=5)
                code = int(np.max(res.channels["ctrl_fault_code"]))
                first = np.nonzero(res.channels["ctrl_fault_code"])[0]
                rows.append({"car": car, "run": label, "controller": c, "code": code,
                             "names": fault_names(code),
                             "t": float(res.t[first[0]]) if first.size else None})
                print(f"{car:10s} {label:24s} {c:8s} {code:6d} {','.join(fault_names(code))}"
                      f" {rows[-1]['t']}", flush=True)
    return rows


#: The degraded mode a channel's bit starts (docs/faults.md).
DEGRADED = {"ax": "a_x corrected, ESC frozen", "ay": "ESC frozen, cap", "yaw": "cap",
            "steer": "cap"}


def _cell(r: dict[str, Any]) -> str:
    """A detection time (s) from when the fault shows, and from its onset in parentheses when
    that is earlier; ``-`` when not named."""
    if r["detected_s"] is None:
        return "-"
    if r["from_observable_s"] is None or r["observable_t"] <= SITUATION_T0[r["situation"]]:
        return f"{r['detected_s']:.3f}"
    return f"{r['from_observable_s']:.3f} ({r['detected_s']:.2f})"


SITUATION_T0 = {name: t0 for name, _, t0, _ in SITUATIONS}


def detect_markdown(rows: list[dict[str, Any]]) -> str:
    """docs/faults.md's table of :func:`detect_table`'s rows: a fault per line, a situation per
    column, the kind bits named and the degraded mode."""
    from wheelslip.control.diagnosis import FAULT_CHANNELS

    names = [s[0] for s in SITUATIONS]
    faults: dict[tuple[str, str, float], dict[str, dict[str, Any]]] = {}
    for r in rows:
        faults.setdefault((r["channel"], r["kind"], r["value"]), {})[r["situation"]] = r
    label = {"stuck": "stuck", "zero": "0", "sign": "sign flip"}
    out = ["| channel | fault | " + " | ".join(names) + " | named | degraded mode |",
           "|---|---|" + "---|" * len(names) + "---|---|"]
    for (ch, kind, val), by in faults.items():
        if kind == "gain":
            what = f"{val:g} low (gain)"
        elif kind == "noise":
            what = f"noise burst {val:g} rad/s"
        elif kind == "offset":
            unit = "rad/s" if ch == "yaw" else "m/s^2"
            what = f"offset {val:+g} {unit}"
        else:
            what = label[kind]
        kinds = sorted({n for r in by.values() for n in fault_names(r["code"] & ~FAULT_CHANNELS)})
        named = sorted({n for r in by.values() for n in fault_names(r["code"] & FAULT_CHANNELS)})
        shown = ", ".join(f"`{n}`" for n in (kinds or named))
        out.append(f"| {ch} | {what} | " + " | ".join(_cell(by[n]) if n in by else "-"
                                                      for n in names)
                   + f" | {shown} | {DEGRADED.get(ch, 'wheel replaced')} |")
    return "\n".join(out) + "\n"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("detect", "false-alarms", "markdown"))
    ap.add_argument("--json", help="write the rows (detect, false-alarms); read them (markdown)")
    a = ap.parse_args(argv)
    if a.what == "markdown":
        with open(a.json) as fh:
            print(detect_markdown(json.load(fh)), end="")
        return 0
    rows = detect_table() if a.what == "detect" else false_alarms()
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    if a.what == "false-alarms":
        bad = [r for r in rows if r["code"]]
        print(f"false alarms: {len(bad)} of {len(rows)} runs")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
