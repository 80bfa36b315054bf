"""Physics of the plant: energy, free rolling, loads, cornering, LSD, step size, launch, stop."""

from __future__ import annotations

import numpy as np
import pytest

from wheelslip.vehicle.params import GRAVITY
from wheelslip.vehicle.plant import DEFAULT_DT

from .helpers import col, run

QUIET = {"sensors": {"wheel_speed_noise": 0.0, "accel_noise": 0.0, "yaw_rate_noise": 0.0}}


def _trapz(y, dt):
    return float(np.sum(0.5 * (y[1:] + y[:-1])) * dt)


def test_coast_down_energy_balance(make_plant):
    """Kinetic energy lost = aerodynamic drag work + rolling-resistance work, within 1 %."""
    plant = make_plant({"mu": 1.0}, overrides={"driveline": {"viscous_drag": 0.0}})
    plant.reset(vx0=60.0)
    first = plant.outputs.copy()
    _, out = run(plant, 30.0, lambda t: (0.0, 0.0, 0.0))
    out = np.vstack([first, out])
    ke = col(plant, out, "kinetic_energy")
    lost = ke[0] - ke[-1]
    w_aero = _trapz(col(plant, out, "power_aero"), plant.ts)
    w_roll = _trapz(col(plant, out, "power_roll"), plant.ts)
    assert lost > 1e6  # 60 -> ~30 m/s
    assert abs(lost - (w_aero + w_roll)) / lost < 0.01
    # the remaining dissipation (tire slip, shaft damping, LSD) closes the balance further
    w_other = sum(
        _trapz(col(plant, out, n), plant.ts) for n in ("power_lsd", "power_driveline")
    ) + sum(_trapz(col(plant, out, f"power_slip_{w}"), plant.ts) for w in ("FL", "FR", "RL", "RR"))
    assert abs(lost - (w_aero + w_roll + w_other)) / lost < 0.002


def test_free_rolling_wheel_has_no_slip(make_plant):
    plant = make_plant({"mu": 1.0})
    plant.reset(vx0=30.0)
    _, out = run(plant, 2.0, lambda t: (0.0, 0.0, 0.0))
    for w in ("FL", "FR"):
        assert np.max(np.abs(col(plant, out, f"kappa_{w}"))) < 2e-3  # rolling resistance only
        assert np.max(np.abs(col(plant, out, f"alpha_{w}"))) < 1e-6
        assert np.max(np.abs(col(plant, out, f"fy_{w}"))) < 1.0


def test_vertical_loads_sum_to_weight_plus_downforce(make_plant, car):
    plant = make_plant({"mu": 1.0})
    plant.reset(vx0=30.0)
    _, out = run(plant, 4.0, lambda t: (400.0 if t < 2 else -300.0, 0.0, 0.03 if t > 1 else 0.0))
    fz = sum(col(plant, out, f"fz_{w}") for w in ("FL", "FR", "RL", "RR"))
    expected = car.body.mass * GRAVITY + col(plant, out, "downforce")
    assert np.min([col(plant, out, f"fz_{w}") for w in ("FL", "FR", "RL", "RR")]) > 0
    np.testing.assert_allclose(fz, expected, rtol=1e-12)
    assert np.ptp(col(plant, out, "fz_FL")) > 500  # load transfer really happens


def test_steady_cornering_lateral_acceleration(make_plant):
    """Constant speed and steering: the measured a_y equals v^2 / R of the driven circle."""
    plant = make_plant({"mu": 1.0}, overrides=QUIET)
    plant.reset(vx0=20.0)

    def hold_speed(t):
        return (float(np.clip(80.0 + 400.0 * (20.0 - plant.state[3]), -300, 500)), 0.0, 0.03)

    _, out = run(plant, 10.0, hold_speed)
    tail = slice(-400, None)  # last 2 s
    x, y = col(plant, out, "x")[tail], col(plant, out, "y")[tail]
    # algebraic circle fit (Kasa): x^2 + y^2 = 2 a x + 2 b y + c
    a_mat = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    (cx, cy, c0), *_ = np.linalg.lstsq(a_mat, x**2 + y**2, rcond=None)
    radius = np.sqrt(c0 + cx**2 + cy**2)
    v = np.hypot(col(plant, out, "vx")[tail], col(plant, out, "vy")[tail])
    ay = col(plant, out, "ay")[tail]
    assert 40.0 < radius < 500.0
    assert np.ptp(v) < 0.05
    rel = abs(np.mean(ay) - np.mean(v**2) / radius) / (np.mean(v**2) / radius)
    assert rel < 2e-3


