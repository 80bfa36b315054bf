"""The speed estimator when every wheel can be driven (``estimator.driven_wheels = "all"``) and
with a ground-speed sensor, on synthetic four-wheel data: a true vx profile, every wheel slipping
5..15 % (each its own slow wave) in a launch and under braking at the friction limit, Gaussian
wheel-speed and a_x noise (the default car's 0.02 rad/s and 0.05 m/s^2).

The error is ``|v_est - vx| / max(vx, 1 m/s)`` from the start of the manoeuvre (a coasting or
standing phase of 0.3 s before it primes the filter), the bound 1 % over the whole manoeuvre and
0.3 % after its first 0.5 s."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wheelslip as ws
from wheelslip.control.config import EstimatorConfig, ModelConfig
from wheelslip.control.speed import SpeedState, speed_params, speed_update
from wheelslip.errors import ConfigError
from wheelslip.vehicle.sensors import sensor_params

TS = 0.005  #: s
R = 0.325  #: m, the ECU's wheel radius (the wheels' true one too: no radius error here)
PRE = 0.3  #: s of standing / coasting before the manoeuvre
V_FLOOR = 1.0  #: m/s, the relative error's floor (a launch starts at rest)
WHEEL_NOISE = 0.02  #: rad/s
ACCEL_NOISE = 0.05  #: m/s^2
DRIVE_TORQUE = 400.0  #: N m, far beyond free_torque
SEEDS = (1, 2, 3)


def manoeuvre(kind: str, seed: int, duration: float = 3.0):
    """Times (s; 0 at the manoeuvre's start), true vx (m/s), the a_x samples (the period's mean,
    as the IMU's anti-alias filter gives it, m/s^2) and each wheel's slip magnitude (n, 4)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round((duration + PRE) / TS)) + 1) * TS - PRE
    ramp = np.minimum(1.0, np.maximum(t, 0.0) / 0.1)  # the torque builds up over 0.1 s
    if kind == "launch":
        a, v0 = 8.0 * ramp, 0.0
    else:  # braking at the friction limit on all four wheels from 40 m/s
        a, v0 = -10.0 * ramp, 40.0
    v = v0 + np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * TS)])
    a = np.concatenate([[0.0], np.diff(v) / TS])
    phase, freq = rng.uniform(0.0, 2.0 * math.pi, 4), rng.uniform(0.5, 3.0, 4)
    slip = 0.05 + 0.05 * (1.0 + np.sin(2.0 * math.pi * freq * t[:, None] + phase))
    slip[t < 0.0] = 0.0
    return t, v, a, slip, rng


def estimate(mode: str, kind: str, seed: int, *, ground: bool = False, ax_offset: float = 0.0,
             hydraulic: bool = False, ground_noise: float = 0.02, dropout: bool = False):
    """The estimator over :func:`manoeuvre`: (times, true vx, estimate). Drive: DRIVE_TORQUE;
    braking: regen of -DRIVE_TORQUE, or the hydraulic brake (``hydraulic``). ``ground``: a
    ground-speed sensor of ``ground_noise`` (m/s), every other sample lost if ``dropout``."""
    t, v, a, slip, rng = manoeuvre(kind, seed)
    sign = 1.0 if kind == "launch" else -1.0
    p = speed_params(EstimatorConfig(driven_wheels=mode, ground_speed=ground,
                                     ground_speed_noise=ground_noise), ModelConfig(), TS)
    st = SpeedState()
    est = np.empty_like(v)
    for k in range(t.shape[0]):
        w = v[k] * (1.0 + sign * slip[k]) / R + rng.normal(0.0, WHEEL_NOISE, 4)
        ax = float(a[k] + ax_offset + rng.normal(0.0, ACCEL_NOISE))
        on = t[k] >= 0.0
        u = 0.0 if not on else (DRIVE_TORQUE if sign > 0 else (0.0 if hydraulic
                                                                else -DRIVE_TORQUE))
        brake = 0.5 if on and sign < 0 and hydraulic else 0.0
        vg = float(v[k] + rng.normal(0.0, ground_noise)) if ground else math.nan
        if dropout and k % 2:
            vg = math.nan
        est[k] = speed_update(st, tuple(w.tolist()), ax, u, brake, R * 0.5 * (w[0] + w[1]),
                              R, R, vg, p)
    return t, v, est


def errors(t, v, est) -> tuple[float, float]:
    """The largest relative error over the manoeuvre and after its first 0.5 s (-)."""
    rel = np.abs(est - v) / np.maximum(v, V_FLOOR)
    return float(rel[t >= 0.0].max()), float(rel[t > 0.5].max())


@pytest.mark.parametrize("kind", ["launch", "braking"])
@pytest.mark.parametrize("seed", SEEDS)
def test_all_mode_within_one_percent_where_the_rear_mode_follows_the_slip(kind, seed):
    """Measured (seeds 1..5): "all" at most 0.27 % in the launch (0.13 % after 0.5 s) and
    0.07 % braking on regen; "rear" trusts the slipping front wheels: 10-28 %."""
    all_max, all_late = errors(*estimate("all", kind, seed))
    rear_max, _ = errors(*estimate("rear", kind, seed))
    assert all_max <= 0.01 and all_late <= 0.003
    assert rear_max >= 0.05


