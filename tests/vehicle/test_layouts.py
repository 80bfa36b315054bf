"""Drivetrain layouts of the plant: four in-wheel motors and a motor per axle, against the numpy
reference, the energy balance, the physics each layout must show, and one-line config errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wheelslip.errors import ConfigError
from wheelslip.setup.config import load_config
from wheelslip.signals import PlantInput
from wheelslip.tire import load_default
from wheelslip.vehicle import dynamics as D
from wheelslip.vehicle import layout as LY
from wheelslip.vehicle.params import load_vehicle_config
from wheelslip.vehicle.plant import Plant
from wheelslip.vehicle.reference import rhs_reference
from wheelslip.vehicle.road import RoadConfig

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
WHEELS = LY.WHEELS


@pytest.fixture(scope="module")
def in_wheel():
    return load_config(EXAMPLES / "fs_4wd_car.toml")


@pytest.fixture(scope="module")
def axle_motors():
    return load_config(EXAMPLES / "gt_axle_car.toml")


def _tire(cfg):
    from wheelslip.setup.resolve import tire_for

    return tire_for(cfg)


def _plant(cfg, road=None, overrides=None, **kw) -> Plant:
    vehicle = cfg.vehicle
    if overrides:
        vehicle = vehicle.model_copy(update=overrides)
    return Plant(vehicle, _tire(cfg), road if road is not None else {"mu": 1.0}, **kw)


def _drive(plant: Plant, duration: float, torques, brake=0.0, steer=0.0):
    """Step with ``torques(t)`` -> one command per motor; returns outputs (n, channels)."""
    n = int(round(duration / plant.ts))
    out = np.empty((n + 1, len(plant.channels)))
    out[0] = plant.outputs
    u = PlantInput(brake_pedal=brake, steering=steer)
    for k in range(n):
        u.motor_torques = tuple(torques(plant.t))
        plant.step(u)
        out[k + 1] = plant.outputs
    return out


def _col(plant, out, name):
    return out[:, plant.channels.index(name)]


@pytest.mark.parametrize("car", ["in_wheel", "axle_motors"])
@pytest.mark.parametrize("vx", [0.3, 8.0, 40.0])
def test_multi_motor_rhs_equals_numpy_reference(car, vx, request):
    cfg = request.getfixturevalue(car)
    road = RoadConfig(mu=0.9, mu_right=0.6, time_steps=[(1.0, 0.5, 0.7)], time_ramp=2.0,
                      grade=0.02)
    plant = _plant(cfg, road)
    rng = np.random.default_rng(int(vx * 7) + len(plant.motors))
    for _ in range(5):
        x = plant.initial_state(vx)
        x[LY.X_VY] = rng.normal(0, 0.3)
        x[LY.X_R] = rng.normal(0, 0.2)
        x[LY.X_OM : LY.X_OM + 4] *= 1 + rng.normal(0, 0.05, 4)
        x[LY.X_KT : LY.X_KT + 8] = rng.normal(0, 0.05, 8)
        x[LY.X_BR] = rng.uniform(0, 0.4)
        x[[LY.X_AXF, LY.X_AYF]] = rng.normal(0, 3, 2)
        for m in range(len(plant.motors)):
            o = LY.OFF_MOTOR + m * LY.N_MOTOR
            x[int(plant.par[o + LY.M_XTM])] = rng.uniform(-0.8, 0.8) * plant.par[o + LY.M_TREG]
            if plant.par[o + LY.M_KIND] == LY.KIND_AXLE:
                x[int(plant.par[o + LY.M_XWM])] *= 1 + rng.normal(0, 0.03)
                xth = int(plant.par[o + LY.M_XTH])
                x[xth : xth + 2] = rng.normal(0, 0.02, 2)
        u = np.zeros(LY.NU)
        u[1], u[2] = rng.uniform(0, 1), rng.normal(0, 0.05)
        for m in range(len(plant.motors)):
            u[LY.motor_input(m)] = rng.uniform(-300, 300)
        t = rng.uniform(0, 3)
        dx, out = D.rhs_outputs(t, x, u, plant.par)
        dx_ref, ref = rhs_reference(t, x, u, cfg.vehicle, plant.tire.packed, road)
        np.testing.assert_allclose(dx, dx_ref, rtol=1e-9, atol=1e-12)
        for q in ("fx", "fy", "fz", "brake_torque", "kappa"):
            got = out[[plant.channels.index(f"{q}_{w}") for w in WHEELS]]
            np.testing.assert_allclose(got, ref[q], rtol=1e-9, atol=1e-9, err_msg=q)


@pytest.mark.parametrize("car", ["in_wheel", "axle_motors"])
def test_energy_balance_in_drive_and_regen(car, request):
    """Motor work = kinetic energy gained + every loss (aero, rolling, tire slip, driveline,
    LSD, brakes), within 0.2 % of the energy turned over, through drive, a lift and regen."""
    cfg = request.getfixturevalue(car)
    plant = _plant(cfg)
    plant.reset(vx0=10.0)
    peak = [plant.par[LY.OFF_MOTOR + m * LY.N_MOTOR + LY.M_TMAX] for m in range(len(plant.motors))]

    def torques(t):
        s = 0.3 if t < 3.0 else (0.0 if t < 4.0 else -0.3)
        return [s * p for p in peak]

    out = _drive(plant, 6.0, torques)
    ke = _col(plant, out, "kinetic_energy")

    def work(name):
        y = _col(plant, out, name)
        return float(np.sum(0.5 * (y[1:] + y[:-1])) * plant.ts)

    motor = work("power_motor")
    losses = sum(work(n) for n in ("power_aero", "power_roll", "power_lsd", "power_driveline",
                                   "power_brake"))
    losses -= sum(work(f"power_slip_{w}") for w in WHEELS)  # F_x v_sx < 0: dissipated
    gained = ke[-1] - ke[0]
    assert motor > 2e4
    assert abs(motor - losses - gained) < 2e-3 * (abs(motor) + abs(losses) + abs(gained))


def test_in_wheel_motors_drive_their_own_wheels(in_wheel):
    """A command to one motor drives its wheel alone (no differential couples them); each
    motor's torque, target and speed are recorded; the rotor adds G^2 J to its wheel."""
    plant = _plant(in_wheel)
    plant.reset(vx0=15.0)
    out = _drive(plant, 0.5, lambda t: [0.0, 0.0, 8.0, 0.0])  # FL only (order RL RR FL FR)
    assert plant.motors == ("RL", "RR", "FL", "FR")
    assert _col(plant, out, "motor_torque_FL")[-1] == pytest.approx(8.0, rel=1e-3)
    assert np.max(np.abs(_col(plant, out, "motor_torque_RL"))) == 0.0
    g = in_wheel.vehicle.driveline.gear_ratio
    drive_fl = _col(plant, out, "drive_torque_FL")[-1]
    assert drive_fl == pytest.approx(8.0 * 0.95 * g, rel=0.01)  # x efficiency, less drag
    kap = {w: _col(plant, out, f"kappa_{w}")[-1] for w in WHEELS}
    assert kap["FL"] > 0.01 and max(abs(kap[w]) for w in ("FR", "RL", "RR")) < 0.005
    om_fl = _col(plant, out, "omega_FL")[-1]
    assert _col(plant, out, "motor_speed_FL")[-1] == pytest.approx(g * om_fl, rel=1e-12)


