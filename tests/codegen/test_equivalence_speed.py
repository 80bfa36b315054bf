"""The speed estimator's all-wheel-driven mode and the ground-speed sensor in the C double build:
bit for bit the Python stack's, step by step on synthetic four-wheel data and in closed loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wheelslip.control import make_controller
from wheelslip.control.config import ControllerConfig
from wheelslip.scenarios import get_scenario
from wheelslip.setup import controller_config_for
from wheelslip.setup.config import load_config, scenario_config
from wheelslip.signals import Measurement
from wheelslip.sim.runner import simulate

AWD = {"estimator": {"driven_wheels": "all"}}
GROUND = {"estimator": {"driven_wheels": "all", "ground_speed": True, "ground_speed_noise": 0.03,
                        "ground_speed_delay": 0.01}}


def synthetic(n: int = 1200, seed: int = 4) -> list[Measurement]:
    """A coast, a launch with every wheel slipping 5..15 %, a coast, regen and hydraulic braking
    with every wheel slipping, a few locked samples; the ground speed lost every 7th sample."""
    rng = np.random.default_rng(seed)
    r = 0.325
    out, v = [], 8.0
    for k in range(n):
        phase = (k // 200) % 6
        a = {0: 0.0, 1: 6.0, 2: 0.0, 3: -8.0, 4: -9.0, 5: 0.0}[phase]
        v = max(3.0, v + 0.005 * a)
        sign = 1.0 if a > 0 else (-1.0 if a < 0 else 0.0)
        slip = 0.05 + 0.1 * rng.random(4)
        w = v * (1.0 + sign * slip) / r + rng.normal(0.0, 0.02, 4)
        if phase == 4 and k % 50 < 3:
            w[2:] = 0.0  # the rear wheels lock for a moment
        out.append(Measurement(
            t=0.005 * k, wheel_speed=w, vx_est=r * 0.5 * (w[0] + w[1]),
            ax=a + rng.normal(0.0, 0.05), ay=rng.normal(0.0, 0.2), yaw_rate=0.0,
            torque_request=300.0 if a > 0 else (-250.0 if phase == 3 else 0.0),
            brake_pedal=0.4 if phase == 4 else 0.0, steering=0.0,
            ground_speed=math.nan if k % 7 == 0 else v + rng.normal(0.0, 0.03)))
    return out


@pytest.mark.parametrize("name", ["mpc-esc", "pid-smc"])
@pytest.mark.parametrize("changes", [AWD, GROUND], ids=["all-wheels", "ground-speed"])
def test_double_steps_equal_python_on_four_slipping_wheels(c_controller, name, changes):
    cfg = ControllerConfig.model_validate(changes)
    c = c_controller(name, cfg)
    py = make_controller(name, cfg)
    c.reset()
    py.reset()
    moved = 0.0
    for m in synthetic():
        a, b = py.step(m), c.step(m)
        assert b.motor_torque == a.motor_torque and b.active == a.active
        dp, dc = py.diagnostics, c.diagnostics
        assert dc["vx_est"] == dp["vx_est"] and dc["vx_var"] == dp["vx_var"]
        moved = max(moved, abs(dp["vx_est"] - m.vx_est))
    assert moved > 0.5  # the estimate is not the slipping front wheels'


@pytest.mark.parametrize("scenario", ["launch", "paper-braking-mu-drop"])
@pytest.mark.parametrize("changes", [AWD, GROUND], ids=["all-wheels", "ground-speed"])
def test_double_closed_loop_equals_python(c_controller, scenario, changes):
    """In the closed loop (the car with a ground-speed sensor for GROUND: the Python loop then
    runs both): every channel bit-identical."""
    over = {"controller": changes}
    if changes is GROUND:
        over["vehicle"] = {"sensors": {"ground_speed": True, "ground_speed_noise": 0.03,
                                       "ground_speed_delay": 0.01}}
    cfg = load_config(overrides=over)
    py = simulate(scenario, controller="mpc-esc", config=cfg, backend="python")
    c = c_controller("mpc-esc", controller_config_for(scenario_config(cfg, get_scenario(scenario))))
    res = simulate(scenario, controller_obj=c, config=cfg)
    assert set(res.channels) == set(py.channels)
    assert ("meas_ground_speed" in py.channels) == (changes is GROUND)
    for ch, y in py.channels.items():
        np.testing.assert_array_equal(res[ch], y, err_msg=ch)


def test_the_compiled_loop_samples_the_ground_speed_sensor_as_the_python_loop(compiler):
    """A car with the sensor in the compiled loop: every channel, ``meas_ground_speed`` too, bit
    for bit the Python loop's (the sensor's own noise stream drawn ahead)."""
    cfg = load_config(overrides={"controller": AWD, "vehicle": {"sensors": {
        "ground_speed": True, "ground_speed_noise": 0.05, "ground_speed_delay": 0.01}}})
    py = simulate("launch", controller="mpc-esc", config=cfg, seed=3, backend="python")
    cl = simulate("launch", controller="mpc-esc", config=cfg, seed=3, backend="compiled")
    assert cl.meta["loop"].startswith("compiled") and set(cl.channels) == set(py.channels)
    for ch, y in py.channels.items():
        np.testing.assert_array_equal(cl[ch], y, err_msg=ch)
