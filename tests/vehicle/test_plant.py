"""Plant interface: determinism, sensors, divergence, channels."""

from __future__ import annotations

import numpy as np
import pytest

from wheelslip.errors import SimulationDiverged
from wheelslip.signals import PlantInput
from wheelslip.slip import paper_slip
from wheelslip.vehicle import layout as LY
from wheelslip.vehicle.sensors import estimate_slip

from .helpers import run


def _measure(plant, seed, n=300):
    meas = [plant.reset(vx0=20.0, seed=seed)]
    u = PlantInput(motor_torque=300.0, steering=0.01)
    meas += [plant.step(u) for _ in range(n)]
    return np.array([[*m.wheel_speed, m.ax, m.ay, m.yaw_rate, m.vx_est] for m in meas])


def test_same_seed_same_numbers(make_plant):
    a = _measure(make_plant({"mu": 0.6}), seed=7)
    b = _measure(make_plant({"mu": 0.6}), seed=7)
    c = _measure(make_plant({"mu": 0.6}), seed=8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.max(np.abs(a - c)) < 1.0  # only the noise differs


def test_sensor_delay_and_front_wheel_speed_estimate(make_plant):
    quiet = {"sensors": {"wheel_speed_noise": 0.0, "accel_noise": 0.0, "yaw_rate_noise": 0.0,
                         "wheel_speed_delay": 0.01, "imu_delay": 0.005}}
    plant = make_plant({"mu": 1.0}, overrides=quiet)
    plant.reset(vx0=20.0)
    truth, meas = [], []
    for _ in range(50):
        meas.append(plant.step(PlantInput(motor_torque=400.0)))
        truth.append(plant.outputs.copy())
    truth = np.array(truth)
    om = truth[:, LY.O_OM : LY.O_OM + 4]
    w = np.array([m.wheel_speed for m in meas])
    np.testing.assert_array_equal(w[2:], om[:-2])  # two periods of delay
    ax = np.array([m.ax for m in meas])
    np.testing.assert_array_equal(ax[1:], truth[:-1, LY.O_AX])  # one period
    m = meas[-1]
    r = plant.sensors.radius
    assert m.vx_est == pytest.approx(r * 0.5 * (m.wheel_speed[0] + m.wheel_speed[1]))
    np.testing.assert_array_equal(
        estimate_slip(m, 0.33), paper_slip(m.wheel_speed[2:], m.vx_est, 0.33)
    )
    assert estimate_slip(m, 0.33)[0] > 0.0  # driving slip of the rear wheels


def test_divergence_names_time_and_state(make_plant):
    plant = make_plant({"mu": 1.0})
    plant.reset(vx0=10.0)
    x = plant.state.copy()
    x[LY.X_OM + 2] = np.nan
    plant.reset(state=x)
    with pytest.raises(SimulationDiverged, match=r"t = 0\.005 s: state (\w+) = nan"):
        plant.step(PlantInput())
    x = plant.initial_state(10.0)
    x[LY.X_VY] = 100.0  # out of the generous physical range (60 m/s)
    plant.reset(state=x)
    with pytest.raises(SimulationDiverged, match=r"t = 0\.005 s: state vy = 9\d\.\d+ \(expected"):
        plant.step(PlantInput())


def test_channels_and_state_names(make_plant):
    plant = make_plant()
    plant.reset(vx0=5.0)
    assert len(plant.channels) == len(set(plant.channels)) == plant.outputs.shape[0]
    assert len(plant.state_names) == plant.state.shape[0]
    for name in ("omega_RL", "kappa_FL", "fx_RR", "fz_FL", "mu_RR", "alpha_FR", "motor_torque",
                 "motor_speed", "lsd_torque", "shaft_torque_RL", "brake_torque_FL", "power_motor",
                 "power_slip_RL", "kinetic_energy", "ax", "ay", "x"):
        assert name in plant.channels
    _, out = run(plant, 0.1, lambda t: (0.0, 0.0, 0.0))
    assert plant.t == pytest.approx(0.1)


def test_road_mu_reaches_each_wheel(make_plant):
    road = {"mu": 1.0, "mu_right": 0.5, "distance_steps": [[10.0, 0.3, 0.3]]}
    plant = make_plant(road)
    plant.reset(vx0=20.0)
    idx = [plant.channels.index(f"mu_{w}") for w in LY.WHEELS]
    _, out = run(plant, 0.2, lambda t: (0.0, 0.0, 0.0))  # ~4 m
    np.testing.assert_allclose(out[-1, idx], [1.0, 0.5, 1.0, 0.5])
    # front axle (a = 1.65 m ahead of the CoG) reaches the 10 m step before the rear axle
    _, out = run(plant, 0.3, lambda t: (0.0, 0.0, 0.0))
    s = out[:, plant.channels.index("distance")]
    i = int(np.argmax((s > 10.0 - 1.65 + 0.1) & (s < 10.0 + 1.35 - 0.1)))
    assert out[i, idx[0]] == pytest.approx(0.3) and out[i, idx[2]] == 1.0
