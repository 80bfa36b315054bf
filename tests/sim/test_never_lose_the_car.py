"""Never lose the car, on the full plant: each of its mechanisms against the paper's scheme.

The paper's scheme is `mpc-esc` with the additions off (wheelslip.setup.stacks.PAPER_SCHEME); each
case is one the paper's scheme (or no controller) loses and ours keeps.
"""

from __future__ import annotations

import numpy as np
import pytest

from wheelslip.control import make_controller
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config
from wheelslip.setup.stacks import PAPER_SCHEME
from wheelslip.sim.metrics import compute_metrics
from wheelslip.sim.runner import simulate
from wheelslip.tire.optimal import optimal_slip

TUNING = "paper-tuning-manoeuvre"


def _run(name: str, paper: bool = False, **overrides):
    data = dict(overrides)
    if paper:
        data["controller"] = PAPER_SCHEME
    cfg = load_config(overrides=data)
    res = simulate(TUNING, controller=name, config=cfg)
    return res, compute_metrics(res, cfg)


def test_friction_rise_after_a_drop():
    """Grip 1.0 -> 0.2 at 5 s -> 0.6 at 7 s: the paper's ESC runs to its 15 % bound and the car
    spins in the corner; ours holds the estimate through the transient."""
    road = {"time_steps": [[5.0, 0.2, 0.2], [7.0, 0.6, 0.6]]}
    _, paper = _run("mpc-esc", paper=True, road=road)
    tire = load_config().make_tire()
    peak = max(abs(float(optimal_slip(tire, 2500.0, mu=1.0, braking=b).kappa_paper))
               for b in (False, True))
    # from the paper's 3 % start and from the start derived from the tire (4.6 %, the optimum
    # on mu 0.6, which reaches the mu-1 optimum sooner and overshoots it more: 8.37 % against
    # 7.93 % measured, both at 4.4 s in the first braking event)
    for prior, over in ((0.03, 0.005), (None, 0.01)):
        esc = {} if prior is None else {"controller": {"esc": {"kappa_init": prior}}}
        res, ours = _run("mpc-esc", road=road, **esc)
        assert paper["lost_control"] and paper["spin"]
        assert not ours["lost_control"]
        assert ours["v_end_mps"] > 30.0
        assert ours["kappa_hat_at_bound_s"] == 0.0
        # it learns the optimum of grip 1.0 (7.3 % driving, 7.7 % braking), not beyond
        assert np.max(res["ctrl_kappa_hat"]) < peak + over


def test_twenty_ms_of_wheel_speed_delay():
    veh = {"sensors": {"wheel_speed_delay": 0.02}}
    _, paper = _run("mpc-esc", paper=True, vehicle=veh)
    _, ours = _run("mpc-esc", vehicle=veh)
    assert paper["lost_control"]
    assert not ours["lost_control"] and ours["v_end_mps"] > 30.0
    assert abs(ours["kappa_hat_final"] - ours["kappa_opt_true"]) < 0.01


class _AxBump:
    """The stack with a +3 m/s^2 bump (a kerb, a sensor spike) added to the measured a_x for
    0.2 s while the ESC adapts."""

    def __init__(self, ctrl, t0: float = 2.0, width: float = 0.2, size: float = 3.0) -> None:
        self.ctrl, self.t0, self.width, self.size = ctrl, t0, width, size
        self.name = ctrl.name

    def reset(self) -> None:
        self.ctrl.reset()

    def step(self, m):
        if self.t0 <= m.t < self.t0 + self.width:
            m.ax += self.size
        return self.ctrl.step(m)

    @property
    def diagnostics(self):
        return self.ctrl.diagnostics


