"""The robustness set: perturbed runs of every candidate, stored with the session; a candidate that
loses the car in any of them is infeasible."""

from __future__ import annotations

import json
import sqlite3

import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import SessionError, TunerError
from wheelslip.tune.evaluate import EvalSpec, Evaluation, evaluate
from wheelslip.tune.loop import default_labels
from wheelslip.tune.oracle import run_oracle
from wheelslip.tune.robustness import (
    STANDARD,
    Perturbation,
    check_runs,
    parse_robustness,
    perturbed_config,
)
from wheelslip.tune.session import TuningSession

runner = CliRunner()
GT = "examples/gt_car.toml"
#: A perturbation that loses every car: the slip controller never activates (below 1 km/s).
NO_CONTROL = Perturbation("no-slip-control", set=(("controller.supervisor.v_min", 1000.0),
                                                  ("controller.stability.enabled", False)))
DEEP = Perturbation("deep", set=(("road.time_steps", [[0.5, 0.15, 0.15]]),))


def _run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_a_perturbed_configuration_sets_scales_and_edits_the_road(request):
    gt = str(request.config.rootpath / GT)
    cand = {"controller": {"mpc": {"Q": 300.0}}}
    stiff = Perturbation("stiff", scale=(("tire.LKX", 1.5), ("vehicle.body.mass", 1.1)),
                         set=(("vehicle.sensors.wheel_speed_delay", 0.01),))
    cfg = perturbed_config(stiff, gt, "paper-tuning-manoeuvre", cand)
    assert cfg.tire.scaling["LKX"] == pytest.approx(0.8 * 1.5)  # the GT car's 0.8, scaled
    assert cfg.vehicle.body.mass == pytest.approx(1650.0 * 1.1)
    assert cfg.vehicle.sensors.wheel_speed_delay == 0.01
    assert cfg.controller.mpc.Q == 300.0  # the candidate's value stays
    assert cfg.road is None  # no road field: the manoeuvre's own road
    # the default tire leaves LKX to its coefficients (1.0)
    assert perturbed_config(stiff, None, "launch", {}).tire.scaling["LKX"] == pytest.approx(1.5)
    # road.* edits the manoeuvre's road: its friction kept, its steps replaced
    lost = STANDARD[1]
    road = perturbed_config(lost, None, "paper-tuning-manoeuvre", {}).road
    assert road.mu == 0.6 and [list(s) for s in road.time_steps] == [[8.5, 0.3, 0.3],
                                                                     [10.5, 0.6, 0.6]]
    high = Perturbation("high", scale=(("road.mu", 1.5),))
    road = perturbed_config(high, None, "paper-tuning-manoeuvre", {}).road
    assert road.mu == pytest.approx(0.9) and len(road.time_steps) == 2


def test_every_candidate_runs_the_set_and_one_that_loses_the_car_is_unsafe():
    spec = EvalSpec(duration=1.0, extra_scenarios=("launch",),
                    robustness=(DEEP, Perturbation("launch-only", scale=(("tire.LKX", 1.2),),
                                                   scenarios=("launch",))))
    ev = evaluate((250.0, 250.0, 1450.0), spec)
    assert [(r.perturbation, r.scenario) for r in ev.robust] == [
        ("deep", "paper-tuning-manoeuvre"), ("deep", "launch"), ("launch-only", "launch")]
    assert all(r.traces == {} and "slip_rms_error" in r.metrics for r in ev.robust)
    # the deep drop changes the run (a perturbed run is not the nominal one)
    assert ev.robust[0].metrics["slip_rms_error"] != ev.metrics["slip_rms_error"]
    assert ev.safe and default_labels(ev) == (True, True)
    stored = ev.stored_metrics()["robustness"]
    assert [r["run"] for r in stored] == ["deep", "deep", "launch-only"]
    json.dumps(stored)  # plain JSON
    bad = evaluate((250.0, 250.0, 1450.0), EvalSpec(duration=1.5, robustness=(NO_CONTROL,)))
    assert bad.finished and not bad.safe
    assert bad.lost_runs == ["no-slip-control on paper-tuning-manoeuvre"]
    assert default_labels(bad) == (False, False)


def test_an_oracle_session_stores_the_set_and_labels_lost_cars_infeasible(tmp_path):
    f = tmp_path / "r.sqlite"
    runs = (DEEP, NO_CONTROL)
    with TuningSession.open(f, iterations=2, n_initial=2, duration=1.5, robustness=runs) as s:
        run_oracle(s, "engineer")
        rows = s.rows
    assert [r["feasible"] for r in rows] == [False, False, False]
    for r in rows:
        lost = {(x["run"], bool(x["lost_control"])) for x in r["metrics"]["robustness"]}
        assert lost == {("deep", False), ("no-slip-control", True)}
    meta = dict(sqlite3.connect(f).execute("SELECT key, value FROM meta").fetchall())
    assert [p["name"] for p in json.loads(meta["robustness"])] == ["deep", "no-slip-control"]
    # resume: the stored set comes back, another set is refused in one line, file untouched
    with TuningSession.open(f) as s:
        assert s.spec.robustness == runs and s.spec.eval_spec.robustness == runs
    before = f.read_bytes()
    with pytest.raises(SessionError, match=r"created with robustness=\[deep, no-slip-control\], "
                                           r"requested robustness=\[grip-deep-drop"):
        TuningSession.open(f, robustness=STANDARD)
    assert f.read_bytes() == before


def test_a_file_of_an_earlier_version_has_no_robustness_set(tmp_path):
    f = tmp_path / "old.sqlite"
    with TuningSession.open(f, iterations=2, n_initial=2, duration=0.5, robustness=(DEEP,)):
        pass
    con = sqlite3.connect(f)
    con.execute("DELETE FROM meta WHERE key = 'robustness'")
    con.commit()
    con.close()
    with TuningSession.open(f) as s:
        assert s.spec.robustness == ()


