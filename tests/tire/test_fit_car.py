"""A fitted file on a car: `tire fit --radius` with the car's tire radius gives a file the car
simulates without the ECU-radius warning (and with another radius, the warning); `tire report`
at the car's static wheel loads passes its checks."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest
from test_fit_tested import rig_case
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.setup.config import load_config
from wheelslip.setup.derive import static_rear_wheel_load
from wheelslip.tire import load, load_default
from wheelslip.tire.measured import write_measurements

runner = CliRunner()
HEAVY = Path(__file__).resolve().parents[2] / "examples" / "heavy_car.toml"


@pytest.fixture(scope="module")
def fitted(shared_tires, tmp_path_factory):
    """The MF 6.1 sample's rig grid (3376-13504 N, 2 % noise) fitted from the packaged slick
    with --radius 0.33 (the slick's, the tire the example cars' ECU radius 0.325 m was set for)
    and 0.36."""
    assert load_default().r0 == 0.33
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        truth = load(shared_tires / "MagicFormula61_Paramerters.tir")
    d = tmp_path_factory.mktemp("car")
    write_measurements(rig_case(truth, seed=2)[0], d / "rig.csv")
    out = {}
    for r0 in (0.33, 0.36):
        out[r0] = d / f"fitted_{r0}.tir"
        r = runner.invoke(app, ["tire", "fit", str(d / "rig.csv"), "--out", str(out[r0]),
                                "--radius", str(r0), "--no-plots"])
        assert r.exit_code == 0, r.output
    return d, out


def _car(d: Path, tir: Path) -> Path:
    """The heavy example car (5.1 kN on a rear wheel) on ``tir`` instead of the slick."""
    text = HEAVY.read_text()
    text = re.sub(r"\[tire\]\n(?:(?:LKX|LMUX|\s+#).*\n)*", f'[tire]\nfile = "{tir.name}"\n', text)
    car = d / f"car_{tir.stem}.toml"
    car.write_text(text)
    return car


def _simulate(car: Path, out: Path) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = runner.invoke(app, ["simulate", "launch", "--config", str(car), "--duration", "0.2",
                                "--out", str(out), "--no-plots"])
    assert r.exit_code == 0, r.output
    return [str(w.message) for w in caught] + r.stderr.splitlines()


def test_fitted_file_on_the_car(fitted):
    d, out = fitted
    car = _car(d, out[0.33])
    cfg = load_config(car)
    assert cfg.tire.file == out[0.33].name and load(out[0.33]).r0 == 0.33
    fz_rear = static_rear_wheel_load(cfg.vehicle)
    assert 5000.0 < fz_rear < 5200.0  # inside the data's 3376-13504 N
    said = _simulate(car, d / "sim")
    assert not [m for m in said if "wheel_radius" in m], said
    # the same data fitted with another radius: the car's ECU radius is then 9 % off
    said = _simulate(_car(d, out[0.36]), d / "sim36")
    assert [m for m in said if "wheel_radius = 0.325 m is" in m], said
    # tire report at the car's static wheel loads (front, rear): the file's range covers them
    b = cfg.vehicle.body
    fz_front = 0.5 * b.mass * 9.81 * (b.wheelbase - b.cg_to_front) / b.wheelbase
    r = runner.invoke(app, ["tire", "report", str(out[0.33]), "--loads",
                            f"{fz_front:.0f},{fz_rear:.0f}", "--out", str(d / "rep"), "--no-plots"])
    assert r.exit_code == 0 and "checks passed" in r.stdout, r.output
    # a load below the data's (a light car's): the same check fails
    r = runner.invoke(app, ["tire", "report", str(out[0.33]), "--loads", "2000",
                            "--out", str(d / "rep2"), "--no-plots"])
    assert r.exit_code == 0 and "1 check(s) failed" in r.stdout, r.output