SPLIT = {"mu_left": 0.15, "mu_right": 1.0}


def _split_launch(make_plant, lsd, torque=400.0):
    plant = make_plant(SPLIT, overrides={"lsd": lsd, **QUIET})
    plant.reset(vx0=5.0)
    _, out = run(plant, 1.5, lambda t: (torque, 0.0, 0.0))
    return plant, out[-100:]


def test_lsd_bias_ratio_when_slipping(make_plant):
    """Preload 0: the slow (high-mu) side gets (1 + ramp)/(1 - ramp) times the fast side."""
    ramp = 0.4
    plant, out = _split_launch(make_plant, {"preload": 0.0, "ramp_drive": ramp})
    t_fast, t_slow = col(plant, out, "shaft_torque_RL"), col(plant, out, "shaft_torque_RR")
    assert np.min(col(plant, out, "omega_RL") - col(plant, out, "omega_RR")) > 5.0  # slipping
    np.testing.assert_allclose(t_slow / t_fast, (1 + ramp) / (1 - ramp), rtol=0.01)


def test_lsd_preload_plus_ramp(make_plant, car):
    plant, out = _split_launch(make_plant, {})
    t_l, t_r = col(plant, out, "shaft_torque_RL"), col(plant, out, "shaft_torque_RR")
    lock = car.lsd.preload + car.lsd.ramp_drive * (t_l + t_r)
    np.testing.assert_allclose(t_r - t_l, lock, rtol=0.01)
    np.testing.assert_allclose(col(plant, out, "lsd_torque"), -(t_r - t_l) / 2, rtol=1e-9)


def test_lsd_locks_where_open_differential_spins(make_plant, car):
    plant, out = _split_launch(make_plant, {"preload": 3000.0})
    dw_locked = np.abs(col(plant, out, "omega_RL") - col(plant, out, "omega_RR"))
    # the smooth friction law keeps a side-gear slip speed below its smoothing speed w0
    assert np.max(np.abs(col(plant, out, "lsd_speed_diff"))) < car.lsd.smoothing_speed
    assert np.max(dw_locked) < 0.5  # only the half-shaft twist difference
    plant, out = _split_launch(make_plant, {"preload": 0.0, "ramp_drive": 0.0, "ramp_coast": 0.0})
    t_l, t_r = col(plant, out, "shaft_torque_RL"), col(plant, out, "shaft_torque_RR")
    assert np.min(col(plant, out, "omega_RL") - col(plant, out, "omega_RR")) > 20.0
    np.testing.assert_allclose(t_l, t_r, rtol=0.02)  # open differential: equal torques


def _manoeuvre(t):
    tq = 150.0 if t < 3 else (120.0 if t < 5 else (-250.0 if t < 6.5 else 0.0))
    return tq, (0.4 if t > 6.5 else 0.0), (0.01 if 3.5 < t < 5 else 0.0)


