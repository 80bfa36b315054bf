"""The front door: ``import wheelslip`` is light, lists the curated API, and
examples/front_door.py (the README's example) runs start to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import wheelslip

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "front_door.py"
API = ["simulate", "compute_metrics", "save_run", "load_config", "get_scenario",
       "make_controller", "check_controller", "load_tire", "Plant", "CGLISp", "generate_c",
       "build_c", "load_c"]


def test_import_is_light_and_the_api_resolves():
    code = ("import sys, wheelslip; print(sorted(m for m in sys.modules if "
            "m.startswith('wheelslip')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "['wheelslip']"  # no numpy, no subpackage, not even the version
    assert sorted(API) == sorted(n for n in wheelslip.__all__ if n != "__version__")
    for name in API:
        assert callable(getattr(wheelslip, name)), name
    assert wheelslip.load_tire is __import__("wheelslip.tire", fromlist=["load"]).load


def test_the_front_doors_controller_is_the_one_simulate_runs():
    """ws.make_controller(name, cfg) is made for the car of cfg, as simulate makes it: the same
    configuration, and a run with the object equals the run with the name, bit for bit."""
    cfg = wheelslip.load_config(EXAMPLE.parent / "gt_car.toml")
    ctrl = wheelslip.make_controller("mpc-esc", cfg)
    assert ctrl.config.model.gear_ratio == cfg.vehicle.driveline.gear_ratio
    assert ctrl.config.limits.torque_max == cfg.vehicle.motor.torque_max
    by_name = wheelslip.simulate("launch", controller="mpc-esc", config=cfg, duration=0.5,
                                 loop="python")
    by_obj = wheelslip.simulate("launch", controller=ctrl, config=cfg, duration=0.5)
    assert (by_obj["motor_torque_cmd"] == by_name["motor_torque_cmd"]).all()
    default = wheelslip.make_controller("mpc-esc")  # the package's car, not a bare default
    assert default.config.model.gear_ratio == wheelslip.load_config().vehicle.driveline.gear_ratio


def test_the_front_doors_controller_of_a_multi_motor_car_is_simulate_s():
    """On a car with a motor per wheel the front door gives simulate's coordinator of a stack
    per motor: a run with the object equals the run with the name, motor for motor."""
    from wheelslip.control.multi import MultiMotorController

    cfg = wheelslip.load_config(EXAMPLE.parent / "fs_4wd_car.toml")
    ctrl = wheelslip.make_controller("mpc-esc", cfg)
    assert isinstance(ctrl, MultiMotorController) and len(ctrl.stacks) == 4
    by_name = wheelslip.simulate("launch", controller="mpc-esc", config=cfg, duration=0.5)
    by_obj = wheelslip.simulate("launch", controller=ctrl, config=cfg, duration=0.5)
    for m in by_name.meta["motors"]:
        assert (by_obj[f"ctrl_{m}_torque_cmd"] == by_name[f"ctrl_{m}_torque_cmd"]).all()
        assert by_name[f"ctrl_{m}_active"].max() == 1.0


def test_unknown_name_is_an_attribute_error():
    try:
        wheelslip.simulat  # noqa: B018
    except AttributeError as err:
        assert "simulat" in str(err)
    else:
        raise AssertionError("no AttributeError")


def test_the_example_runs(tmp_path):
    res = subprocess.run([sys.executable, str(EXAMPLE), str(tmp_path / "out")], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["run", "pieces", "CGLISp", "C"], res.stdout
    metrics = json.loads((tmp_path / "out" / "run" / "metrics.json").read_text())
    assert metrics["lost_control"] is False
    assert (tmp_path / "out" / "run" / "result.csv").stat().st_size > 10_000
    assert (tmp_path / "out" / "c" / "wheelslip_ctrl.h").is_file()
    if "not built" not in lines[-1]:
        assert lines[-1].endswith("equal to Python's: True")
