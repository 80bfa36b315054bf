"""Defaults that follow the car: derived values against independent computations, the order in
which defaults, derived values and the user's settings win, and the manoeuvres' speed scaling."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import wheelslip as ws
from wheelslip.cli import app
from wheelslip.control.mpc import REFERENCE_AXLE, wheel_gain
from wheelslip.scenarios.scenario import TOP_SPEED_SHARE
from wheelslip.setup import controller_config_for
from wheelslip.setup.derive import (
    REFERENCE_MU,
    cornering_model,
    derived_overrides,
    effective_wheel_inertia,
    static_rear_wheel_load,
)
from wheelslip.vehicle.params import GRAVITY, top_speed

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
CARS = [None, "gt_car.toml", "fs_car.toml", "light_car.toml", "heavy_car.toml"]


def _cfg(car):
    return ws.load_config(None if car is None else EXAMPLES / car)


@pytest.mark.parametrize("car", CARS)
def test_the_estimators_start_at_the_tires_optimum_at_the_rear_static_load(car):
    cfg = _cfg(car)
    tire = cfg.make_tire()
    b = cfg.vehicle.body
    fz = b.mass * GRAVITY * b.cg_to_front / b.wheelbase / 2.0
    assert static_rear_wheel_load(cfg.vehicle) == pytest.approx(fz)
    k = np.linspace(0.0, 0.3, 30001)  # a dense grid (optimal_slip refines a coarse one)
    fx = tire.on_road(REFERENCE_MU).fx_pure(np.full_like(k, fz), k)
    k_opt = k[np.argmax(fx)]
    esc = controller_config_for(cfg).esc
    lo, hi = esc.kappa_min, esc.kappa_max
    expect = min(max(k_opt, lo + 0.1 * (hi - lo)), hi - 0.1 * (hi - lo))
    assert esc.kappa_init == pytest.approx(expect, abs=2e-5)


@pytest.mark.parametrize("car", CARS)
def test_the_understeer_gradient_is_the_cars_own(car):
    """The derived gradient is measured on the car (not the package's 0.0015, which is 12 x the
    default car's own), inside the kept range; the default car's is the documented figure."""
    cfg = _cfg(car)
    k_us = controller_config_for(cfg).stability.understeer_gradient
    assert 0.0 <= k_us < 0.01
    if car is None:  # the default car, measured once and written in the docs
        assert k_us == pytest.approx(1.05e-4, rel=0.05)


def test_the_users_value_beats_the_derived_one_and_the_derived_the_default():
    cfg = _cfg("gt_car.toml")
    d = derived_overrides(cfg)
    assert controller_config_for(cfg).esc.kappa_init == d["esc"]["kappa_init"]
    mine = ws.load_config(EXAMPLES / "gt_car.toml",
                          overrides={"controller": {"esc": {"kappa_init": 0.031}}})
    assert controller_config_for(mine).esc.kappa_init == 0.031
    assert d["esc"]["kappa_init"] != pytest.approx(0.031)


@pytest.mark.parametrize("car", CARS)
def test_the_pid_keeps_its_gain_per_unit_of_wheel_acceleration(car):
    """kp x b is the same on every car: the PID's loop gain does not depend on the axle."""
    cfg = _cfg(car)
    v = cfg.vehicle
    b = wheel_gain(v.driveline.gear_ratio, effective_wheel_inertia(v), v.sensors.wheel_radius)
    kp = controller_config_for(cfg).pid.kp
    default_kp = ws.load_config(None).controller.pid.kp
    assert kp * b == pytest.approx(default_kp * wheel_gain(*REFERENCE_AXLE), rel=1e-9)


def test_top_speed_is_the_lower_of_the_motor_limit_and_the_power_balance():
    cfg = _cfg("light_car.toml")
    v = cfg.vehicle
    vt = top_speed(v)
    drag = 0.5 * v.aero.air_density * v.aero.drag_area * vt ** 3
    roll = 0.015 * v.body.mass * GRAVITY * vt
    assert drag + roll == pytest.approx(v.motor.power_max * v.driveline.efficiency, rel=1e-9)
    assert vt < v.motor.speed_max * v.sensors.wheel_radius / v.driveline.gear_ratio
    default = ws.load_config(None).vehicle  # the default car: its motor's speed limit
    assert top_speed(default) == pytest.approx(
        default.motor.speed_max * default.sensors.wheel_radius / default.driveline.gear_ratio)


def test_a_manoeuvre_beyond_the_cars_top_speed_is_scaled_to_it():
    sc = ws.get_scenario("paper-esc-cycles")
    assert sc.within(100.0) is sc  # 60 m/s is within 85 % of 100 m/s
    fast = sc.within(50.0)
    s = TOP_SPEED_SHARE * 50.0 / 60.0
    assert fast.vx0 == pytest.approx(20.0 * s) and fast.v_max == pytest.approx(60.0 * s)
    assert "speeds x" in fast.description


def test_check_config_prints_what_was_derived_and_why():
    out = CliRunner().invoke(app, ["check-config", str(EXAMPLES / "heavy_car.toml")])
    assert out.exit_code == 0, out.output
    assert "controller.esc.kappa_init" in out.output and "rear static load" in out.output
    assert "mpc weight scale" in out.output
    bad = CliRunner().invoke(app, ["check-config", str(EXAMPLES / "sweep_gt.toml")])
    assert bad.exit_code == 2 and len(bad.output.strip().splitlines()) == 1


def test_fields_the_configuration_sets_are_not_derived_and_cost_nothing(monkeypatch):
    """controller_config_for derives only what the configuration leaves open: a sweep run whose
    nominal values are pinned neither searches the tire's optimum nor steps a steady corner."""
    import wheelslip.setup.derive as derive

    cfg = _cfg("gt_car.toml")
    full = {d.path: d.value for d in derive.derived_controller_values(cfg)}
    skip = frozenset(derive.OPTIMUM_FIELDS + (derive.UNDERSTEER_FIELD,))

    def refuse(*_a, **_k):
        raise AssertionError("derived although set")

    monkeypatch.setattr(derive, "optimal_slip", refuse)
    monkeypatch.setattr(derive, "understeer_gradient", refuse)
    rest = {d.path: d.value for d in derive.derived_controller_values(cfg, skip=skip)}
    assert rest == {k: v for k, v in full.items() if k not in skip}
    assert derive.set_paths({"esc": {"kappa_init": 0.04}}, {"pid": {"kp": 1.0}}) == {
        "esc.kappa_init", "pid.kp"}


def test_the_rear_cornering_stiffness_follows_the_tire_under_downforce():
    """``cornering_model``: both rear tires' cornering stiffness at their static load, and its
    change with downforce as a quadratic through the tire's at one and two static loads added;
    below two it stays within 3 % of the tire's (measured 2.8 %)."""
    cfg = _cfg("fs_4wd_car.toml")
    tire = cfg.make_tire()
    d = {x.path.split(".")[1]: x.value for x in cornering_model(cfg.vehicle, tire)}
    fz = static_rear_wheel_load(cfg.vehicle)

    def ky(load):
        f = tire.forces(np.full(2, load), np.zeros(2), np.array([1e-3, -1e-3]))
        return abs(float(f.fy[0] - f.fy[1])) / 2e-3

    assert d["cornering_stiffness_rear"] == pytest.approx(2.0 * ky(fz))
    for x, tol in ((1.0, 1e-9), (2.0, 1e-9), (0.25, 0.03), (0.5, 0.03), (1.5, 0.03)):
        model = 1.0 + x * (d["cornering_stiffness_load1"] + x * d["cornering_stiffness_load2"])
        assert model * ky(fz) == pytest.approx(ky(fz * (1.0 + x)), rel=tol), x


def test_check_config_of_a_multi_motor_car_shows_each_rear_stack_s_cornering_model():
    """The rear stacks' sideslip model is derived from the tire and shown with its reason (the
    front stacks run without a stability layer: none); a value the file sets is kept."""
    out = CliRunner().invoke(app, ["check-config", str(EXAMPLES / "fs_4wd_car.toml"), "--json"])
    assert out.exit_code == 0
    motors = json.loads(out.stdout)["motors"]

    def rows(name):
        return {r["field"]: r for r in motors[name]["derived"]}

    rl = rows("RL")["controller.model.cornering_stiffness_rear"]
    assert rl["value"] == rl["derived"] > 10_000.0 and "cornering stiffness" in rl["why"]
    assert "controller.model.cornering_stiffness_rear" not in rows("FL")