def test_in_wheel_split_friction_launch_each_side_its_own_torque(in_wheel):
    """Equal torques on a split road (left 0.3, right 1.0): the left wheels spin, the right ones
    hold and keep their torque (no differential couples the sides)."""
    plant = _plant(in_wheel, {"mu_left": 0.3, "mu_right": 1.0})
    plant.reset(vx0=2.0)
    out = _drive(plant, 1.0, lambda t: [8.0] * 4)
    left = max(_col(plant, out, "kappa_RL")[-40:].min(), _col(plant, out, "kappa_FL")[-40:].min())
    right = max(_col(plant, out, "kappa_RR")[-40:].max(), _col(plant, out, "kappa_FR")[-40:].max())
    assert left > 0.3  # spinning on 0.3
    assert right < 0.2  # holding on 1.0
    assert np.ptp(_col(plant, out, "lsd_torque")) == 0.0  # no differential
    assert _col(plant, out, "drive_torque_FR")[-1] == pytest.approx(8.0 * 0.95 * 14.9, rel=0.01)


def test_axle_motors_front_axle_and_regen_only(axle_motors):
    """The front motor drives the front axle through its own differential; with
    ``regen_only`` a drive command to it gives no torque while regen still does."""
    plant = _plant(axle_motors)
    plant.reset(vx0=20.0)
    assert plant.motors == ("rear", "front")
    out = _drive(plant, 0.5, lambda t: [0.0, 150.0])
    assert _col(plant, out, "motor_torque_front")[-1] == pytest.approx(150.0, rel=1e-3)
    fl = _col(plant, out, "drive_torque_FL")[-1] + _col(plant, out, "drive_torque_FR")[-1]
    assert fl == pytest.approx(150.0 * 0.97 * 8.0, rel=0.03)  # shafts carry G eta T
    assert _col(plant, out, "kappa_FL")[-1] > 0.002 > abs(_col(plant, out, "kappa_RL")[-1])
    front = axle_motors.vehicle.drivetrain.front.model_copy(update={"regen_only": True})
    dt = axle_motors.vehicle.drivetrain.model_copy(update={"front": front})
    plant = _plant(axle_motors, overrides={"drivetrain": dt})
    plant.reset(vx0=20.0)
    out = _drive(plant, 0.3, lambda t: [0.0, 150.0])
    assert np.max(np.abs(_col(plant, out, "motor_torque_front"))) == 0.0
    out = _drive(plant, 0.3, lambda t: [0.0, -150.0])
    assert _col(plant, out, "motor_torque_front")[-1] == pytest.approx(-150.0, rel=1e-3)


