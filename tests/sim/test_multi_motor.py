"""Closed-loop runs of cars with more than one motor: a stack per motor on its own wheels, the
request split between the axles, one speed estimate for the car, figures per driven wheel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import wheelslip as ws
from wheelslip.control.multi import MotorChannel, motor_shares
from wheelslip.errors import ConfigError
from wheelslip.setup.config import load_config
from wheelslip.setup.motors import motor_views
from wheelslip.setup.resolve import resolve

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def fs4():
    return load_config(EXAMPLES / "fs_4wd_car.toml")


@pytest.fixture(scope="module")
def gt2():
    return load_config(EXAMPLES / "gt_axle_car.toml")


@pytest.fixture(scope="module")
def fs4_tuning(fs4):
    res = ws.simulate("paper-tuning-manoeuvre", controller="mpc-esc", config=fs4)
    return res, ws.compute_metrics(res, fs4)


def test_a_stack_per_motor_holds_every_driven_wheel(fs4_tuning):
    """The tuning manoeuvre on four in-wheel motors: each motor's slip within 0.5 pp RMS of its
    own reference, overshoot at every activation within 2 pp, no car lost (measured 0.28-0.38
    pp and 0.19-0.54 pp)."""
    res, m = fs4_tuning
    assert res.meta["motors"] == {"RL": ["RL"], "RR": ["RR"], "FL": ["FL"], "FR": ["FR"]}
    assert res.meta["loop"] == "compiled, C controller"
    assert not m["lost_control"]
    for w in ("RL", "RR", "FL", "FR"):
        assert m[f"slip_rms_error_{w}"] < 0.005, w
        assert m[f"overshoot_onset_pp_{w}"] < 2.0, w
        assert m[f"active_time_s_{w}"] > 3.0, w
    assert m["slip_rms_error"] == max(m[f"slip_rms_error_{w}"] for w in ("RL", "RR", "FL", "FR"))


def test_the_shared_speed_estimate_holds_through_the_35_m_s_corner(fs4_tuning):
    """Every wheel drives through the tuning manoeuvre's corner, so no wheel pulls back an
    estimate that drifts: the speed's rate takes ``v_y r``, with the sideslip leaking toward the
    rear axle's steady state (the tire's cornering stiffness under the downforce). Within 0.3 %
    above 3 m/s after the first 0.5 s (measured 0.14 %; 0.43 % with the sideslip leaking toward
    0, which reads a third of the true -0.013 rad late in the corner)."""
    res, _ = fs4_tuning
    vx, ve, t = res["vx"], res["vx_est"], res.t
    use = (vx > 3.0) & (t > t[0] + 0.5)
    assert np.max(np.abs(ve[use] - vx[use]) / vx[use]) < 0.003
    corner = (t > 9.0) & (t < 10.0)
    beta = res["vy"][corner] / vx[corner]
    assert np.max(np.abs(res["ctrl_RL_beta_est"][corner] - beta)) < 0.2 * np.max(np.abs(beta))


def test_each_motor_has_its_own_optimal_slip_estimate(fs4_tuning):
    """Every motor's ESC runs and moves its estimate from the start on its own wheel."""
    res, _ = fs4_tuning
    ends = [float(res[f"ctrl_{w}_kappa_hat"][-1]) for w in ("RL", "RR", "FL", "FR")]
    starts = [float(res[f"ctrl_{w}_kappa_hat"][0]) for w in ("RL", "RR", "FL", "FR")]
    assert all(np.isfinite(ends))
    assert all(abs(e - s) > 1e-3 for e, s in zip(ends, starts, strict=True))
    assert len(set(round(e, 6) for e in ends)) == 4  # four estimators, not one copied


def test_one_speed_for_the_car_when_every_wheel_brakes(fs4):
    """Regen braking at the friction limit on all four wheels (paper-braking-mu-drop): the
    shared estimate within 0.3 % of the true speed above 3 m/s after the first 0.5 s (measured
    0.20 %); the wheels' own speeds are 4-6 % slow all the while."""
    res = ws.simulate("paper-braking-mu-drop", controller="mpc-esc", config=fs4)
    vx, ve, t = res["vx"], res["vx_est"], res.t
    use = (vx > 3.0) & (t > 0.5)
    assert np.max(np.abs(ve[use] - vx[use]) / vx[use]) < 0.003
    braking = use & (res["kappa_FL"] < -0.03) & (res["kappa_RR"] < -0.03)
    assert braking.sum() * res.dt > 1.0  # every wheel slips for over a second


