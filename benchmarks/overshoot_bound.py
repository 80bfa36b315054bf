"""Issue 10: the smallest slip overshoot after a friction drop that any causal controller can reach.

The plant is the default car in ``paper-braking-mu-drop`` (regenerative braking, road mu steps at
``t_drop``). The fixed-reference MPC runs until the first ECU sample that can see the drop; from
there, instead of any feedback law, an open-loop torque profile chosen with knowledge of the future
(the motor torque ``T1`` for ``d1`` seconds, then ``T2``) is commanded for 60 ms. The smallest peak
over that grid (``T1`` up to the motor's full drive torque, the most any law can command) is what
feedback can at best reach from the same sample through the same actuator path (transport delay,
motor lag, half shafts). Usage::

    python benchmarks/overshoot_bound.py            # default car
    python benchmarks/overshoot_bound.py --config my_car.toml

Prints every profile's peak overshoot in the first 50 ms after the drop (pp against the reference)
and the MPC's own peak over the same window. About 30 s.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from wheelslip.scenarios import get_scenario
from wheelslip.setup import make_controller
from wheelslip.setup.config import load_config, scenario_config
from wheelslip.signals import Command
from wheelslip.sim.runner import simulate

SCENARIO = "paper-braking-mu-drop"
WINDOW = 0.05  #: peak slip judged over this long after the drop (s)
HOLD = 0.06  #: the open-loop profile is held this long (s)


class _Override:
    """The MPC, with its command replaced by a torque profile from ``t1`` for ``HOLD`` seconds."""

    def __init__(self, inner, t1: float, profile: tuple[float, float, float]):
        self.inner, self.t1, (self.T1, self.d1, self.T2) = inner, t1, profile
        self.name = "mpc"

    def reset(self):
        return self.inner.reset()

    def step(self, m):
        c = self.inner.step(m)
        dt = m.t - self.t1 + 1e-9
        if 0.0 <= dt < self.d1:
            return Command(self.T1, c.active, c.kappa_ref)
        if self.d1 <= dt < HOLD:
            return Command(self.T2, c.active, c.kappa_ref)
        return c

    def __getattr__(self, name):
        return getattr(self.inner, name)


def peak_overshoot(res, t_drop: float) -> float:
    """Largest |rear slip| - |reference| within WINDOW after the drop (pp)."""
    w = (res.t >= t_drop) & (res.t < t_drop + WINDOW)
    k = np.maximum(np.abs(res["kappa_RL"][w]), np.abs(res["kappa_RR"][w]))
    return float((k - np.abs(res["kappa_ref"][w])).max() * 100.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=None, help="TOML configuration (default car if omitted)")
    args = ap.parse_args()
    cfg = load_config(args.config) if args.config else load_config()
    sc = get_scenario(SCENARIO)
    scfg = scenario_config(cfg, sc)
    t_drop = float(sc.road["time_steps"][0][0])
    ts = scfg.simulation.ts
    t1 = (np.floor(t_drop / ts + 1e-9) + 1) * ts  # first sample whose wheel speeds follow the drop
    dur = t_drop + 0.2
    mpc = simulate(sc, controller="mpc", config=cfg, duration=dur)
    print(f"{SCENARIO}: drop at {t_drop} s, first ECU sample after it {t1:.4f} s")
    print(f"MPC feedback: peak overshoot {peak_overshoot(mpc, t_drop):.2f} pp")
    t_max = scfg.vehicle.motor.torque_max
    settled = float(np.mean(mpc["motor_torque_cmd"][mpc.t > t_drop + 0.15]))
    best = None
    for T1, d1, T2 in itertools.product(
        [settled, 0.0, 0.5 * t_max, t_max], [ts, 2 * ts, 3 * ts], [settled, 0.7 * settled]
    ):
        ctrl = _Override(make_controller("mpc", scfg), t1, (T1, d1, T2))
        pk = peak_overshoot(simulate(sc, config=cfg, controller_obj=ctrl, duration=dur), t_drop)
        print(f"  T1 {T1:7.1f} N m for {d1 * 1e3:4.1f} ms, then {T2:7.1f} N m: {pk:.2f} pp")
        if best is None or pk < best[0]:
            best = (pk, T1, d1, T2)
    assert best is not None
    print(f"bound: {best[0]:.2f} pp (T1 {best[1]:.1f} N m for {best[2] * 1e3:.1f} ms, "
          f"then {best[3]:.1f} N m)")


if __name__ == "__main__":
    main()
