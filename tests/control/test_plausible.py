"""Input plausibility: a finite value no car produces takes the bad-input path, as NaN does,
and leaves every filter and estimator as it was."""

from __future__ import annotations

import numpy as np
import pytest

from wheelslip.control import make_controller
from wheelslip.control.plausible import PlausibilityState, plausibility_params, plausible
from wheelslip.setup import default_config
from wheelslip.setup.resolve import controller_config_for
from wheelslip.signals import Measurement

RADIUS = 0.325


def _meas(k: int, **change) -> Measurement:
    """Steady traction at 25 m/s with 3 % rear slip and a dither-like a_x."""
    vx = 25.0
    w = np.array([vx / RADIUS] * 2 + [vx * 1.03 / RADIUS] * 2)
    fields = dict(t=0.005 * k, wheel_speed=w, vx_est=vx, ax=2.0 + 0.2 * np.sin(0.05 * k),
                  ay=0.0, torque_request=400.0)
    fields.update(change)
    return Measurement(**fields)


def _cfg():
    return controller_config_for(default_config())


def _p():
    c = _cfg()
    return plausibility_params(c.plausibility, c.model.wheel_radius, c.model.Ts)


@pytest.mark.parametrize(("name", "value"), [
    ("ax", 40.0), ("ay", -35.0), ("yaw_rate", 8.0), ("steering", 1.5), ("vx_est", 400.0),
    ("brake_pedal", 1.5), ("brake_pedal", -0.2), ("wheel", 1e4)])
def test_each_input_beyond_what_a_car_can_do_is_refused(name, value):
    p, s = _p(), PlausibilityState()
    m = _meas(0)
    args = dict(w=list(m.wheel_speed), vx=m.vx_est, ax=m.ax, ay=m.ay, brake=m.brake_pedal,
                yaw=m.yaw_rate, steer=m.steering)
    assert plausible(s, **args, p=p)
    key = {"vx_est": "vx", "brake_pedal": "brake", "yaw_rate": "yaw", "steering": "steer"}.get(
        name, name)
    if name == "wheel":
        args["w"] = [*args["w"][:2], value, args["w"][3]]
    else:
        args[key] = value
    assert not plausible(s, **args, p=p)


def test_a_wheel_speed_step_faster_than_its_torques_allow_is_refused_until_it_could_be():
    """A step of 4 samples' worth of the largest wheel acceleration: refused at once, and
    accepted once the samples since the last plausible one could have made it."""
    p, s = _p(), PlausibilityState()
    w0 = [77.0, 77.0, 80.0, 80.0]
    assert plausible(s, w0, 25.0, 0.0, 0.0, 0.0, 0.0, 0.0, p)
    jump = [77.0, 77.0, 80.0 + 3.5 * p.wheel_step_max, 80.0]
    verdicts = [plausible(s, jump, 25.0, 0.0, 0.0, 0.0, 0.0, 0.0, p) for _ in range(4)]
    assert verdicts == [False, False, False, True]


def test_the_car_limits_follow_the_car():
    c = _cfg()
    car = default_config().vehicle
    assert c.plausibility.wheel_speed_max == pytest.approx(
        1.5 * car.motor.speed_max / car.driveline.gear_ratio)
    # a wheel at the car's own top speed and its launch accelerations stay plausible
    assert c.plausibility.wheel_speed_max * c.model.wheel_radius > 1.3 * 80.0


@pytest.mark.parametrize("name", ["ax", "wheel"])
def test_one_absurd_sample_leaves_the_estimator_as_it_was(name):
    """a_x = 1e20 (or a wheel at 1e4 rad/s) for one sample: the controller holds its torque for
    that sample and afterwards its ESC gradient and estimate are those of a run that never saw
    it, to within the one sample it skipped."""
    runs = {}
    for spike in (False, True):
        ctrl = make_controller("mpc-esc", _cfg())
        ctrl.reset()
        xi, hat, u = [], [], []
        for k in range(3000):
            m = _meas(k)
            if spike and k == 1500:
                m = (_meas(k, ax=1e20) if name == "ax" else
                     _meas(k, wheel_speed=np.array([77.0, 77.0, 1e4, 79.0])))
            u.append(ctrl.step(m).motor_torque)
            xi.append(ctrl.diagnostics["xi"])
            hat.append(ctrl.diagnostics["kappa_hat"])
        runs[spike] = np.array(xi), np.array(hat), np.array(u)
    (xi0, hat0, _), (xi1, hat1, u1) = runs[False], runs[True]
    assert u1[1500] == u1[1499]  # held
    assert np.all(np.isfinite(xi1)) and np.max(np.abs(xi1 - xi0)) <= 0.05 * np.max(np.abs(xi0))
    assert np.max(np.abs(hat1 - hat0)) < 1e-4