def test_the_axle_motors_car_runs_a_stack_per_axle(gt2):
    res = ws.simulate("paper-braking-mu-drop", controller="mpc-esc", config=gt2)
    m = ws.compute_metrics(res, gt2)
    assert res.meta["motors"] == {"rear": ["RL", "RR"], "front": ["FL", "FR"]}
    assert not m["lost_control"]
    assert m["slip_rms_error_rear"] < 0.005 and m["slip_rms_error_front"] < 0.005
    assert np.min(res["motor_torque_front"]) < -100.0  # the front motor regenerates too


def test_the_request_is_split_by_the_map(fs4):
    """``[controller.split] front_drive``: the front axle's share of the wheel torque the driver
    asks for (default: its share of the capacity, every motor asked the same fraction)."""
    views = motor_views(fs4.vehicle)
    chans = tuple(MotorChannel(v.name, v.wheels, v.others, v.front, v.gear, v.count, 21.0,
                               21.0) for v in views)
    assert motor_shares(chans, None, drive=True) == (21.0,) * 4
    s = motor_shares(chans, 0.3, drive=True)
    front = sum(x * 14.9 for x, c in zip(s, chans, strict=True) if c.front)
    assert front / (sum(s) * 14.9) == pytest.approx(0.3)
    assert sum(s) == pytest.approx(84.0)  # the whole request still asked for
    cfg = fs4.model_copy(update={"controller": fs4.controller.model_copy(update={
        "split": fs4.controller.split.model_copy(update={"front_drive": 0.25})})})
    res = ws.simulate("launch", controller="none", config=cfg, duration=0.5)  # full pedal
    # the front motors asked 0.25 x 84 / 2 each; the rear ones 0.75 x 84 / 2, within their 21
    assert res["motor_torque_target_FL"][-1] == pytest.approx(10.5)
    assert res["motor_torque_target_FR"][-1] == pytest.approx(10.5)
    assert res["motor_torque_target_RL"][-1] == pytest.approx(21.0)


def test_a_wheel_motor_view_is_its_wheel_twice(fs4):
    """The stack's two-wheel model of a wheel motor: each copy G T, I_w + G^2 J (module
    docstring of wheelslip.setup.motors)."""
    from wheelslip.setup.derive import effective_wheel_inertia

    v = fs4.vehicle
    rl = motor_views(v)[0]
    g, j, c = v.driveline.gear_ratio, v.motor.inertia, v.driveline.carrier_inertia
    assert rl.vehicle.driveline.gear_ratio == pytest.approx(2 * g)
    assert effective_wheel_inertia(rl.vehicle) == pytest.approx(
        v.wheels.inertia_rear + g * g * j + c)
    fl = motor_views(v)[2]
    assert fl.front and fl.vehicle.wheels.inertia_rear == v.wheels.inertia_front
    assert fl.vehicle.body.cg_to_rear == pytest.approx(v.body.cg_to_front)


def test_what_a_multi_motor_car_cannot_run_compiled_is_refused_in_one_line(fs4):
    with pytest.raises(ConfigError, match="more than one motor runs in the Python loop") as e:
        ws.simulate("launch", controller="none", config=fs4, duration=0.1, backend="compiled")
    assert "\n" not in str(e.value)


def test_a_one_motor_car_has_no_motor_views():
    setup = resolve(None, "launch", "mpc-esc")
    assert setup.motors == () and setup.params is not None


def test_the_lane_keeping_driver_counter_steers_a_drift():
    """The driver integrates the yaw rate it feels: a car turning left gets right lock (and
    back toward straight as the heading returns), on top of the steering table."""
    from wheelslip.scenarios.driver import LaneKeepingDriver, Profile, ProfileDriver, TorqueLimits
    from wheelslip.signals import Measurement

    drv = LaneKeepingDriver(ProfileDriver(Profile.constant(0.5), Profile.constant(0.0),
                                          Profile.constant(0.01)))
    drv.reset(TorqueLimits(drive=100.0, regen=100.0))
    m = Measurement(vx_est=20.0, yaw_rate=0.05)
    steer = []
    for k in range(1, 101):
        m.t = 0.005 * k
        steer.append(drv.step(m).steering)
    assert steer[-1] < 0.01 - 0.005  # right lock against the left turn, beyond the table's
    assert np.all(np.diff(steer) <= 1e-12)  # more and more while the heading grows
    assert drv.step(m).torque_request == pytest.approx(50.0)  # the pedals are the inner's


