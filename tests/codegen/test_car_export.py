"""The ECU export of a car with more than one motor (``export-c`` on it): every motor's
controller, the shared speed estimator and the coordinator in C, one torque output per motor,
equal to the Python coordinator bit for bit on a closed-loop run's measurements."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import wheelslip as ws
from wheelslip.cli import app
from wheelslip.codegen import export_c, find_compiler
from wheelslip.codegen.multi import CarController, build_car
from wheelslip.errors import CodegenError
from wheelslip.setup.config import load_config
from wheelslip.setup.resolve import multi_motor_for

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


class Recording:
    """The Python coordinator, recording what it read and what it commanded each sample."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.seen: list = []
        self.commands: list = []

    def reset(self):
        self.inner.reset()

    def step(self, meas):
        self.seen.append(dataclasses.replace(meas, wheel_speed=meas.wheel_speed.copy()))
        cmd = self.inner.step(meas)
        self.commands.append((cmd, self.inner.diagnostics))
        return cmd

    @property
    def diagnostics(self):
        return self.inner.diagnostics


@pytest.mark.parametrize(("car", "controller", "scenario"), [
    ("fs_4wd_car.toml", "mpc-esc", "paper-braking-mu-drop"),
    ("fs_4wd_car.toml", "pid-smc", "launch"),
    ("gt_axle_car.toml", "mpc-esc", "paper-tuning-manoeuvre"),
])
def test_the_exported_car_commands_every_motor_as_python_does(tmp_path, car, controller,
                                                               scenario):
    cfg = load_config(EXAMPLES / car)
    out = export_c(cfg, tmp_path / "car", controller=controller, check=True)
    rec = Recording(multi_motor_for(cfg, controller))
    res = ws.simulate(scenario, controller=rec, config=cfg)
    ecu = CarController(build_car(out), tuple(res.meta["motors"]))
    for meas, (cmd, want) in zip(rec.seen, rec.commands, strict=True):
        got = ecu.step(meas)
        assert got.motor_torques == cmd.motor_torques, meas.t
        assert (got.active, got.kappa_ref) == (cmd.active, cmd.kappa_ref), meas.t
        d = ecu.diagnostics
        for k in ("vx_est", *(f"{m}_{x}" for m in res.meta["motors"]
                              for x in ("kappa_hat", "mode_id", "fault_code", "torque_cmd"))):
            assert d[k] == want[k], (k, meas.t)
    active = np.array([c.active for c, _ in rec.commands])
    assert active.mean() > 0.05  # slip control in the comparison
    manifest = json.loads((out / "manifest.json").read_text())
    assert [m["name"] for m in manifest["motors"]] == list(res.meta["motors"])


def test_export_c_of_a_multi_motor_car_through_the_cli(tmp_path):
    r = CliRunner().invoke(app, ["export-c", "--config", str(EXAMPLES / "gt_axle_car.toml"),
                                 "--out", str(tmp_path / "c"), "--controller", "pid"])
    assert r.exit_code == 0, r.output
    header = (tmp_path / "c" / "wheelslip_multi.h").read_text()
    assert "#define WHEELSLIP_MULTI_front 1" in header
    assert "ws_real motor_torque[2];" in header


def test_motors_whose_controllers_differ_in_structure_are_refused_in_one_line():
    cfg = load_config(EXAMPLES / "gt_axle_car.toml")
    dt = cfg.vehicle.drivetrain
    assert dt.front is not None
    front = dt.front.model_copy(update={  # a longer delay line in front
        "motor": dt.front.motor.model_copy(update={"delay": 0.02})})
    cfg = cfg.model_copy(update={"vehicle": cfg.vehicle.model_copy(update={
        "drivetrain": dt.model_copy(update={"front": front})})})
    with pytest.raises(CodegenError, match="differs in structure") as e:
        export_c(cfg, "/nonexistent/never-written", controller="mpc-esc")
    assert "\n" not in str(e.value)
    # ... which the simulator still runs compiled: each motor its own library
    res = ws.simulate("launch", controller="mpc-esc", config=cfg, duration=1.0)
    assert res.meta["loop"] == "compiled, C controller"


def test_hostile_inputs_keep_every_motor_s_command_finite_and_within_its_limits(tmp_path):
    """The car's export stepped on random samples where any input may be NaN, infinite, huge
    or of the wrong sign: every motor's command stays finite and within its motor's limits,
    and ordinary samples afterwards drive the car again."""
    from wheelslip.signals import Measurement

    cfg = load_config(EXAMPLES / "fs_4wd_car.toml")
    out = export_c(cfg, tmp_path / "car", controller="mpc-esc")
    manifest = json.loads((out / "manifest.json").read_text())
    motors = manifest["motors"]
    ecu = CarController(build_car(out), tuple(m["name"] for m in motors))
    rng = np.random.default_rng(7)
    bad = np.array([np.nan, np.inf, -np.inf, 1e308, -1e308, -50.0, 0.0])
    r = cfg.vehicle.sensors.wheel_radius

    def sample(k, hostile):
        if hostile:
            vals = rng.normal([20 / r] * 4 + [0, 0, 0, 20, 10, 0, 0, np.nan],
                              [5] * 4 + [3, 3, 0.3, 2, 10, 0.1, 0.05, 1])
            hit = rng.random(vals.size) < 0.3
            vals[hit] = rng.choice(bad, hit.sum())
        else:  # a car at 20 m/s, the driver asking for 10 N m
            vals = np.array([20 / r] * 4 + [0, 0, 0, 20, 10, 0, 0, np.nan])
            vals[:4] += rng.normal(0.0, 0.02, 4)
        return Measurement(t=k * 0.005, wheel_speed=vals[:4], ax=vals[4], ay=vals[5],
                           yaw_rate=vals[6], vx_est=vals[7], torque_request=vals[8],
                           brake_pedal=abs(vals[9]), steering=vals[10], ground_speed=vals[11])

    for k in range(3000):
        cmd = ecu.step(sample(k, hostile=k < 2000))
        for m, u in zip(motors, cmd.motor_torques, strict=True):
            assert np.isfinite(u) and -m["regen_max"] <= u <= m["drive_max"], (k, m["name"], u)
    assert ecu.diagnostics["vx_est"] == pytest.approx(20.0, abs=0.5)  # ordinary samples again
    assert min(cmd.motor_torques) > 0.0  # ... drive every motor


def test_gain_sets_of_a_multi_motor_car_are_refused_in_one_line(tmp_path):
    cfg = load_config(EXAMPLES / "gt_axle_car.toml")
    with pytest.raises(CodegenError, match="--gain-set: a car with more than one motor") as e:
        export_c(cfg, tmp_path / "c", gain_sets=[(cfg, "again")])
    assert "\n" not in str(e.value)
    assert not (tmp_path / "c").exists()
