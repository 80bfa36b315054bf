"""Proof of equivalence: the compiled controller in place of the Python one.

* double: in the closed loop of ``paper-tuning-manoeuvre`` (14 s) and ``paper-esc-cycles``
  (30 s) the torque commands equal the Python ones to 1e-9 N m and every recorded channel (plant
  states, ECU signals, diagnostics) matches (they are in fact bit-identical).
* float: in the same closed loops the torque stays within FLOAT_CLOSED_LOOP_TOL of Python's, the
  activation flags agree (but for a few samples decided by rounding), and speed, rear wheel
  speeds and kappa_hat stay close; each step started from the Python controller's state gives
  the Python torque within FLOAT_TORQUE_TOL.
* bad input, setters and reset behave as in Python.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wheelslip.control import check_controller, make_controller
from wheelslip.control.base import random_measurements
from wheelslip.errors import ControllerError
from wheelslip.signals import Measurement
from wheelslip.sim.runner import simulate

from .conftest import measurements_of, scenario_controller_config, sync_state

DOUBLE_TORQUE_TOL = 1e-9  #: N m, the issue's bound for the double build
FLOAT_TORQUE_TOL = 5e-3  #: N m, one float step from the Python state; measured <= 1e-3
FLOAT_CLOSED_LOOP_TOL = 0.05  #: N m, float closed loop (5e-5 of +-500 N m); measured <= 0.015
#: N m, float closed loop where the stability layer cuts torque: its cap (cut_gain / tolerance x
#: torque_max = 16.7 kN m per rad/s of yaw rate) amplifies rounding along the loop; measured 0.13
FLOAT_CLOSED_LOOP_TOL_CAPPED = 0.25
RUNS = [("paper-tuning-manoeuvre", 14.0), ("paper-esc-cycles", 30.0)]
CLOSED_LOOP = ["mpc-esc", "pid-smc"]


@pytest.fixture(scope="module")
def python_runs():
    """The Python closed loops, computed once per module."""
    cache = {}

    def get(name, scenario, duration):
        key = (name, scenario, duration)
        if key not in cache:
            cache[key] = simulate(scenario, controller=name, duration=duration)
        return cache[key]

    return get


@pytest.mark.parametrize("scenario,duration", RUNS)
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_double_closed_loop_equals_python(c_controller, python_runs, name, scenario, duration):
    py = python_runs(name, scenario, duration)
    c = c_controller(name, scenario_controller_config(scenario))
    res = simulate(scenario, controller_obj=c, duration=duration)
    dT = np.abs(res["motor_torque_cmd"] - py["motor_torque_cmd"])
    assert np.all(np.isfinite(res["motor_torque_cmd"]))
    assert dT.max() <= DOUBLE_TORQUE_TOL
    assert res["ctrl_active"].mean() > 0.2  # the comparison covers real slip control
    assert set(res.channels) == set(py.channels)
    for ch, y in py.channels.items():
        np.testing.assert_allclose(res[ch], y, rtol=1e-9, atol=1e-9, err_msg=ch)


@pytest.mark.parametrize("esc", [
    {"gain": 60.0, "gain_boost": 1.0, "speed_slope_rate": 0.0, "normalised_gain": 0.0,
     "dither_bias": 0.0},
    {"amplitude_ratio": 0.06, "direction_coupling": 0.4, "coupling_time": 2.0,
     "normalised_gain": 0.6, "dither_bias": 0.9},
])
def test_double_closed_loop_with_esc_options(c_controller, esc):
    """The ESC's options (the plain gain without the default boost, no dither-offset correction
    and one value for all speeds; a smaller dither relative to the estimate, a larger normalised
    gain and correction, partial coupling of the directions) are translated too:
    bit-identical."""
    from wheelslip.scenarios import get_scenario
    from wheelslip.setup import controller_config_for
    from wheelslip.setup.config import load_config, scenario_config

    scenario = "paper-tuning-manoeuvre"
    cfg = load_config(overrides={"controller": {"esc": esc}})
    py = simulate(scenario, controller="mpc-esc", config=cfg)
    plain = simulate(scenario, controller="mpc-esc")
    c = c_controller("mpc-esc", controller_config_for(scenario_config(cfg, get_scenario(scenario))))
    res = simulate(scenario, controller_obj=c, config=cfg)
    assert np.abs(py["ctrl_kappa_hat"] - plain["ctrl_kappa_hat"]).max() > 5e-4  # it acts
    for ch, y in py.channels.items():
        np.testing.assert_allclose(res[ch], y, rtol=1e-9, atol=1e-9, err_msg=ch)


@pytest.mark.parametrize("name", ["mpc", "pid"])
def test_double_closed_loop_fixed_reference(c_controller, python_runs, name):
    scenario, duration = RUNS[0]
    py = python_runs(name, scenario, duration)
    c = c_controller(name, scenario_controller_config(scenario))
    res = simulate(scenario, controller_obj=c, duration=duration)
    assert np.abs(res["motor_torque_cmd"] - py["motor_torque_cmd"]).max() <= DOUBLE_TORQUE_TOL
    np.testing.assert_allclose(res["vx"], py["vx"], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("scenario,duration", RUNS)
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_float_step_from_python_state(c_controller, python_runs, name, scenario, duration):
    """Every sample of the Python closed loop: the float step from the same state."""
    py_res = python_runs(name, scenario, duration)
    cfg = scenario_controller_config(scenario)
    c = c_controller(name, cfg, "float")
    py = make_controller(name, cfg)
    py.reset()
    n = len(py_res.t)
    dT = np.empty(n)
    dref = np.empty(n)
    flips = 0
    for k, m in enumerate(measurements_of(py_res)):
        sync_state(c, py)
        a = c.step(m)
        b = py.step(m)
        dT[k] = abs(a.motor_torque - b.motor_torque)
        dref[k] = abs(a.kappa_ref - b.kappa_ref)
        flips += a.active != b.active
    np.testing.assert_array_equal(  # the replay is the closed loop
        [0.0], [np.abs(py_res["motor_torque_cmd"][-1] - b.motor_torque)]
    )
    assert dT.max() <= FLOAT_TORQUE_TOL
    assert dref.max() <= 1e-6
    assert flips <= 0.001 * n  # an on/off decision exactly at a threshold may differ


@pytest.mark.parametrize("scenario,duration", RUNS)
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_float_closed_loop_matches_python(c_controller, python_runs, name, scenario, duration):
    py = python_runs(name, scenario, duration)
    cfg = scenario_controller_config(scenario)
    res = simulate(scenario, controller_obj=c_controller(name, cfg, "float"), duration=duration)
    u = res["motor_torque_cmd"]
    assert np.all(np.isfinite(u))
    assert u.min() >= cfg.limits.torque_min and u.max() <= cfg.limits.torque_max
    capped = py["ctrl_stability_scale"].min() < 1.0
    tol = FLOAT_CLOSED_LOOP_TOL_CAPPED if capped else FLOAT_CLOSED_LOOP_TOL
    assert np.abs(u - py["motor_torque_cmd"]).max() <= tol
    # the PID's bumpless start makes u = request + rounding on an activation sample, so the
    # hand-back test there is decided by rounding (same torque either way, checked above)
    assert np.mean(res["ctrl_active"] != py["ctrl_active"]) <= 0.005
    for ch, tol in (("vx", 1e-3), ("omega_RL", 1e-2), ("omega_RR", 1e-2), ("ctrl_kappa_hat", 1e-3)):
        assert np.abs(res[ch] - py[ch]).max() <= tol, ch


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("name", ["mpc-esc", "mpc", "pid-smc", "pid"])
def test_random_and_non_finite_inputs(c_controller, name, real):
    """Random measurements with 20 % non-finite fields: same commands and modes as Python."""
    cfg = scenario_controller_config("paper-esc-cycles")
    c = c_controller(name, cfg, real)
    check_controller(c, n_steps=300)
    py = make_controller(name, cfg)
    c.reset()
    py.reset()
    meas = random_measurements(1500, np.random.default_rng(7), radius=cfg.model.wheel_radius,
                               bad_fraction=0.2, torque_max=cfg.limits.torque_max)
    lim = cfg.limits

    def driver(req):
        return min(max(req, lim.torque_min), lim.torque_max) if math.isfinite(req) else 0.0

    modes = set()
    tol = DOUBLE_TORQUE_TOL if real == "double" else FLOAT_TORQUE_TOL
    flips = 0
    for m in meas:
        if real == "float":
            sync_state(c, py)
        a, b = c.step(m), py.step(m)
        assert math.isfinite(a.motor_torque)
        assert abs(a.motor_torque - b.motor_torque) <= tol
        if a.active == b.active:
            assert c.diagnostics["mode"] == py.diagnostics["mode"]
        else:
            # float only: the hand-back test ``d T_req < d u`` on an activation sample compares
            # the request with u = u0 + rounding (PID bumpless start), so rounding decides it;
            # the torque is the request either way (checked above).
            assert real == "float" and abs(a.motor_torque - driver(m.torque_request)) <= tol
            flips += 1
        modes.add(c.diagnostics["mode"])
    assert modes == {"driver", "active", "hold", "fault"}
    if real == "double" or name.startswith("mpc"):
        assert flips == 0


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("field", ["wheel_speed", "vx_est", "ax", "ay", "torque_request",
                                   "brake_pedal"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_each_non_finite_field(c_controller, real, field, bad):
    """While active, a bad field holds the torque for hold_samples, then hands back; the request
    itself bad gives 0 N m; bad unused fields (front wheels, yaw rate, steering) are ignored."""
    cfg = scenario_controller_config("paper-esc-cycles")
    c = c_controller("mpc-esc", cfg, real)
    py = make_controller("mpc-esc", cfg)
    r = cfg.model.wheel_radius

    def meas(k: int) -> Measurement:
        m = Measurement(wheel_speed=np.array([20 / r, 20 / r, 25 / r, 25 / r]), vx_est=20.0,
                        ax=3.0, ay=0.5, torque_request=300.0)
        if k >= 10:
            if field == "wheel_speed":
                m.wheel_speed[3] = bad
            else:
                setattr(m, field, bad)
            m.wheel_speed[0] = m.yaw_rate = m.steering = math.nan
        return m

    c.reset()
    py.reset()
    hold = cfg.supervisor.hold_samples
    for k in range(10 + hold + 3):
        if real == "float":
            sync_state(c, py)
        a, b = c.step(meas(k)), py.step(meas(k))
        assert abs(a.motor_torque - b.motor_torque) <= FLOAT_TORQUE_TOL
        assert (a.active, c.diagnostics["mode"]) == (b.active, py.diagnostics["mode"])
        if k == 9:
            assert a.active and a.motor_torque < 300.0
            held = a.motor_torque
        elif 10 <= k < 10 + hold:
            assert c.diagnostics["mode"] == "hold" and a.motor_torque == held
        elif k >= 10 + hold:
            assert c.diagnostics["mode"] == "fault" and not a.active
            if field == "torque_request":
                assert a.motor_torque == 0.0
            else:  # the request passes up to the road's prior torque, then rises at the ramp
                start = max(held, py.params.sup.road_prior)
                ramp = py.params.sup.ramp * (k - 10 - hold)
                assert a.motor_torque == pytest.approx(min(300.0, start + ramp), abs=1e-9)


class Switched:
    """A controller whose run-time parameter is changed at sample ``at`` by ``change(ctrl)``."""

    def __init__(self, ctrl, at, change):
        self.ctrl, self.at, self.change, self.k = ctrl, at, change, 0
        self.name = ctrl.name

    def reset(self):
        self.k = 0
        self.ctrl.reset()

    def step(self, m):
        if self.k == self.at:
            self.change(self.ctrl)
        self.k += 1
        return self.ctrl.step(m)

    @property
    def diagnostics(self):
        return self.ctrl.diagnostics


def _esc_off_python(ctrl):
    ctrl.set_esc_enabled(False)  # the same flag (ESCState.on) as the C setter's


def _narrow_range() -> tuple[float, float]:
    """A slip search range just around the run's kappa_init (derived from the tire), whose
    upper end lies below the optimum the ESC has reached by then."""
    k0 = scenario_controller_config(RUNS[0][0]).esc.kappa_init
    return k0 - 0.01, k0 + 0.001


@pytest.mark.parametrize("change_c,change_py", [
    (lambda c: c.set_lateral_map(1.0, 4.0), lambda p: p.set_lateral_map(1.0, 4.0)),
    (lambda c: c.set_esc_enabled(False), _esc_off_python),
    (lambda c: c.set_slip_limits(*_narrow_range()),
     lambda p: p.update_config({"esc": dict(zip(("kappa_min", "kappa_max"), _narrow_range(),
                                                strict=True))})),
])
def test_setters_mid_run_match_python(c_controller, python_runs, change_c, change_py):
    scenario, duration = RUNS[0]
    cfg = scenario_controller_config(scenario)
    at = 1200  # 6 s: control active, ESC running, steering from 8 s
    c = Switched(c_controller("mpc-esc", cfg), at, change_c)
    p = Switched(make_controller("mpc-esc", cfg), at, change_py)
    rc = simulate(scenario, controller_obj=c, duration=duration)
    rp = simulate(scenario, controller_obj=p, duration=duration)
    assert np.abs(rc["motor_torque_cmd"] - rp["motor_torque_cmd"]).max() <= DOUBLE_TORQUE_TOL
    base = python_runs("mpc-esc", scenario, duration)
    assert np.abs(rp["motor_torque_cmd"] - base["motor_torque_cmd"])[at:].max() > 1.0  # it acts
    if change_py is _esc_off_python:
        # the estimates are held: one value in traction and one in braking (each direction
        # keeps its own once it has learned, see test_esc_direction_memory)
        kh, drive = rc["ctrl_kappa_hat"][at:], rc["kappa_ref"][at:] >= 0.0
        for part in (kh[drive], kh[~drive]):
            assert part.size and np.all(part == part[0])


def test_setters_reject_bad_values_and_keep_state(c_controller):
    cfg = scenario_controller_config("paper-esc-cycles")
    c = c_controller("mpc-esc", cfg)
    for args in [(5.0, 5.0), (-1.0, 3.0), (1.0, math.inf), (math.nan, 3.0)]:
        with pytest.raises(ControllerError, match="lateral map: expected 0 <= a_kappa < a_0"):
            c.set_lateral_map(*args)
    assert (c.state.a_kappa, c.state.a_0) == (cfg.lateral.a_kappa, cfg.lateral.a_0)
    k0 = cfg.esc.kappa_init
    for args in [(0.1, 0.05), (k0 + 0.001, 0.1), (0.01, k0 - 0.001), (0.01, 0.995), (-0.1, 0.1)]:
        with pytest.raises(ControllerError, match="slip limits: expected 0 <= kappa_min"):
            c.set_slip_limits(*args)
    assert (c.state.kappa_min, c.state.kappa_max) == (cfg.esc.kappa_min, cfg.esc.kappa_max)
    c.set_lateral_map(1.0, 2.0)
    c.set_esc_enabled(False)
    c.reset()  # keeps the run-time parameters ...
    assert (c.state.a_kappa, c.state.esc_on) == (1.0, 0)
    c.init()  # ... init restores the configured ones
    assert (c.state.a_kappa, c.state.esc_on) == (cfg.lateral.a_kappa, 1)
    fixed = c_controller("pid", cfg)
    with pytest.raises(ControllerError, match="controller pid has no such parameter"):
        fixed.set_esc_enabled(True)
    with pytest.raises(ControllerError, match="controller pid has no such parameter"):
        fixed.set_slip_limits(0.02, 0.1)
    smc = c_controller("pid-smc", cfg)
    smc.set_slip_limits(0.02, 0.1)
    assert (smc.state.kappa_min, smc.state.kappa_max) == (0.02, 0.1)


def test_reset_gives_identical_runs(c_controller):
    c = c_controller("pid-smc", scenario_controller_config("paper-tuning-manoeuvre"))
    a = simulate("paper-tuning-manoeuvre", controller_obj=c, duration=3.0)
    b = simulate("paper-tuning-manoeuvre", controller_obj=c, duration=3.0)
    np.testing.assert_array_equal(a["motor_torque_cmd"], b["motor_torque_cmd"])


class _Faulty:
    """``ctrl`` seeing one sensor fault from ``t0`` on (the Measurement it gets is edited)."""

    def __init__(self, ctrl, channel: str, kind: str, t0: float, value: float = 0.0) -> None:
        self.ctrl, self.channel, self.kind, self.t0, self.value = ctrl, channel, kind, t0, value
        self.name = ctrl.name
        self.held: float | None = None

    def reset(self) -> None:
        self.ctrl.reset()
        self.held = None

    def step(self, m):
        if m.t + 1e-9 >= self.t0:
            w = np.array(m.wheel_speed, dtype=float)
            m = Measurement(m.t, w, m.ax, m.ay, m.yaw_rate, m.vx_est, m.torque_request,
                            m.brake_pedal, m.steering)
            wheels = ("FL", "FR", "RL", "RR")
            i = wheels.index(self.channel) if self.channel in wheels else -1
            x = w[i] if i >= 0 else getattr(m, self.channel)
            if self.kind == "stuck":
                self.held = x if self.held is None else self.held
                x = self.held
            else:
                x = {"zero": 0.0, "gain": x * (1.0 - self.value), "offset": x + self.value}[
                    self.kind]
            if i >= 0:
                w[i] = x
            else:
                setattr(m, self.channel, x)
        return self.ctrl.step(m)

    @property
    def diagnostics(self):
        return self.ctrl.diagnostics


@pytest.mark.parametrize("name", ["mpc-esc", "pid-smc"])
@pytest.mark.parametrize("scenario,fault", [
    ("paper-tuning-manoeuvre", ("RL", "zero", 3.0)),
    ("paper-tuning-manoeuvre", ("FR", "gain", 3.0, 0.03)),
    ("paper-tuning-manoeuvre", ("ax", "offset", 3.0, 2.0)),
    ("paper-tuning-manoeuvre", ("steering", "stuck", 7.5)),
    ("step-steer", ("yaw_rate", "offset", 2.0, 0.1)),
    ("paper-tuning-manoeuvre", ("RL", "offset", 3.0, 3.0)),
    ("paper-braking-mu-drop", ("RR", "gain", 2.0, 0.03)),
])
def test_double_closed_loop_with_a_sensor_fault_equals_python(c_controller, name, scenario,
                                                               fault):
    """Detection, the latched code and the degraded modes in C: every channel bit for bit."""
    cfg = scenario_controller_config(scenario)
    py = simulate(scenario, controller_obj=_Faulty(make_controller(name, cfg), *fault))
    c = simulate(scenario, controller_obj=_Faulty(c_controller(name, cfg), *fault))
    assert py["ctrl_fault_code"][-1] != 0
    for k, v in py.channels.items():
        assert np.array_equal(v, c.channels[k], equal_nan=True), k


@pytest.mark.parametrize("name", ["mpc-esc", "pid-smc"])
@pytest.mark.parametrize("event", [
    {"kind": "noise", "channel": "omega_RL", "value": 2.0, "start": 3.5},
    {"kind": "lost", "channel": "motor_torque", "start": 1.0},
    {"kind": "offset", "channel": "motor_torque", "share": 0.2, "start": 3.5},
])
def test_double_closed_loop_with_an_injected_fault_equals_python(c_controller, name, event):
    """The noise and the torque checks in C (wheelslip.faults injecting): bit for bit."""
    from wheelslip.faults import FaultsConfig

    scenario = "paper-tuning-manoeuvre"
    cfg = scenario_controller_config(scenario)
    f = FaultsConfig(events=[event])
    py = simulate(scenario, controller_obj=make_controller(name, cfg), faults=f, seed=3,
                  duration=6.0)
    c = simulate(scenario, controller_obj=c_controller(name, cfg), faults=f, seed=3,
                 duration=6.0)
    assert py["ctrl_fault_code"][-1] != 0
    for k, v in py.channels.items():
        assert np.array_equal(v, c.channels[k], equal_nan=True), k
