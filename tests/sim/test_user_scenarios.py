"""Own cars and manoeuvres: the example FS car and my_car.toml load, TOML manoeuvres run, are
listed by `wheelslip scenarios`, and a malformed one is refused in one line."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import ScenarioError
from wheelslip.scenarios import get_scenario
from wheelslip.scenarios.user import ENV, load_scenario_file
from wheelslip.setup.config import load_config
from wheelslip.sim.runner import simulate

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
runner = CliRunner()


def test_the_fs_car_is_a_formula_student_car_with_every_value_sourced():
    cfg = load_config(EXAMPLES / "fs_car.toml")
    v = cfg.vehicle
    assert 260 <= v.body.mass <= 300 and v.motor.power_max == 80e3
    tire = cfg.make_tire()
    assert 10 * 0.0254 / 2 <= tire["RIM_RADIUS"] <= 13 * 0.0254 / 2 + 1e-9
    for line in (EXAMPLES / "fs_car.toml").read_text().splitlines():
        if "=" in line and not line.startswith("#") and not line.startswith("name"):
            assert "#" in line, f"value without its source or reasoning: {line}"


def test_my_car_from_the_readme_exists_and_loads():
    cfg = load_config(EXAMPLES / "my_car.toml")
    assert cfg.vehicle.body.mass == 1180.0 and cfg.controller.mpc.N == 1450
    assert "examples/my_car.toml" in (EXAMPLES.parent / "docs" / "usage.md").read_text()


def test_a_pedal_table_manoeuvre_runs_with_its_friction_steps():
    s = load_scenario_file(EXAMPLES / "manoeuvres" / "fs_acceleration.toml")
    assert s.name == "fs-acceleration" and tuple(s.road["time_steps"][0]) == (1.5, 0.6, 0.6)
    res = simulate(s, controller="none", duration=2.0, config=load_config(EXAMPLES / "fs_car.toml"))
    i = int(1.8 / res.dt)
    assert res["mu_RL"][i] == pytest.approx(0.6) and res["torque_request"][i] > 200


def test_a_speed_trace_is_followed_by_the_driver_model():
    res = simulate(str(EXAMPLES / "manoeuvres" / "speed_trace.toml"), controller="none",
                   duration=9.0)
    v = res["vx"]
    assert v[int(5.0 / res.dt)] == pytest.approx(20.0, abs=1.5)  # 5 -> 20 m/s by 5 s
    assert v[-1] < v[int(7.0 / res.dt)] - 2.0  # braking towards 8 m/s after 7 s


def test_scenarios_lists_user_manoeuvres_and_simulate_runs_them_by_name(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, str(EXAMPLES / "manoeuvres"))
    res = runner.invoke(app, ["scenarios"])
    assert res.exit_code == 0 and "fs-acceleration" in res.output
    assert "speed-trace-example" in res.output and "launch" in res.output
    assert get_scenario("fs-acceleration").duration == 4.5
    res = runner.invoke(app, ["simulate", "fs-acceleration", "--duration", "0.5", "--no-plots",
                              "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output


BAD = [
    ("[scenario]\nname = 'x'\nduration = 1\n[scenario.driver]\nthrottle = [[0, 2]]\n",
     "scenario.driver.throttle: expected values in [-1, 1], got 2"),
    ("[scenario]\nname = 'x'\nduration = 1\n[scenario.driver]\nthrotle = [[0, 1]]\n",
     "unknown key 'throtle' (valid keys: throttle, brake, steering, speed"),
    ("[scenario]\nname = 'x'\nduration = 1\n[scenario.driver]\n",
     "expected a throttle table or a speed trace"),
    ("[scenario]\nname = 'x'\nduration = 1\n[scenario.driver]\nthrottle = [[1, 0], [0, 1]]\n",
     "strictly increasing"),
    ("[scenario]\nname = 'x'\n[scenario.driver]\nthrottle = [[0, 1]]\n", "scenario.duration"),
    ("[scenario]\nname = 'x'\nduration = 1\n[scenario.driver]\nthrottle = [[0, 1]]\n"
     "[scenario.road]\nmuu = 1\n", "scenario.road.muu: unknown key"),
    ("[senario]\nname = 'x'\n", "expected one [scenario] table"),
    ("[scenario]\nname = 'launch'\nduration = 1\n[scenario.driver]\nthrottle = [[0, 1]]\n",
     "is a built-in manoeuvre"),
]


@pytest.mark.parametrize(("text", "needle"), BAD, ids=range(len(BAD)))
def test_a_malformed_manoeuvre_is_one_line_naming_the_file(tmp_path, monkeypatch, text, needle):
    f = tmp_path / "m.toml"
    f.write_text(text)
    monkeypatch.setenv(ENV, str(f))
    res = runner.invoke(app, ["scenarios"])
    err = res.output.strip()
    assert res.exit_code == 2 and err.startswith("error: ") and "\n" not in err, err
    assert "m.toml" in err and needle in err, err
    if "built-in" not in needle:
        with pytest.raises(ScenarioError, match="m.toml"):
            load_scenario_file(f)
