"""The controlled hand-over: no torque step through a direction flip, a start or a return, the
motor's power envelope, and the stability layer's path check (sample by sample, on the stack)."""

import numpy as np
import pytest

from wheelslip.control import make_controller
from wheelslip.control.config import ModelConfig, StabilityConfig
from wheelslip.control.stability import StabilityState, stability_params, stability_update

from .models import RADIUS, TS, make_config
from .test_stack import meas


def _steps(c, n, **kw):
    return [c.step(meas(**kw)) for _ in range(n)]


@pytest.mark.parametrize("name", ["mpc", "pid"])
def test_a_flip_under_control_keeps_control_and_the_torque_continuous(name):
    cfg = make_config(supervisor={"kappa_fixed": 0.05})
    c = make_controller(name, cfg)
    held = _steps(c, 30, slip=-0.08, req=-300.0, ax=-5.0)[-1]  # regen under slip control
    assert held.active and held.kappa_ref < 0.0
    flip = c.step(meas(slip=0.0, req=300.0, ax=2.0))  # the driver flips to full drive
    assert flip.active and flip.kappa_ref > 0.0  # control kept, the reference turned over
    assert abs(flip.motor_torque - held.motor_torque) <= cfg.limits.rate_max * TS + 1e-9
    paper = make_controller(name, make_config(supervisor={"kappa_fixed": 0.05,
                                                          "handover": "paper"}))
    _steps(paper, 30, slip=-0.08, req=-300.0, ax=-5.0)
    out = paper.step(meas(slip=0.0, req=300.0, ax=2.0))
    assert (out.active, out.motor_torque) == (False, 300.0)  # the paper's hand-back: a step


def test_a_request_passes_at_once_only_up_to_the_prior_then_rises_at_the_start_ramp():
    c = make_controller("mpc", make_config())
    sp = c.params.sup
    u = [o.motor_torque for o in _steps(c, 400, slip=0.0, req=900.0)]
    assert u[0] == pytest.approx(sp.road_prior)  # the road is not known yet
    rises = np.diff(u)
    assert np.all(rises >= -1e-9) and np.all(rises <= sp.ramp + 1e-9)
    assert u[-1] == 400.0  # the torque limit, reached through the ramp
    n = int(np.argmax(np.asarray(u) >= 400.0))
    assert n == pytest.approx((400.0 - sp.road_prior) / sp.ramp, abs=1.0)


def test_a_return_within_the_road_memory_passes_what_the_road_carried():
    c = make_controller("mpc", make_config(supervisor={"kappa_fixed": 0.05}))
    for _ in range(300):  # under control long enough to remember the road
        out = c.step(meas(slip=0.05, req=400.0))
    assert out.active
    road = c.state.sup.road_drive
    assert c.params.sup.road_prior < road <= 400.0  # a first-order memory of the held torque
    c.step(meas(slip=0.0, req=0.0))  # the driver lifts: handed back
    back = c.step(meas(slip=0.0, req=400.0))
    assert not back.active
    assert back.motor_torque == pytest.approx(road, rel=1e-9)  # at once, and no more


def test_after_a_start_from_below_the_reference_ramps_from_the_slip():
    cfg = make_config(supervisor={"kappa_fixed": 0.05})
    c = make_controller("mpc", cfg)
    _steps(c, 30, slip=-0.08, req=-300.0, ax=-5.0)
    refs = [o.kappa_ref for o in _steps(c, 200, slip=0.0, req=300.0, ax=2.0)]
    n = c.params.sup.ramp_samples
    k0 = c.state.sup.k_start  # the slip at the start (the speed estimate's, about 0)
    assert abs(k0) < 0.02
    assert refs[0] == pytest.approx(k0 + (0.05 - k0) / n, rel=1e-9)
    assert np.all(np.diff(refs[:n]) > 0.0) and refs[n - 1] == pytest.approx(0.05)
    assert refs[-1] == pytest.approx(0.05)


def test_control_hands_back_at_the_motor_envelope_with_the_slip_below_the_reference():
    """A power-limited car: at 60 m/s 100 kW is 167 N m at the motor (gear 10 of the models);
    control that commands all of it with the slip below the reference is not controlling."""
    # (constant wheel speeds under a_x = 2 m/s^2: the fault checks would name a_x, so they are
    # off for these made-up samples)
    cfg = make_config(supervisor={"kappa_fixed": 0.05}, limits={"power_max": 100e3},
                      diagnosis={"enabled": False})
    c = make_controller("mpc", cfg)
    vx = 60.0
    w_motor = c.params.sup.gear * vx * 1.06 / RADIUS
    cap = 100e3 / w_motor
    out = _steps(c, 5, slip=0.06, req=400.0, vx=vx)[-1]  # above the reference: control
    assert out.active and out.motor_torque <= cap + 1e-9
    outs = _steps(c, 400, slip=0.02, req=400.0, vx=vx)  # slip falls, torque at the envelope
    assert not outs[-1].active and outs[-1].motor_torque == pytest.approx(
        100e3 / (c.params.sup.gear * vx * 1.02 / RADIUS))
    paper = make_controller("mpc", make_config(supervisor={"kappa_fixed": 0.05,
                                                           "handover": "paper"},
                                               limits={"power_max": 100e3},
                                               diagnosis={"enabled": False}))
    _steps(paper, 5, slip=0.06, req=400.0, vx=vx)
    assert _steps(paper, 400, slip=0.02, req=400.0, vx=vx)[-1].active  # waits for the request


