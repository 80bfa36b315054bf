"""Cars with more than one motor on the compiled loop: each motor's C library under the compiled
coordinator (shared speed estimate in C, request split, yaw limit, the rear stacks' stability
scale) gives the Python coordinator's numbers bit for bit, channel by channel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wheelslip.codegen import find_compiler
from wheelslip.scenarios import get_scenario
from wheelslip.setup.config import load_config
from wheelslip.sim.runner import simulate
from wheelslip.sweep.faults import FaultsConfig, with_faults

from .test_compiled_loop import assert_same, both

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


@pytest.fixture(autouse=True)
def _own_cache(tmp_path_factory, monkeypatch):
    """C libraries built into a cache of this test session."""
    monkeypatch.setenv("WHEELSLIP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


def car(name: str, **changes):
    """Example car ``name`` with ``changes`` ({"vehicle.sensors": {...}, ...}) merged in."""
    base = load_config(EXAMPLES / name)
    d = base.model_dump()
    for path, values in changes.items():
        node = d
        for key in path.split("."):
            node = node[key]
        node.update(values)
    return type(base).model_validate(d)


@pytest.mark.parametrize(("name", "scenario", "controller"), [
    ("fs_4wd_car.toml", "paper-braking-mu-drop", "mpc-esc"),
    ("fs_4wd_car.toml", "launch", "pid-smc"),
    ("gt_axle_car.toml", "paper-tuning-manoeuvre", "mpc-esc"),
    ("gt_axle_car.toml", "paper-braking-mu-drop", "pid"),
])
def test_each_motor_s_stack_bit_for_bit(name, scenario, controller):
    cfg = load_config(EXAMPLES / name)
    py, cl = both(scenario, controller, config=cfg)
    assert_same(py, cl)
    assert cl.meta["loop"] == "compiled, C controller"
    for motor in cl.meta["motors"]:
        assert cl[f"ctrl_{motor}_active"].mean() > 0.05, motor  # slip control in the comparison


def test_the_yaw_limit_and_the_speed_cycles_bit_for_bit():
    """The yaw limit at a tolerance it meets in the tuning manoeuvre's corner (it changes the
    commands: the comparison covers its caps), and the speed-cycle driver over 30 s."""
    cfg = car("fs_4wd_car.toml", **{"controller.split": {"yaw_limit": True,
                                                         "yaw_rate_tolerance": 0.01}})
    py, cl = both("paper-tuning-manoeuvre", "mpc-esc", config=cfg)
    assert_same(py, cl)
    free = simulate("paper-tuning-manoeuvre", controller="mpc-esc",
                    config=load_config(EXAMPLES / "fs_4wd_car.toml"))
    assert np.max(np.abs(free["ctrl_FL_torque_cmd"] - cl["ctrl_FL_torque_cmd"])) > 1e-3
    py, cl = both("paper-esc-cycles", "mpc-esc", config=cfg, duration=30.0, seed=3)
    assert_same(py, cl)


def test_a_ground_speed_sensor_noise_and_delays_bit_for_bit():
    """The shared estimator fusing a ground-speed sensor, on noisy delayed wheel speeds."""
    cfg = car("fs_4wd_car.toml", **{"vehicle.sensors": {
        "ground_speed": True, "ground_speed_noise": 0.05, "wheel_speed_noise": 0.05,
        "accel_noise": 0.2, "wheel_speed_delay": 0.01}})
    py, cl = both("paper-braking-mu-drop", "mpc-esc", config=cfg, seed=4)
    assert_same(py, cl)
    assert np.isfinite(cl["meas_ground_speed"]).all()


def test_the_sweeps_wheel_speed_dropouts_bit_for_bit():
    faults = FaultsConfig(wheel_dropout_prob=0.05, wheel_dropout_samples=3,
                          wheel_dropout_mode="nan", wheel_dropout_wheels=["FL", "RR"])
    sc = with_faults(get_scenario("paper-tuning-manoeuvre"), faults, 7, 0.33)
    py, cl = both(sc, "mpc-esc", config=load_config(EXAMPLES / "gt_axle_car.toml"),
                  duration=5.0)
    assert_same(py, cl)
    assert np.isnan(cl["meas_omega_FL"]).any()