def test_all_mode_under_the_hydraulic_brakes():
    """The hydraulic brake on all four: "all" bounds the estimate from below by the faster
    axle ("rear" integrates a_x alone: as good here, with no a_x error; both 0.07 %)."""
    for seed in SEEDS:
        e_max, e_late = errors(*estimate("all", "braking", seed, hydraulic=True))
        assert e_max <= 0.01 and e_late <= 0.003


@pytest.mark.parametrize("kind", ["launch", "braking"])
def test_the_ground_speed_sensor_removes_an_a_x_error(kind):
    """An a_x offset of 0.1 m/s^2 (a 1 % grade, a pitch or a sensor offset) integrates to
    1.4-2.9 % after 0.5 s with the wheels as bounds alone; with the ground-speed sensor (0.02
    m/s) measured at most 0.35 % in the launch (where 0.02 m/s is 0.5 % of the speed at 0.5 s),
    0.11 % braking. (Without an a_x error the sensor's noise costs a little: 0.18 % after 0.5 s
    in the launch, 1.2 % at walking pace, 0.10 % braking.)"""
    for seed in SEEDS:
        _, alone = errors(*estimate("all", kind, seed, ax_offset=0.1))
        e_max, e_late = errors(*estimate("all", kind, seed, ax_offset=0.1, ground=True))
        assert alone > 0.01
        assert e_late <= (0.004 if kind == "launch" else 0.002) and e_late < alone / 4
        assert e_max <= (0.025 if kind == "launch" else 0.002)  # at rest: the sensor's noise


def test_a_lost_ground_speed_sample_is_skipped_and_an_absent_sensor_ignored():
    """NaN (no reading) skips the update; every other sample lost still holds 0.3 %; a car
    without the sensor ignores a finite input (the estimate is the same to the bit)."""
    _, e_late = errors(*estimate("all", "braking", 1, ax_offset=0.1, ground=True, dropout=True))
    assert e_late <= 0.003
    t, v, est = estimate("all", "launch", 1)
    p = speed_params(EstimatorConfig(driven_wheels="all"), ModelConfig(), TS)
    a, b = SpeedState(), SpeedState()
    w = (30.0, 30.2, 31.0, 31.1)
    for k in range(50):
        x = speed_update(a, w, 1.0, 100.0, 0.0, 9.8, R, R, math.nan, p)
        y = speed_update(b, w, 1.0, 100.0, 0.0, 9.8, R, R, 5.0 + k, p)
        assert x == y


#: A torsional rebound after a lock: the wheels' speed above the car's per sample (-), as an
#: in-wheel car's after a lock at 1.8 m/s (7 samples, up to 10 % above).
REBOUND = (0.02, 0.05, 0.07, 0.08, 0.08, 0.07, 0.05)


def _rebound(bound_time: float, profile: tuple[float, ...]) -> list[float]:
    """Regen braking at 2 m/s and -3 m/s^2, every wheel 1 % below the car, except from sample
    60 on, where all four read ``profile`` above it; the estimate's error per sample (m/s),
    less the error before."""
    p = speed_params(EstimatorConfig(driven_wheels="all", bound_time=bound_time),
                     ModelConfig(), TS)
    st, v, err = SpeedState(), 2.0, []
    for k in range(120):
        z = v * (1.0 + profile[k - 60] if 60 <= k < 60 + len(profile) else 0.99)
        prime = v + 3.0 * TS  # (the first sample: the filter starts at the true speed)
        err.append(speed_update(st, (z / R,) * 4, -3.0, -200.0, 0.0, prime, R, R, math.nan, p)
                   - v)
        v -= 3.0 * TS
    return [e - err[59] for e in err]


def test_a_wheel_s_rebound_above_the_car_does_not_lift_a_braking_estimate():
    """Under braking no wheel turns faster than the car except in a torsional rebound, which
    crosses the car's speed for a few samples; at its turning point it changes with the car,
    and the rate term lets it through. An axle bounds the estimate only after ``bound_time``
    beyond it: the rebound leaves the estimate where it was (without, it is lifted), and an
    estimate truly below the wheels is still pulled up once that time has passed."""
    assert max(map(abs, _rebound(0.05, REBOUND))) < 0.002
    assert max(_rebound(0.0, REBOUND)) > 0.02
    late = _rebound(0.05, (0.03,) * 40)  # the estimate is 3 % below the wheels throughout
    assert abs(late[60 + 8]) < 0.002 and late[60 + 12] > 0.02


def test_the_rear_mode_is_the_default_and_a_finite_ground_input_needs_the_sensor():
    cfg = EstimatorConfig()
    assert cfg.driven_wheels == "rear" and not cfg.ground_speed
    p = speed_params(cfg, ModelConfig(), TS)
    assert not p.front_driven and not p.ground