def _stab(path_check: bool):
    # the rear slip-angle limit out of the way: the sideslip integral would see it later
    p = stability_params(StabilityConfig(understeer_gradient=1e-4, path_yaw_check=path_check,
                                         rear_slip_angle_max=10.0),
                         ModelConfig(wheelbase=2.7, cg_to_rear=1.2), Ts=TS)
    return StabilityState(), p


def test_the_path_check_cuts_a_car_rotating_faster_than_its_path():
    """Low grip, steering far beyond it: the steering's reference (0.116 rad/s) hides a car
    yawing at 0.15 rad/s on a path of a_y / v_x = 0.058 rad/s; the path check sees it."""
    vx, steer, ay, r = 52.0, 0.007, 3.0, 0.15
    s, p = _stab(False)
    assert min(stability_update(s, vx, ay, r, steer, 0.05, 0.05, p) for _ in range(300)) == 1.0
    s, p = _stab(True)
    scales = [stability_update(s, vx, ay, r, steer, 0.05, 0.05, p) for _ in range(300)]
    assert scales[0] == 1.0 and min(scales) == 0.0  # lagged, then cut
    s, p = _stab(True)  # the same in a steady corner: r = a_y / v_x, the reference's own
    r_ss = vx * steer / (2.7 + 1e-4 * vx * vx)
    scales = [stability_update(s, vx, vx * r_ss, r_ss, steer, 0.05, 0.05, p) for _ in range(2000)]
    assert min(scales) == 1.0


def test_the_sideslip_estimate_leaks_toward_the_rear_axle_s_steady_state():
    """In a steady corner (``a_y = v_x r``: the kinematics say nothing) the estimate leaks
    toward 0 without a tire model, and with one toward ``b r / v_x - m a_y a / (L C_r)``, C_r
    grown by the downforce; without a model the update is the leak to 0, to the bit."""
    vx, r = 35.0, 0.14
    ay = vx * r
    model = ModelConfig(wheelbase=2.7, cg_to_rear=1.2, mass=1000.0, downforce_rear=1.5,
                        cornering_stiffness_rear=80_000.0, cornering_stiffness_load1=0.6,
                        cornering_stiffness_load2=-0.1)
    cfg = StabilityConfig(rear_slip_angle_max=10.0, yaw_rate_tolerance=10.0)
    with_model = stability_params(cfg, model, Ts=TS)
    x = 1.5 * vx * vx / (0.5 * 9.81 * 1000.0 * 1.5 / 2.7)  # downforce over the static load
    c_r = 80_000.0 * (1.0 + 0.6 * x - 0.1 * x * x)
    expected = 1.2 * r / vx - 1000.0 * (1.5 / 2.7) * ay / c_r
    plain = stability_params(cfg, ModelConfig(wheelbase=2.7, cg_to_rear=1.2), Ts=TS)
    a, b = StabilityState(beta=0.003), StabilityState(beta=0.003)
    for _ in range(2000):  # 10 s, ten times the leak's time constant
        stability_update(a, vx, ay, r, 0.0, 0.0, 0.0, with_model)
        before = b.beta
        stability_update(b, vx, ay, r, 0.0, 0.0, 0.0, plain)
        assert b.beta == before + TS * (ay / vx - r) - plain.leak * before
    assert a.beta == pytest.approx(expected, rel=1e-4) and expected < -0.005
    assert abs(b.beta) < 1e-6


def test_a_flip_lifts_the_torque_to_a_share_of_what_the_road_carried():
    """Drive under control (the road carried ~the held torque), regen under control, flip back:
    while the slip is below the reference the torque is at least start_feed_forward times the
    remembered drive torque, within the rate limit and the request; with 0 the tracking
    controller alone builds it up."""
    outs = {}
    for share in (0.8, 0.0):
        cfg = make_config(supervisor={"kappa_fixed": 0.05, "start_feed_forward": share},
                          diagnosis={"enabled": False})  # made-up samples: a_x without wheels
        c = make_controller("mpc", cfg)
        _steps(c, 300, slip=0.05, req=400.0)  # drive under control: the road is remembered
        road = c.state.sup.road_drive
        _steps(c, 60, slip=-0.08, req=-300.0, ax=-5.0)  # regen under control
        outs[share] = [o.motor_torque for o in _steps(c, 8, slip=0.0, req=400.0, ax=2.0)]
        du = cfg.limits.rate_max * TS
        assert all(abs(b - a) <= du + 1e-9 for a, b in zip(outs[share], outs[share][1:],
                                                            strict=False))
    assert road > 0.0
    assert max(outs[0.8]) >= 0.8 * road - 1e-9 > max(outs[0.0])
    assert max(outs[0.8]) <= 400.0