@pytest.mark.parametrize("paper", [True, False])
def test_a_bump_in_ax_is_rejected(paper):
    """The paper's integrator jumps with the bump; ours rejects the samples (a_x far beyond its
    running RMS) and holds the estimate through the bump and the hold after it."""
    cfg = load_config(overrides={"controller": PAPER_SCHEME} if paper else None)
    ccfg = controller_config_for(cfg)
    base = simulate(TUNING, controller="mpc-esc", config=cfg, duration=3.0)
    bump = simulate(TUNING, controller_obj=_AxBump(make_controller("mpc-esc", ccfg)),
                    config=cfg, duration=3.0)
    if paper:  # the bump drives the estimate away from the run without it
        assert np.max(np.abs(bump["ctrl_kappa_hat"] - base["ctrl_kappa_hat"])) > 0.005
    else:  # held from the bump (2.0-2.2 s) through the hold that follows it
        w = (bump.t >= 2.0) & (bump.t < 2.2 + 0.9 * ccfg.esc.reject_hold)
        hat = bump["ctrl_kappa_hat"][w]
        assert np.all(bump["ctrl_esc_hold"][w] > 0)
        assert np.max(np.abs(hat - hat[0])) < 1e-3


def test_a_saturated_estimate_falls_back():
    """An estimator pushed to its bound (search range capped at 4 %, below the 4.4 % optimum)
    does not stick there: after bound_time it returns to kappa_init and searches again."""
    ctrl = {"esc": {"kappa_max": 0.04}}
    res, ours = _run("mpc-esc", controller=ctrl)
    paper_ctrl = {**PAPER_SCHEME, "esc": {**PAPER_SCHEME["esc"], **ctrl["esc"]}}
    _, paper = _run("mpc-esc", controller=paper_ctrl)
    assert paper["kappa_hat_at_bound_s"] > 3.0  # the paper's estimate sits at the bound
    assert ours["kappa_hat_at_bound_s"] < 0.5 * paper["kappa_hat_at_bound_s"]
    hat = res["ctrl_kappa_hat"]
    prior = controller_config_for(load_config(overrides={"controller": ctrl})).esc.kappa_init
    assert 0.01 < prior < 0.04  # derived from the tire, kept off the bounds of the range
    assert np.any(np.isclose(hat, prior / (1 + prior))) or np.any(np.isclose(hat, prior))


def test_stability_layer_keeps_the_car_when_grip_falls_mid_corner():
    """Friction 0.9 -> 0.3 at 8.5 s, in the corner: without control, and without the layer, the
    car spins; with it (torque cut on yaw rate and rear slip angle) every stack keeps it."""
    road = {"mu": 0.9, "time_steps": [[8.5, 0.3, 0.3], [10.5, 0.6, 0.6]]}
    _, none = _run("none", road=road)
    assert none["lost_control"]
    for name in ("mpc-esc", "mpc", "pid-smc", "pid"):
        res, m = _run(name, road=road)
        assert not m["lost_control"], name
        assert np.min(res["ctrl_stability_scale"]) == 0.0, name  # the layer cut the torque
    for name in ("mpc-esc", "pid-smc"):
        _, off = _run(name, road=road, controller={"stability": {"enabled": False}})
        assert off["lost_control"], name


def test_speed_estimator_keeps_the_car_when_the_front_wheels_lock():
    """Friction 0.35 from 7 s and hydraulic braking at 10 s: the front wheels lock, so the
    front-wheel speed collapses and the rear slip is misread; with the controller's speed
    estimator (a_x and the plausible wheels) every stack keeps the car."""
    road = {"mu": 0.6, "time_steps": [[5.0, 0.4, 0.4], [7.0, 0.35, 0.35]]}
    for name in ("mpc-esc", "mpc", "pid-smc", "pid"):
        res, m = _run(name, road=road)
        assert not m["lost_control"], name
        w = (res.t > 10.5) & (res.t < 12.0)
        assert np.max(np.abs(res["vx_est"][w] / res["vx"][w] - 1.0)) < 0.01, name
    _, off = _run("mpc", road=road, controller={"estimator": {"enabled": False}})
    assert off["lost_control"]