def test_each_motor_has_its_own_transport_delay(in_wheel):
    """A front motor with 10 ms of delay answers 10 ms after a rear one with 2.5 ms."""
    front = in_wheel.vehicle.drivetrain.front
    slow = front.model_copy(update={"motor": front.motor.model_copy(update={"delay": 0.01})})
    dt = in_wheel.vehicle.drivetrain.model_copy(update={"front": slow})
    plant = _plant(in_wheel, overrides={"drivetrain": dt}, ts=0.0025)  # a period per step
    plant.reset(vx0=10.0)
    out = _drive(plant, 0.05, lambda t: [10.0] * 4)
    t = np.arange(out.shape[0]) * plant.ts

    def onset(name):
        return t[np.argmax(_col(plant, out, name) > 0.5)]

    assert onset("motor_torque_FL") - onset("motor_torque_RL") == pytest.approx(0.0075, abs=1e-9)


def test_one_command_per_motor_is_required(in_wheel):
    plant = _plant(in_wheel)
    plant.reset(vx0=5.0)
    with pytest.raises(ConfigError, match="motor_torques: the in-wheel layout takes one command"):
        plant.step(PlantInput(motor_torque=10.0))
    with pytest.raises(ConfigError, match="motor_torques: expected 4 commands"):
        plant.step(PlantInput(motor_torques=(1.0, 2.0)))


def test_rear_axle_layout_is_the_default_and_unchanged():
    car = load_vehicle_config()
    plant = Plant(car, load_default(), {"mu": 1.0})
    assert car.drivetrain.layout == "rear-axle-lsd" and plant.motors == ("rear",)
    assert len(plant.state) == LY.NX and plant.channels == LY.CHANNELS


@pytest.mark.parametrize("overrides, message", [
    ({"drivetrain": {"layout": "in-wheel"}}, "drivetrain.front: the in-wheel layout needs"),
    ({"drivetrain": {"layout": "four-wheel"}}, "drivetrain.layout"),
    ({"drivetrain": {"front": {"motor": load_vehicle_config().motor.model_dump(),
                               "gear_ratio": 3.0, "efficiency": 0.9}}},
     "rear-axle-lsd layout has no front"),
    ({"drivetrain": {"layout": "axle-motors", "front": {
        "motor": load_vehicle_config().motor.model_dump(), "gear_ratio": 8.0,
        "efficiency": 0.95}}}, "halfshaft_stiffness: expected a number > 0"),
    ({"drivetrain": {"layout": "in-wheel", "front": {
        "motor": load_vehicle_config().motor.model_dump(), "gear_ratio": -1.0,
        "efficiency": 0.95}}}, "drivetrain.front.gear_ratio"),
])
def test_bad_drivetrain_is_one_line_naming_the_field(overrides, message):
    with pytest.raises(ConfigError, match=message) as err:
        load_vehicle_config(overrides=overrides)
    assert "\n" not in str(err.value)


def test_a_front_motor_delay_off_the_step_is_refused(in_wheel):
    front = in_wheel.vehicle.drivetrain.front
    odd = front.model_copy(update={"motor": front.motor.model_copy(update={"delay": 0.001})})
    dt = in_wheel.vehicle.drivetrain.model_copy(update={"front": odd})
    with pytest.raises(ConfigError, match="drivetrain.front.motor.delay: expected a multiple"):
        _plant(in_wheel, overrides={"drivetrain": dt})
