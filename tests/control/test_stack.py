"""The stack: conformance, activation / hand-back, ESC rules, bad input, config, closed loops."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from wheelslip.control import (
    CONTROLLER_NAMES,
    ControllerCheckError,
    check_controller,
    controller_config,
    make_controller,
)
from wheelslip.errors import ConfigError, ControllerError
from wheelslip.setup.stacks import PAPER_SCHEME
from wheelslip.signals import Command, Measurement
from wheelslip.slip import (
    paper_slip,
    paper_slip_scalar,
    slip_velocity_reference,
    slip_velocity_reference_scalar,
)

from .models import RADIUS, TS, TwoWheelCar, make_config, mf_B_for_peak, optimal_slip


def meas(slip=0.0, vx=20.0, req=300.0, ax=2.0, ay=0.0, brake=0.0, t=0.0):
    w = np.full(4, vx / RADIUS)
    w[2:] = vx * (1 + slip) / RADIUS
    return Measurement(t=t, wheel_speed=w, ax=ax, ay=ay, vx_est=vx, torque_request=req,
                       brake_pedal=brake)


@given(omega=st.floats(-500, 500), vx=st.floats(-100, 100), k=st.floats(-0.9, 0.9))
def test_scalar_slip_functions_equal_the_array_ones(omega, vx, k):
    assert paper_slip_scalar(omega, vx, 0.3) == pytest.approx(float(paper_slip(omega, vx, 0.3)))
    assert slip_velocity_reference_scalar(k, vx) == pytest.approx(
        float(slip_velocity_reference(k, vx)))


_NO_ESTIMATOR = make_controller("mpc-esc", controller_config({"estimator": {"enabled": False}}))


@given(wl=st.floats(-400, 400), wr=st.floats(-400, 400), vx=st.floats(-60, 60))
def test_the_stack_s_rear_slips_are_paper_slip_scalar(wl, wr, vx):
    """The stack's mean rear slip is paper_slip_scalar's, over traction, braking, reversing and
    speeds below its floor."""
    c = _NO_ESTIMATOR
    c.reset()
    w = np.array([abs(vx) / RADIUS, abs(vx) / RADIUS, wl, wr])
    c.step(Measurement(wheel_speed=w, vx_est=vx, torque_request=0.0))
    r = c.params.speed.radius
    assert c.diagnostics["kappa_est"] == 0.5 * (paper_slip_scalar(wl, vx, r)
                                                + paper_slip_scalar(wr, vx, r))


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_check_controller_passes(name):
    check_controller(make_controller(name, make_config()))


def test_check_controller_catches_a_nan_controller():
    class Bad:
        diagnostics: dict = {}

        def reset(self):
            pass

        def step(self, m):
            return Command(m.torque_request * float("nan"), False, 0.0)

    with pytest.raises(ControllerCheckError, match="motor_torque"):
        check_controller(Bad())


def test_unknown_name_and_bad_params():
    with pytest.raises(ControllerError, match="controller name"):
        make_controller("lqr")
    with pytest.raises(ConfigError, match="params"):
        make_controller("mpc", params=3)


@pytest.mark.parametrize(
    "data, field",
    [
        ({"mpc": {"N": 0}}, "mpc.N"),
        ({"mpc": {"P": -1.0}}, "mpc.P"),
        ({"mpc": {"Q": -1.0}}, "mpc.Q"),
        ({"mpc": {"R": 0.0}}, "mpc.R"),
        ({"mpc": {"Q": [[1.0, 2.0], [2.0, 1.0]]}}, "mpc.Q"),
        ({"esc": {"kappa_min": 0.1, "kappa_max": 0.05}}, "empty slip range"),
        ({"esc": {"kappa_min": 0.05, "kappa_max": 0.05, "kappa_init": 0.05}}, "empty slip range"),
        ({"smc": {"kappa_min": 0.2, "kappa_max": 0.1}}, "empty slip range"),
        ({"esc": {"amplitude": -0.01}}, "esc.amplitude"),
        ({"esc": {"gain": -1.0}}, "esc.gain"),
        ({"esc": {"amplitude_ratio": 1.5}}, "esc.amplitude_ratio"),
        ({"esc": {"coupling_time": -1.0}}, "esc.coupling_time"),
        ({"esc": {"direction_coupling": 2.0}}, "esc.direction_coupling"),
        ({"esc": {"normalised_gain": -0.1}}, "esc.normalised_gain"),
        ({"esc": {"dither_bias": 1.5}}, "esc.dither_bias"),
        ({"esc": {"speed_slope_rate": -0.1}}, "esc.speed_slope_rate"),
        ({"esc": {"speed_scale": 0.0}}, "esc.speed_scale"),
        ({"esc": {"reject_hold": -0.5}}, "esc.reject_hold"),
        ({"pid": {"kp": -1.0}}, "pid.kp"),
        ({"lateral": {"a_kappa": 8.0, "a_0": 4.0}}, "a_kappa"),
        ({"limits": {"torque_min": 10.0}}, "limits.torque_min"),
        ({"supervisor": {"hold_samples": -1}}, "supervisor.hold_samples"),
        ({"supervisor": {"start_feed_forward": 1.5}}, "supervisor.start_feed_forward"),
        ({"supervisor": {"start_ramp": 0.0}}, "supervisor.start_ramp"),
        ({"supervisor": {"road_prior": -0.5}}, "supervisor.road_prior"),
        ({"supervisor": {"handover": "abrupt"}}, "supervisor.handover"),
        ({"stability": {"path_yaw_check": "sometimes"}}, "stability.path_yaw_check"),
        ({"mpc": {"weight_scaling": "tire"}}, "mpc.weight_scaling"),
        ({"mpc": {"horizon": 3}}, "unknown key"),
        ({"mpc": {"reference_preview": "maybe"}}, "mpc.reference_preview"),
        ({"model": {"front_radius_ratio": 0.0}}, "model.front_radius_ratio"),
        ({"model": {"load_per_ax": -1.0}}, "model.load_per_ax"),
        ({"model": {"downforce_rear": -0.1}}, "model.downforce_rear"),
        ({"model": {"cornering_stiffness_rear": -1.0}}, "model.cornering_stiffness_rear"),
        ({"model": {"cornering_stiffness_load1": float("nan")}},
         "model.cornering_stiffness_load1: expected a finite number"),
        ({"model": {"cornering_stiffness_load1": 1.0, "cornering_stiffness_load2": -1.0}},
         r"1 \+ c_1 x \+ c_2 x\^2 > 0 for x in \[0, 2\]"),
        ({"supervisor": {"launch_slip_fade_speed": -1.0}}, "supervisor.launch_slip_fade_speed"),
        ({"estimator": {"bound_time": float("inf")}}, "estimator.bound_time"),
        ({"plausibility": {"accel_max": -1.0}}, "plausibility.accel_max"),
        ({"plausibility": {"wheel_speed_max": 0.0}}, "plausibility.wheel_speed_max"),
        ({"plausibility": {"wheel_accel_max": -5.0}}, "plausibility.wheel_accel_max"),
    ],
)
def test_configuration_errors_name_the_field(data, field):
    with pytest.raises(ConfigError, match=field):
        make_controller("mpc-esc", data)


def test_defaults_are_the_papers_values():
    cfg = controller_config()
    assert (cfg.mpc.P, cfg.mpc.Q, cfg.mpc.R, cfg.mpc.N) == (250.0, 250.0, 1.0, 1450)
    assert (cfg.esc.amplitude, cfg.esc.activation_delay) == (0.005, 1.0)
    assert cfg.esc.frequency == 1.5  # ours (measured, docs/controllers.md); the paper's 1 Hz is
    assert cfg.esc.ay_threshold == 1.0
    assert PAPER_SCHEME["esc"]["frequency"] == 1.0  # pinned: a changed default keeps the paper's


def test_parameters_change_between_steps_and_the_gain_is_recomputed():
    c = make_controller("mpc", make_config())
    k_before = c.params.mpc.k3
    c.update_config({"mpc": {"P": 20.0, "Q": 20.0, "N": 300}})
    assert c.params.mpc.k3 < k_before
    c.update_config({"mpc": {"P": 250.0, "Q": 250.0, "N": 1450}})
    assert c.params.mpc.k3 == k_before
    with pytest.raises(ConfigError, match="mpc.N"):
        c.update_config({"mpc": {"N": 0}})
    assert c.config.mpc.N == 1450  # a rejected change leaves the controller as it was


def test_activation_is_bumpless_and_hand_back_is_continuous():
    cfg = make_config(supervisor={"kappa_fixed": 0.05, "activation": "paper", "handover": "paper"})
    c = make_controller("mpc", cfg)
    out = c.step(meas(slip=0.02, req=300.0))
    assert (out.active, out.motor_torque) == (False, 300.0)  # below the reference: driver
    out = c.step(meas(slip=0.09, req=300.0))
    assert out.active
    du_max = cfg.limits.rate_max * TS
    assert abs(out.motor_torque - 300.0) <= du_max + 1e-9  # starts from the driver's torque
    assert out.kappa_ref == pytest.approx(0.05)
    u_ctrl = out.motor_torque
    out = c.step(meas(slip=0.09, req=u_ctrl - 50.0))  # driver now asks for less
    assert not out.active
    assert out.motor_torque == u_ctrl - 50.0


def test_predictive_activation_starts_before_the_slip_crosses_and_holds_the_hand_over():
    """Predictive rule: a slip rising fast enough to cross the reference within the anticipation
    horizon starts control; for handover_time the output is held to a lower request instead of
    handing back, then control is handed back."""
    sup = {"kappa_fixed": 0.05, "anticipation": 0.02, "handover_time": 0.05, "handover": "paper"}
    paper = make_controller("mpc", make_config(supervisor={**sup, "activation": "paper"}))
    pred = make_controller("mpc", make_config(supervisor=sup))
    for c in (paper, pred):
        c.step(meas(slip=0.02, req=300.0))
    # 0.02 -> 0.04: below 0.05, but 0.04 + 4 samples x 0.02 = 0.12 predicted
    assert not paper.step(meas(slip=0.04, req=300.0)).active
    assert pred.step(meas(slip=0.04, req=300.0)).active
    outs = [pred.step(meas(slip=0.03, req=100.0)) for _ in range(12)]  # MPC wants more
    n_hold = sum(o.active for o in outs)
    assert all(o.motor_torque <= 100.0 for o in outs)  # never more than the lower request
    assert 0 < n_hold < 12 and not outs[-1].active  # held, then handed back
    assert n_hold == pytest.approx(0.05 / TS, abs=1.0)


def test_regenerative_braking_reverses_the_reference_sign():
    c = make_controller("mpc", make_config(supervisor={"kappa_fixed": 0.05}))
    out = c.step(meas(slip=-0.08, req=-300.0, ax=-5.0))
    assert out.active and out.kappa_ref == pytest.approx(-0.05)
    assert -300.0 <= out.motor_torque <= 0.0
    # a braking slip does not activate traction control and vice versa
    c.reset()
    assert not c.step(meas(slip=-0.08, req=300.0)).active
    c.reset()
    assert not c.step(meas(slip=0.08, req=-300.0)).active


def test_lateral_map_can_be_changed_while_running():
    c = make_controller("mpc", make_config(supervisor={"kappa_fixed": 0.05},
                                           lateral={"a_kappa": 5.0, "a_0": 15.0,
                                                    "positions": [[2.0, 6.0], [6.0, 20.0]]}))
    assert c.step(meas(slip=0.09, ay=4.0)).kappa_ref == pytest.approx(0.05)  # below a_kappa = 5
    c.select_lateral_position(0)  # a_kappa = 2, a_0 = 6
    assert c.step(meas(slip=0.09, ay=4.0)).kappa_ref == pytest.approx(0.025)
    c.set_lateral_map(1.0, 3.0)
    assert c.step(meas(slip=0.09, ay=4.0)).kappa_ref == 0.0
    with pytest.raises(ControllerError, match="a_kappa"):
        c.set_lateral_map(5.0, 3.0)
    with pytest.raises(ControllerError, match="lateral position"):
        c.select_lateral_position(2)


def _esc_enabled_after(c, steps, **kw):
    for k in range(steps):
        c.step(meas(slip=0.09, t=k * TS, **kw))
    return c.diagnostics["esc_enabled"]


def test_esc_activation_rules():
    cfg = make_config()
    c = make_controller("mpc-esc", cfg)
    assert not _esc_enabled_after(c, int(0.9 / TS))  # MPC active < 1 s
    assert _esc_enabled_after(c, int(0.2 / TS))  # > 1 s
    assert not _esc_enabled_after(c, 1, ay=1.5)  # |a_y| > 1 m/s^2
    assert _esc_enabled_after(c, 1, ay=-0.5)
    assert not _esc_enabled_after(c, 1, brake=0.2)  # brakes applied
    k_hat = c.diagnostics["kappa_hat"]
    for _ in range(50):  # held while inactive
        c.step(meas(slip=0.09, brake=0.2))
    assert c.diagnostics["kappa_hat"] == k_hat
    c.step(meas(slip=0.09, req=-10.0))  # control off (direction change)
    assert not c.diagnostics["esc_enabled"]


@pytest.mark.parametrize("field", ["wheel_speed", "vx_est", "ax", "ay", "torque_request",
                                   "brake_pedal"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_bad_measurement_holds_then_hands_back(field, bad):
    for handover in ("paper", "controlled"):
        cfg = make_config(supervisor={"hold_samples": 5, "kappa_fixed": 0.05,
                                      "handover": handover})
        for name in ("mpc-esc", "pid-smc"):
            c = make_controller(name, cfg)
            for _ in range(20):
                last = c.step(meas(slip=0.09, req=300.0))
            assert last.active
            outs = []
            for _ in range(100):
                m = meas(slip=0.09, req=300.0)
                if field == "wheel_speed":
                    m.wheel_speed[3] = bad
                else:
                    setattr(m, field, bad)
                outs.append(c.step(m))
            assert all(math.isfinite(o.motor_torque) for o in outs)
            assert all(o.motor_torque == last.motor_torque and o.active for o in outs[:5])  # hold
            assert not any(o.active for o in outs[5:])  # handed back
            u = [o.motor_torque for o in outs[4:]]
            if field == "torque_request":
                assert all(x == 0.0 for x in u[1:])
            elif handover == "paper":
                assert all(x == 300.0 for x in u[1:])  # the request at once
            else:  # from the held torque up to the request, no faster than the start ramp
                sp = c.params.sup
                start = max(sp.road_prior, c.state.sup.road_drive)
                assert all(b >= a and b <= max(start, a + sp.ramp) + 1e-9
                           for a, b in zip(u, u[1:], strict=False))
                assert u[-1] == 300.0
        assert c.diagnostics["mode"] == "fault"
        out = c.step(meas(slip=0.09, req=300.0))  # finite again: normal rules resume
        assert math.isfinite(out.motor_torque) and c.diagnostics["mode"] in ("active", "driver")


def test_bad_input_while_inactive_passes_the_limited_driver_request():
    c = make_controller("mpc-esc", make_config(supervisor={"handover": "paper"}))
    m = meas(slip=0.0, req=900.0)
    m.ay = float("nan")
    out = c.step(m)
    assert (out.motor_torque, out.active) == (400.0, False)
    c = make_controller("mpc-esc", make_config())  # controlled: at most the road's prior at once
    out = c.step(m)
    assert (out.motor_torque, out.active) == (c.params.sup.road_prior, False)
    assert 0.0 < c.params.sup.road_prior < 400.0
    assert make_controller("none").step(meas(req=float("nan"))).motor_torque == 0.0


# ----------------------------------------------------------------------------- closed loops


def _drive(name, k_peak, req, v0, T, cfg=None, delay=1, tau=0.005):
    car = TwoWheelCar(v0=v0, B=mf_B_for_peak(k_peak), delay_steps=delay, tau_motor=tau)
    c = make_controller(name, cfg or make_config())
    m = car.measurement(req)
    ks, kh, act = [], [], []
    for _ in range(int(T / TS)):
        cmd = c.step(m)
        assert math.isfinite(cmd.motor_torque)
        m = car.step(cmd.motor_torque, req)
        ks.append(c.diagnostics["kappa_est"])
        kh.append(c.diagnostics["kappa_hat"])
        act.append(cmd.active)
    return np.array(ks), np.array(kh), np.array(act)


def test_mpc_tracks_a_constant_reference_on_the_nonlinear_model():
    cfg = make_config(supervisor={"kappa_fixed": 0.04})
    ks, _, act = _drive("mpc", 0.046, 400.0, 20.0, 4.0, cfg)
    assert act[-400:].all()
    assert abs(np.mean(ks[-400:]) - 0.04) < 2e-4  # integral action: no offset
    assert np.std(ks[-400:]) < 5e-4


@pytest.mark.parametrize(
    "k_peak, req, v0, T",
    [(0.046, 400.0, 20.0, 12.0), (0.046, -400.0, 60.0, 8.0), (0.087, 400.0, 20.0, 15.0)],
)
def test_mpc_esc_finds_the_optimal_slip(k_peak, req, v0, T):
    """From kappa_hat = 3 %: tires with optimum 4.4 % (driving) / 4.6 % (braking) and 8 %."""
    ks, kh, _ = _drive("mpc-esc", k_peak, req, v0, T)
    opt = optimal_slip(B=mf_B_for_peak(k_peak), braking=req < 0)
    assert abs(kh[-1] - opt) < 0.005
    assert abs(np.mean(np.abs(ks[-200:])) - opt) < 0.006
    if req < 0:
        assert np.all(ks[-200:] < 0.0)  # braking slip, negative


def test_pid_smc_baseline_controls_slip_near_the_optimum():
    ks, kh, act = _drive("pid-smc", 0.046, 400.0, 20.0, 10.0)
    assert act[-1000:].all()
    assert abs(np.mean(ks[-1000:]) - 0.044) < 0.01
    assert 0.01 <= kh.min() and kh.max() <= 0.15


def test_step_benchmark(benchmark):
    """Benchmark (not a timed test): one mpc-esc step in Python."""
    c = make_controller("mpc-esc", make_config())
    m = meas(slip=0.09)
    for _ in range(300):
        c.step(m)
    out = benchmark(c.step, m)
    assert isinstance(out, Command)


@pytest.mark.parametrize("fade, vx, expected", [
    (0.0, 1.0, 0.10),   # held: the slip speed 0.1 m/s over the speed
    (0.0, 1.6, 0.0625),
    (4.0, 1.0, 0.075),  # faded: 0.1 x (1 - 1/4) m/s
    (4.0, 3.0, 0.05),   # 0.1 x (1 - 3/4) / 3 < kappa_fixed: the estimate alone
    (2.0, 2.5, 0.05),   # beyond the fade speed: no floor at all
])
def test_the_launch_floor_is_a_slip_speed_that_fades_out_with_speed(fade, vx, expected):
    """In traction the reference asks for at least ``launch_slip_speed`` of slip speed; with
    ``launch_slip_fade_speed`` that floor falls linearly to nothing at that speed."""
    cfg = make_config(supervisor={
        "kappa_fixed": 0.05, "launch_slip_speed": 0.1, "launch_slip_fade_speed": fade,
        "activation": "paper", "reference_ramp_time": 0.0})
    c = make_controller("mpc", cfg)
    out = c.step(meas(slip=0.3, vx=vx, req=300.0))
    assert out.active and out.kappa_ref == pytest.approx(expected, rel=0.01)
    c.reset()
    out = c.step(meas(slip=-0.3, vx=vx, req=-300.0, ax=-5.0))
    assert out.active and out.kappa_ref == pytest.approx(-0.05)  # braking: no floor
