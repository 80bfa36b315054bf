"""Vehicle and road configuration: defaults load, bad values are one-line ConfigErrors."""

from __future__ import annotations

import pytest

from wheelslip.config import validate
from wheelslip.errors import ConfigError
from wheelslip.vehicle.params import default_car_path, load_vehicle_config
from wheelslip.vehicle.plant import Plant
from wheelslip.vehicle.road import RoadConfig


def test_default_car_has_every_value_annotated():
    lines = [
        ln for ln in default_car_path().read_text().splitlines()
        if "=" in ln and not ln.lstrip().startswith("#")
    ]
    assert len(lines) > 40
    missing = [ln for ln in lines if "#" not in ln and not ln.startswith("name")]
    assert missing == []


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"body": {"mass": -1.0}}, r"body\.mass: expected a number > 0, got -1.0$"),
        ({"body": {"masss": 1.0}}, r"body\.masss: unknown key 'masss' \(valid keys: mass, "),
        ({"body": {"cg_to_front": 3.5}}, r"body: .*cg_to_front must be < wheelbase"),
        ({"wheels": {"inertia_rear": 0.0}}, r"wheels\.inertia_rear"),
        ({"lsd": {"ramp_drive": 1.0}}, r"lsd\.ramp_drive: expected a number < 1"),
        ({"brakes": {"balance_front": 1.2}}, r"brakes\.balance_front"),
        ({"motor": {"torque_max": "a lot"}}, r"motor\.torque_max"),
        ({"aero": {"drag_area": float("nan")}}, r"aero\.drag_area"),
    ],
)
def test_bad_vehicle_values(overrides, match):
    with pytest.raises(ConfigError, match=match) as exc:
        load_vehicle_config(overrides=overrides)
    assert "\n" not in str(exc.value)


def test_user_file_merges_onto_default(tmp_path):
    f = tmp_path / "car.toml"
    f.write_text("[vehicle.body]\nmass = 1300.0\n")
    v = load_vehicle_config(f)
    assert v.body.mass == 1300.0
    assert v.aero == load_vehicle_config().aero
    f.write_text("[body]\nmass = -3\n")
    with pytest.raises(ConfigError, match=r"car.toml: body\.mass"):
        load_vehicle_config(f)


@pytest.mark.parametrize(
    ("road", "match"),
    [
        ({"time_steps": [[2.0, 0.4, 0.4], [1.0, 0.6, 0.6]]}, r"time_steps.*increasing"),
        ({"mu": -0.1}, r"mu: "),
        ({"distance_steps": [[5.0, 0.4]]}, r"distance_steps"),
        ({"frictio": 0.5}, r"frictio: unknown key"),
    ],
)
def test_bad_road(road, match):
    with pytest.raises(ConfigError, match=match):
        validate(RoadConfig, road, "road")


def test_step_ratio_and_delays_checked(car, tire):
    with pytest.raises(ConfigError, match=r"ts/dt must be an integer"):
        Plant(car, tire, ts=0.005, dt=0.003)
    with pytest.raises(ConfigError, match=r"motor\.delay: expected a multiple of dt"):
        Plant(load_vehicle_config(overrides={"motor": {"delay": 0.0013}}), tire, dt=0.001)
    with pytest.raises(ConfigError, match=r"sensors\.imu_delay"):
        Plant(load_vehicle_config(overrides={"sensors": {"imu_delay": 0.007}}), tire)
    with pytest.raises(ConfigError, match=r"hold_time_constant"):
        Plant(load_vehicle_config(overrides={"brakes": {"hold_time_constant": 0.001}}), tire)
    no_delay = load_vehicle_config(overrides={"motor": {"delay": 0.0}})
    Plant(no_delay, tire, ts=0.005, dt=0.005 / 3)  # 3 steps per period is fine


def test_road_profile_values():
    r = RoadConfig(
        mu=0.6, mu_right=0.5, time_steps=[(4.0, 0.4, 0.3)], time_ramp=1.0,
        distance_steps=[(100.0, 1.0, 1.0)],
    )
    assert r.mu_at(0.0, 0.0) == (0.6, 0.5)
    assert r.mu_at(4.5, 0.0) == pytest.approx((0.5, 0.4))
    assert r.mu_at(9.0, 50.0) == pytest.approx((0.4, 0.3))
    assert r.mu_at(9.0, 100.0) == (1.0, 1.0)  # a passed distance step overrides time steps