def test_halving_the_step_changes_results_by_less_than_0p1_percent(make_plant):
    res = []
    for dt in (DEFAULT_DT, DEFAULT_DT / 2):
        plant = make_plant({"mu": 0.6}, overrides=QUIET, dt=dt)
        plant.reset(vx0=0.5)
        _, out = run(plant, 11.0, _manoeuvre)
        res.append(out)
    a, b = res
    assert np.max(col(plant, b, "kappa_RL")) > 0.05  # the launch slips the wheels
    assert abs(col(plant, b, "vx")[-1]) < 1e-3  # and it ends at standstill
    err = np.max(np.abs(a - b), axis=0) / np.maximum(np.max(np.abs(b), axis=0), 1e-9)
    for name in ("x", "y", "vx", "vy", "yaw_rate", "omega_RL", "omega_FL", "fz_RL", "motor_speed",
                 "shaft_torque_RL", "motor_torque"):
        assert err[plant.channels.index(name)] < 1e-3, name
    # slip is undefined at standstill and the tire forces of the stopping transient (locked
    # wheels releasing their carcass deflection) are stiff: compare those while moving
    moving = np.abs(col(plant, b, "vx")) > 1.0
    for name, tol in (("kappa_RL", 1e-3), ("kappa_FL", 1e-3), ("fx_RL", 1e-3), ("fy_FL", 1e-3),
                      ("fy_RR", 1e-3), ("fx_FL", 2e-3)):
        # (fx_FL: 0.11 % at the instant the front wheels lock, measured at dt = 2.5 ms)
        ka, kb = col(plant, a, name)[moving], col(plant, b, name)[moving]
        assert np.max(np.abs(ka - kb)) / np.max(np.abs(kb)) < tol, name


@pytest.mark.parametrize("torque", [150.0, 500.0])
def test_launch_from_half_a_metre_per_second_without_slip_oscillation(make_plant, torque):
    """Well-posed low speed: the slip rises, a driveline-shuffle transient dies out within
    0.6 s (each swing smaller than the last) and no oscillation is sustained."""
    plant = make_plant({"mu": 1.0}, overrides=QUIET)
    plant.reset(vx0=0.5)
    t, out = run(plant, 3.0, lambda t: (torque, 0.0, 0.0))
    assert col(plant, out, "vx")[-1] > 5.0
    for w in ("RL", "RR"):
        k = col(plant, out, f"kappa_t_{w}")
        assert np.all(np.isfinite(k)) and np.min(k) > -1e-3
        ext = k[1:-1][(np.diff(k)[:-1] * np.diff(k)[1:]) < 0]  # local extrema
        swings = np.abs(np.diff(ext))
        swings = swings[swings > 1e-4 * np.max(k)]
        assert np.all(np.diff(swings) < 0), swings  # decaying, never growing
        late = k[t > 0.6]
        ext = late[1:-1][(np.diff(late)[:-1] * np.diff(late)[1:]) < 0]
        ripple = np.max(np.abs(np.diff(ext)), initial=0.0)
        assert ripple < 0.05 * np.mean(np.abs(late)), ripple


def test_braking_to_standstill_holds_the_car(make_plant):
    plant = make_plant({"mu": 1.0}, overrides=QUIET)
    plant.reset(vx0=20.0)
    _, out = run(plant, 8.0, lambda t: (0.0, 0.6, 0.0))
    vx, x = col(plant, out, "vx"), col(plant, out, "x")
    stop = int(np.argmax(vx < 0.01))
    assert 0 < stop < len(vx) - 600
    assert np.min(vx) > -0.5  # a carcass spring-back of about a centimetre, no reversing
    assert np.max(x) - x[-1] < 0.02  # < 2 cm back
    assert np.ptp(x[-500:]) < 1e-4  # then it stands still: no creeping
    assert np.max(np.abs(vx[-500:])) < 1e-3
    for w in ("FL", "FR", "RL", "RR"):
        assert np.max(np.abs(col(plant, out, f"omega_{w}")[-500:])) < 1e-3


def test_holds_on_a_grade(make_plant):
    plant = make_plant({"mu": 1.0, "grade": 0.1}, overrides=QUIET)
    plant.reset(vx0=0.0)
    _, out = run(plant, 4.0, lambda t: (0.0, 0.5, 0.0))
    x = col(plant, out, "x")
    assert np.ptp(x[-400:]) < 1e-4
    assert abs(x[-1]) < 0.05


def test_rear_wheels_spin_at_60_mps_on_mu_0p6(make_plant):
    for torque, sign in ((500.0, 1.0), (-500.0, -1.0)):
        plant = make_plant({"mu": 0.6}, overrides=QUIET)
        plant.reset(vx0=60.0)
        _, out = run(plant, 1.5, lambda t, tq=torque: (tq, 0.0, 0.0))
        assert np.max(sign * col(plant, out, "kappa_RL")) > 0.15, torque