def test_the_in_wheel_launch_stays_within_2_pp_at_every_activation(fs4):
    """Full pedal from 0.5 m/s: every motor's slip within 2 pp of its reference at each of its
    activations (measured 0.44-1.25 pp), because the car's launch floor fades out by 1.5 m/s
    (``launch_slip_fade_speed``). Held, the floor asks for 8 % at 1.2 m/s on a slick whose
    peak is at 4.4 %, and three wheels overshoot by 14-22 pp."""
    m = ws.compute_metrics(ws.simulate("launch", controller="mpc-esc", config=fs4), fs4)
    assert not m["lost_control"]
    for w in ("RL", "RR", "FL", "FR"):
        assert m[f"overshoot_onset_pp_{w}"] < 2.0, w
    held = load_config(EXAMPLES / "fs_4wd_car.toml", overrides={
        "controller": {"supervisor": {"launch_slip_fade_speed": 0.0}}})
    mh = ws.compute_metrics(ws.simulate("launch", controller="mpc-esc", config=held), held)
    assert mh["overshoot_onset_pp"] > 10.0


def test_a_split_friction_launch_holds_each_side_and_the_lane(fs4):
    """Left wheels on mu 0.3, right on 1.0, a lane-keeping driver: each side's ESC finds its
    own optimum (the right ones higher), nothing is lost, and the car stays within 1 m of its
    lane over 50 m (measured 0.65 m with the default yaw limit), its high side's torque
    without a ripple (sample-to-sample SD 0.15 N m; 0.67-0.94 N m under the yaw limit's
    former law, 0.10-0.13 without a limit)."""
    res = ws.simulate(str(EXAMPLES / "manoeuvres" / "split_launch.toml"), controller="mpc-esc",
                      config=fs4)
    m = ws.compute_metrics(res, fs4)
    assert not m["lost_control"]
    x, y = res["x"] - res["x"][0], res["y"] - res["y"][0]
    i = int(np.searchsorted(x, 50.0))
    assert i < len(x) and np.max(np.abs(y[: i + 1])) < 1.0
    late = res.t > 2.0
    for w in ("RR", "FR"):
        assert np.std(np.diff(res[f"ctrl_{w}_torque_cmd"][late])) < 0.3, w
    for low, high in (("RL", "RR"), ("FL", "FR")):
        assert res[f"ctrl_{high}_kappa_hat"][-1] > res[f"ctrl_{low}_kappa_hat"][-1] + 0.01


def test_the_yaw_limit_holds_the_lane_on_split_friction_at_the_high_side_s_cost(fs4):
    """``[controller.split] yaw_limit`` (on by default): with it the split launch keeps the car
    within 1 m of its lane (measured 0.65 m) against over a metre without (1.12 m), and the
    mu-1.0 side's torque is held nearer the mu-0.3 side's (the car is slower to 50 m: 4.39
    against 4.31 s)."""
    sc = str(EXAMPLES / "manoeuvres" / "split_launch.toml")
    on = fs4
    fs4 = fs4.model_copy(update={"controller": fs4.controller.model_copy(update={
        "split": fs4.controller.split.model_copy(update={"yaw_limit": False})})})

    def lane_and_time(cfg):
        res = ws.simulate(sc, controller="mpc-esc", config=cfg)
        x, y = res["x"] - res["x"][0], res["y"] - res["y"][0]
        i = int(np.searchsorted(x, 50.0))
        return float(np.max(np.abs(y[: i + 1]))), float(res.t[i])

    lane_on, t_on = lane_and_time(on)
    lane_off, t_off = lane_and_time(fs4)
    assert lane_on < 1.0 < lane_off
    assert t_on > t_off


def test_yaw_caps_hold_the_strong_side_only_when_it_turns_the_car_off():
    from wheelslip.control.multi import YawLimit, yaw_caps

    lim = YawLimit(True, 0.05, 0.1, 2.0, 0.0, 1.0)
    pairs = ((0, 1),)  # (left, right)
    cmds = [5.0, 15.0]  # the right side pushes: the car turns left
    req = [20.0, 20.0]
    assert yaw_caps(cmds, req, pairs, 0.04, 10.0, 0.0, lim) == [None, None]  # within tolerance
    caps = yaw_caps(cmds, req, pairs, 0.10, 10.0, 0.0, lim)  # 0.05 beyond: half the way
    assert caps[0] is None and caps[1] == pytest.approx(12.5)  # from the weak side's 5 to 20
    assert yaw_caps(cmds, req, pairs, 0.20, 10.0, 0.0, lim)[1] == pytest.approx(5.0)
    assert yaw_caps(cmds, req, pairs, -0.20, 10.0, 0.0, lim) == [None, None]  # it turns it back
    assert yaw_caps([-15.0, -5.0], [-20.0, -20.0], pairs, 0.20, 10.0, 0.0, lim)[0] == \
        pytest.approx(-5.0)
    # a static law: the same error and requests give the same cap whatever the strong side
    # commanded last (a share of the last difference shrank it sample by sample)
    assert yaw_caps([5.0, 18.0], req, pairs, 0.10, 10.0, 0.0, lim)[1] == pytest.approx(12.5)