def test_a_car_with_a_ground_speed_sensor_gives_the_estimator_its_fields():
    cfg = ws.load_config(overrides={"vehicle": {"sensors": {
        "ground_speed": True, "ground_speed_noise": 0.03, "ground_speed_delay": 0.01}}})
    from wheelslip.setup import controller_config_for

    e = controller_config_for(cfg).estimator
    assert e.ground_speed and e.ground_speed_noise == 0.03 and e.ground_speed_delay == 0.01
    assert not controller_config_for(ws.load_config()).estimator.ground_speed


def test_the_simulated_sensor_reads_the_true_speed():
    """The loop samples it (delayed, noisy) and records ``meas_ground_speed``; a car
    without one records the channels it always did."""
    cfg = ws.load_config(overrides={"vehicle": {"sensors": {
        "ground_speed": True, "ground_speed_noise": 0.0, "ground_speed_delay": 0.01}}})
    res = ws.simulate("launch", controller="mpc-esc", config=cfg, duration=1.0)
    g, vx = res["meas_ground_speed"], res["vx"]
    np.testing.assert_array_equal(g[2:], vx[:-2])  # two periods late, no noise
    assert "meas_ground_speed" not in ws.simulate("launch", controller="mpc-esc",
                                                  duration=0.2).channels


@pytest.mark.parametrize("overrides,message", [
    ({"controller": {"estimator": {"driven_wheels": "front"}}},
     "controller.estimator.driven_wheels: expected 'rear' or 'all', got 'front'"),
    ({"vehicle": {"sensors": {"ground_speed": "yes"}}},
     "vehicle.sensors.ground_speed: expected true or false, got 'yes'"),
    ({"vehicle": {"sensors": {"ground_speed_noise": -0.1}}},
     "vehicle.sensors.ground_speed_noise: expected a number >= 0, got -0.1"),
    ({"controller": {"estimator": {"ground_speed_noise": -0.1}}},
     "controller.estimator.ground_speed_noise: expected a number >= 0, got -0.1"),
])
def test_bad_values_are_one_line_errors(overrides, message):
    with pytest.raises(ConfigError) as err:
        ws.load_config(overrides=overrides)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_ground_speed_delay_is_a_whole_number_of_periods():
    cfg = ws.load_config(overrides={"vehicle": {"sensors": {"ground_speed_delay": 0.007}}})
    with pytest.raises(ConfigError, match=r"^sensors.ground_speed_delay: expected a multiple "
                       r"of the period 0.005 s, got 0.007 s"):
        sensor_params(cfg.vehicle.sensors, 0.005)


def test_the_ground_speed_channel_replays_and_goes_on_the_bus_only_with_a_reading(tmp_path):
    import can

    from wheelslip.codegen.dbc import log_frames
    from wheelslip.replay.inputs import ECU_INPUTS, measurements_from

    t = np.arange(4) * TS
    ch = {c: np.ones(4) for c in ECU_INPUTS}
    assert all(math.isnan(m.ground_speed) for m in measurements_from(t, ch, R))
    ch["meas_ground_speed"] = np.array([10.0, math.nan, 10.01, 10.02])
    assert [m.ground_speed for m in measurements_from(t, ch, R)][2] == 10.01
    log = log_frames(t, ch, tmp_path / "run.log")
    with can.LogReader(str(log)) as frames:
        ids = [f.arbitration_id for f in frames]
    assert ids.count(0x140) == 3 and ids.count(0x100) == 4


@pytest.mark.parametrize("reading", [math.nan, math.inf, -math.inf])
def test_no_ground_speed_reading_is_no_fault(reading):
    """The stack with the sensor configured and no reading (not finite): no bad input, no
    plausibility or diagnosis fault of its own (the same fault code), the same commands and
    estimate to the bit as without the sensor."""
    from wheelslip.control import make_controller
    from wheelslip.control.config import ControllerConfig
    from wheelslip.signals import Measurement

    with_sensor = make_controller("mpc-esc", ControllerConfig.model_validate(
        {"estimator": {"ground_speed": True}}))
    without = make_controller("mpc-esc", ControllerConfig())
    for c in (with_sensor, without):
        c.reset()
    r = ControllerConfig().model.wheel_radius
    active = 0
    for k in range(400):
        v = 20.0 + 0.01 * k
        slip = 1.25 if 100 <= k < 300 else 1.0  # the rear wheels spin: slip control acts
        m = Measurement(wheel_speed=np.array([v, v, slip * v, slip * v]) / r, vx_est=v, ax=2.0,
                        torque_request=400.0, ground_speed=reading)
        a, b = with_sensor.step(m), without.step(m)
        d, e = with_sensor.diagnostics, without.diagnostics
        assert d["mode"] != "fault" and d["fault_code"] == e["fault_code"]
        assert (a.motor_torque, a.active, d["vx_est"]) == (b.motor_torque, b.active, e["vx_est"])
        active += a.active
    assert active > 50