def test_the_command_line_defaults_to_the_standard_set_and_reads_a_file(tmp_path):
    f = tmp_path / "d.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--iterations", 1, "--n-initial", 2,
             "--duration", 0.5)
    assert r.exit_code == 0, r.output
    with TuningSession.open(f) as s:
        assert s.spec.robustness == STANDARD
        assert len(s.rows[1]["metrics"]["robustness"]) == len(STANDARD)
    toml = tmp_path / "set.toml"
    toml.write_text('[run.slow-inverter]\nset = { "vehicle.motor.time_constant" = 0.03 }\n'
                    '[run.soft]\nscale = { "tire.LKX" = 0.7 }\nscenarios = ["launch"]\n')
    runs = parse_robustness(toml)
    assert runs == (Perturbation("slow-inverter", set=(("vehicle.motor.time_constant", 0.03),)),
                    Perturbation("soft", scale=(("tire.LKX", 0.7),), scenarios=("launch",)))
    assert parse_robustness("none") == () and parse_robustness(None) is None


@pytest.mark.parametrize(("text", "message"), [
    ('[run.a]\nset = { "tire.LKY2" = 1.0 }\n', "run.a.set.tire.LKY2: tire has no field"),
    ('[run.a]\nset = { "vehicle.body.mas" = 1.0 }\n', "run.a.set.vehicle.body.mas: "),
    ('[run.a]\nscale = { "tire.LKX" = -1 }\n', "run.a.scale.tire.LKX: expected a factor > 0"),
    ('[run.a]\nscale = { "tire.LKX" = 1.2 }\nrepeat = 2\n', "run.a: unknown key 'repeat'"),
    ('[run.a]\nscenarios = []\n', "run.a: expected set, scale or scenarios"),
    ('[run.a]\nset = { "faults.wheel_dropout_prob" = 0.1 }\n', "faults are sweep-only"),
    ('[run.a]\nscale = { "tire.LKX" = 1.2 }\nscenarios = ["nowhere"]\n', "run.a.scenarios: "),
    ('run = 3\n', "expected only [run.NAME] tables"),
    ('[runs.a]\nset = {}\n', "expected only [run.NAME] tables, received runs"),
    ('[run]\na = 1\n', "run.a: expected a table"),
])
def test_a_bad_robustness_file_is_one_line_naming_the_field(tmp_path, text, message):
    toml = tmp_path / "bad.toml"
    toml.write_text(text)
    with pytest.raises(TunerError, match=None) as err:
        parse_robustness(toml)
    assert message in str(err.value) and "\n" not in str(err.value)
    f = tmp_path / "s.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--robustness", toml)
    assert r.exit_code == 2 and r.output.startswith("error: ") and r.output.count("\n") == 1
    assert message in r.output and not f.exists()


@pytest.mark.parametrize(("value", "message"), [
    ("sturdy", "--robustness: expected standard or none or a TOML file"),
    ('[run.a]\nset = { "vehicle.body.mass" = -5.0 }\n', "robustness run 'a': the configuration "
                                                         "refuses it"),
    ('[run.a]\nset = { "vehicle.sensors.wheel_speed_delay" = 0.2 }\n',
     "robustness run 'a': the controller refuses it"),
])
def test_a_set_the_session_cannot_run_is_refused_before_a_file_exists(tmp_path, value, message):
    if value.startswith("[run"):
        toml = tmp_path / "set.toml"
        toml.write_text(value)
        value = str(toml)
    f = tmp_path / "s.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--robustness", value,
             "--duration", 0.5)
    assert r.exit_code == 2 and r.output.count("\n") == 1 and message in r.output, r.output
    assert not f.exists()


def test_a_person_is_shown_which_runs_lost_the_car():
    from wheelslip.tune.terminal import _flags

    lost = Evaluation((1.0,), {"lost_control": False}, None, scenario="s")
    lost.robust = [Evaluation((1.0,), {"lost_control": True}, None, scenario="s",
                              perturbation="grip")]
    assert _flags(lost) == "  [loses the car: grip on s]"
    gone = Evaluation((1.0,), {}, "vx became nan", scenario="s")
    assert _flags(gone) == "  [diverged]"


def test_a_run_on_another_manoeuvre_adds_it_and_skips_the_sessions_own():
    """A run with only ``scenarios`` is the nominal car on those manoeuvres: the standard set's
    ESC cycles run beside a session of the tuning and braking manoeuvres, not again when the
    session has the cycles; a perturbed run names any manoeuvre."""
    cycles = next(p for p in STANDARD if p.name == "esc-cycles")
    assert not cycles.set and not cycles.scale
    two = ("paper-tuning-manoeuvre", "paper-braking-mu-drop")
    assert cycles.runs_on(two) == ("paper-esc-cycles",)
    assert cycles.runs_on((*two, "paper-esc-cycles")) == ()
    soft = Perturbation("soft", scale=(("tire.LKX", 0.7),), scenarios=("launch",))
    assert soft.runs_on(two) == ("launch",)
    assert Perturbation("all", scale=(("tire.LKX", 0.7),)).runs_on(two) == two


def test_the_set_s_controllers_build_on_a_car_with_a_motor_per_wheel(request):
    """Before a session file exists every run's controller is built: on a multi-motor car
    that is simulate's stack per motor (it was refused as a one-motor controller)."""
    car = str(request.config.rootpath / "examples" / "fs_4wd_car.toml")
    check_runs(STANDARD, car, ["paper-tuning-manoeuvre"], ["controller.mpc.Q"], [1.0], [1000.0])