def test_a_locked_front_wheel_is_a_lost_car_when_a_motor_drives_it(fs4_tuning):
    """The loss-of-control check watches every driven wheel: a front wheel held locked for
    0.5 s in a four-motor run is a lost car; in the one-motor car's run the same lock of an
    undriven front wheel is not."""
    from wheelslip.sim.control_loss import driven_wheels, loss_of_control_metrics
    from wheelslip.sim.result import SimResult

    def locked(res):
        ch = dict(res.channels)
        k = ch["kappa_FL"].copy()
        k[(res.t > 6.0) & (res.t < 6.5)] = -1.0
        ch["kappa_FL"] = k
        return SimResult(t=res.t, channels=ch, meta=res.meta)

    res, _ = fs4_tuning
    assert driven_wheels(res) == ("FL", "FR", "RL", "RR")
    m = loss_of_control_metrics(locked(res))
    assert m["lost_control"] and m["lost_control_cause"] == "driven wheel spun up or locked"
    assert 6.19 < m["lost_control_t"] < 6.25  # SLIP_TIME after the lock began
    one = ws.simulate("paper-tuning-manoeuvre", controller="mpc-esc", duration=7.0)
    assert driven_wheels(one) == ("RL", "RR")
    assert not loss_of_control_metrics(locked(one))["lost_control"]


def test_each_motor_s_estimate_is_judged_at_its_own_wheels(fs4):
    """The ESC truth of a motor is the optimum at its own wheels' load and friction (the
    fronts' load differs from the rears'); the car's plain figures are the worst motor's."""
    from wheelslip.sim.series import segments
    from wheelslip.tire import optimal_slip

    res = ws.simulate("paper-esc-cycles", controller="mpc-esc", config=fs4, duration=14.0)
    m = ws.compute_metrics(res, fs4)
    tire = fs4.make_tire()
    rms = {}
    for w in ("RL", "RR", "FL", "FR"):
        on = res[f"ctrl_{w}_esc_enabled"] > 0.5
        a, b = segments(on)[-1]
        last = slice(max(a, b - 100), b)  # the last event's end window (0.5 s)
        braking = bool(res["torque_request"][b - 1] < 0)
        fz, mu = float(np.mean(res[f"fz_{w}"][last])), float(res[f"mu_{w}"][b - 1])
        own = abs(optimal_slip(tire, np.array([fz]), mu=mu, braking=braking).kappa_paper[0])
        assert m[f"kappa_opt_true_{w}"] == pytest.approx(own, abs=1e-5), w
        errs = m[f"esc_event_end_errors_{w}"]
        rms[w] = float(np.sqrt(np.mean(np.square(errs))))
    assert abs(m["kappa_opt_true_FL"] - m["kappa_opt_true_RL"]) > 5e-5  # 10 x the tolerance
    worst = max(rms, key=rms.get)
    assert m["esc_event_end_errors"] == m[f"esc_event_end_errors_{worst}"]


@pytest.mark.parametrize("bad", [float("nan"), 1e200, -1e30])
def test_a_sample_no_car_gives_leaves_the_shared_speed_estimate_as_it_was(fs4, bad):
    """A lost a_x frame (NaN) once, or a value no car produces: the estimate holds over it and
    goes on, as each stack holds on such a sample (before, the NaN, or 5e197 m/s, stayed in the
    shared estimate and every stack handed its motor to the driver for the rest of the run)."""
    from wheelslip.setup.resolve import multi_motor_for
    from wheelslip.signals import Measurement

    ctrl = multi_motor_for(fs4, "mpc-esc")
    ctrl.reset()
    r = fs4.vehicle.sensors.wheel_radius
    for k in range(200):
        m = Measurement(t=k * 0.005, wheel_speed=np.full(4, 20.0 / r), vx_est=20.0,
                        torque_request=5.0, ax=bad if k == 100 else 0.0,
                        ground_speed=float("nan"))
        ctrl.step(m)
        if k == 100:
            held = ctrl.diagnostics["vx_est"]
    assert held == pytest.approx(20.0, abs=0.1)
    assert ctrl.diagnostics["vx_est"] == pytest.approx(20.0, abs=0.1)
