"""From tuning to the ECU: tune-export writes best.toml, export-c takes it (or the session), and
the exported controller carries the best P, Q, N on the session's car."""

from __future__ import annotations

import json
import tomllib

import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.tune.session import open_session

runner = CliRunner()


def _run(*args):
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res


def _sources(d):
    return {p.name: p.read_text() for p in d.iterdir() if p.suffix in (".c", ".h")}


def test_tune_export_best_toml_then_export_c(tmp_path):
    car = tmp_path / "car.toml"
    car.write_text("[vehicle.motor]\ntorque_max = 300.0\n")
    f = tmp_path / "s.sqlite"
    _run("tune", "--oracle", "engineer", "--session", f, "--iterations", 2, "--duration", 1,
         "--n-initial", 2, "--config", car, "--robustness", "none")
    _run("tune-export", f, "--out", tmp_path / "t", "--no-verify")
    best_toml = tmp_path / "t" / "best.toml"
    data = tomllib.loads(best_toml.read_text())
    with open_session(f) as s:
        p, q, n = (float(v) for v in s.best)
    assert data["controller"]["mpc"] == {"P": p, "Q": q, "N": int(n)}
    assert data["vehicle"]["motor"]["torque_max"] == 300.0  # the session's car came along
    _run("export-c", "--config", best_toml, "--out", tmp_path / "a")
    _run("export-c", "--session", f, "--out", tmp_path / "b")
    man = json.loads((tmp_path / "a" / "manifest.json").read_text())
    mpc = man["config"]["mpc"]
    assert (mpc["P"], mpc["Q"], mpc["N"]) == (p, q, int(n))
    assert man["parameters"]["WSC_TORQUE_MAX"] == 300.0
    assert _sources(tmp_path / "a") == _sources(tmp_path / "b")  # the same controller either way
    _run("simulate", "launch", "--duration", "0.2", "--no-plots", "--config", best_toml,
         "--out", tmp_path / "sim")


def test_export_c_session_refusals(tmp_path):
    f = tmp_path / "s.sqlite"
    _run("tune", "--oracle", "engineer", "--session", f, "--iterations", 2, "--duration", 1,
         "--n-initial", 2, "--robustness", "none")
    res = runner.invoke(app, ["export-c", "--session", str(f), "--config", str(f), "--out",
                              str(tmp_path / "x")])
    assert res.exit_code == 2 and res.output.startswith("error: --session: expected either")


@pytest.mark.parametrize(("toml", "du_max"), [
    ("", 200.0),  # the default car: 500 N m, 40 000 N m/s
    ("[vehicle.motor]\ntorque_max = 60.0\nregen_torque_max = 60.0\n", 24.0),
    ("[vehicle.motor]\ntorque_max = 60.0\nregen_torque_max = 60.0\n"
     "[controller.limits]\nrate_max = 10000.0\n", 50.0),  # set by the user: kept
])
def test_every_exported_limit_follows_the_car(tmp_path, toml, du_max):
    from wheelslip.setup import controller_config_for
    from wheelslip.setup.config import load_config

    car = tmp_path / "car.toml"
    car.write_text(toml)
    _run("export-c", "--config", car, "--out", tmp_path / "c")
    par = json.loads((tmp_path / "c" / "manifest.json").read_text())["parameters"]
    cfg = load_config(car)
    assert par["WSC_DU_MAX"] == pytest.approx(du_max)
    assert par["WSC_TORQUE_MAX"] == cfg.vehicle.motor.torque_max
    assert par["WSC_TORQUE_MIN"] == -cfg.vehicle.motor.regen_torque_max
    assert par["WSC_COUNTER"] <= cfg.vehicle.motor.torque_max
    # the simulated controller has the same limit as the exported one
    assert controller_config_for(cfg).limits.rate_max * cfg.simulation.ts == pytest.approx(du_max)


def test_export_c_session_exports_the_controller_the_session_tuned(tmp_path):
    """A session that tuned the PID + SMC baseline exports pid-smc with its tuned gains (not the
    default mpc-esc); --controller still overrides."""
    from wheelslip.reproduce import BASELINE_CONTROLLER, BASELINE_PARAMS
    from wheelslip.tune.oracle import paper_vs_oracle

    f = tmp_path / "base.sqlite"
    paper_vs_oracle(f, iterations=2, n_initial=2, params=BASELINE_PARAMS,
                    controller=BASELINE_CONTROLLER)
    _run("export-c", "--session", f, "--out", tmp_path / "b")
    man = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert man["controller"] == BASELINE_CONTROLLER
    with open_session(f) as s:
        kp = float(s.best[0])
    assert man["config"]["pid"]["kp"] == pytest.approx(kp, rel=1e-12)
    _run("export-c", "--session", f, "--controller", "mpc-esc", "--out", tmp_path / "m")
    assert json.loads((tmp_path / "m" / "manifest.json").read_text())["controller"] == "mpc-esc"


def test_best_toml_header_names_every_manoeuvre_of_the_session():
    from wheelslip.tune.session_export import _manoeuvres
    from wheelslip.tune.session_spec import SessionSpec

    one = SessionSpec(scenario="launch")
    two = SessionSpec(scenario="launch", extra_scenarios=("paper-braking-mu-drop",))
    assert _manoeuvres(one) == "scenario launch"
    assert _manoeuvres(two) == "scenarios launch, paper-braking-mu-drop"
