"""The ECU's rolling radius follows the wheels' load and speed as the tire's does."""

from __future__ import annotations

import numpy as np
import pytest

import wheelslip as ws
from wheelslip.control.config import ControllerConfig
from wheelslip.control.speed import (
    RADIUS_CHANGE_MAX,
    RADIUS_SPEED,
    front_radius,
    rear_radius,
    speed_params,
)
from wheelslip.setup import default_config
from wheelslip.setup.derive import static_rear_wheel_load
from wheelslip.setup.resolve import controller_config_for
from wheelslip.sim.series import paper_kappa


def _params(cfg=None):
    cc = controller_config_for(cfg or default_config())
    return speed_params(cc.estimator, cc.model, cc.model.Ts), cc


def test_a_fixed_radius_without_the_load_model():
    """The package's plain ControllerConfig (no car) and the paper's ECU: one radius."""
    p = speed_params(ControllerConfig().estimator, ControllerConfig().model, 0.005)
    for ax, vx in ((0.0, 10.0), (8.0, 60.0), (-9.0, 5.0)):
        assert rear_radius(ax, vx, p) == front_radius(ax, vx, p) == p.radius


def test_the_loaded_axle_rolls_on_a_smaller_radius_as_the_tire_does():
    p, cc = _params()
    cfg = default_config()
    tire = cfg.make_tire()
    r0 = cc.model.wheel_radius
    # accelerating loads the rear and unloads the front; the tire's own radius says by how much
    fz = static_rear_wheel_load(cfg.vehicle)
    dfz = cc.model.load_per_ax * 5.0
    want = float(tire.effective_rolling_radius(fz + dfz, RADIUS_SPEED / r0)
                 / tire.effective_rolling_radius(fz, RADIUS_SPEED / r0))
    got = rear_radius(5.0, RADIUS_SPEED, p) / rear_radius(0.0, RADIUS_SPEED, p)
    assert got < 1.0 and got == pytest.approx(want, abs=2e-5)  # linear in the load
    assert front_radius(5.0, RADIUS_SPEED, p) > front_radius(0.0, RADIUS_SPEED, p)
    # an implausible a_x cannot move the radius by more than the clamp
    assert abs(rear_radius(1e6, RADIUS_SPEED, p) / p.radius - 1.0) == pytest.approx(
        RADIUS_CHANGE_MAX)


def test_the_ecus_slip_reads_the_tires_slip_closer_with_the_load_model():
    """In the cycles' drive phases the fixed radius over-reads the rear slip (the rear loaded,
    the front wheels that give the speed unloaded): measured 0.17 pp on average, 0.06 with the
    load model."""
    err = {}
    for on in (True, False):
        cfg = ws.load_config(overrides={"controller": {"model": {"load_radius": on}}})
        res = ws.simulate("paper-esc-cycles", controller="mpc-esc", config=cfg)
        drive = (res["ctrl_active"] > 0.5) & (res["kappa_ref"] > 0)
        k = 0.5 * (paper_kappa(res, "RL") + paper_kappa(res, "RR"))
        err[on] = 100 * float(np.mean((res["ctrl_kappa_est"] - k)[drive]))
    assert abs(err[True]) < 0.1 < err[False]
