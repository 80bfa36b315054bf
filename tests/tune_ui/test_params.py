"""Any configuration field tunable: ``--param PATH=LO:HI[:int][:log]``, stored, refused on a
resume with another set, exported as a configuration the other commands take."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.config import read_toml
from wheelslip.errors import TunerError
from wheelslip.setup.config import load_config
from wheelslip.tune.cglisp import CGLISp
from wheelslip.tune.design import Box
from wheelslip.tune.params import overrides, parse_params

runner = CliRunner()
FAST = ["--duration", "1", "--n-initial", "2", "--iterations", "3", "--robustness", "none"]
PARAMS = ["--param", "controller.esc.normalised_gain=0.1:3:log",
          "--param", "controller.mpc.Q=1:1000", "--param", "controller.mpc.N=10:200:int"]


def _run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_parse_params_scales_and_aliases():
    ps = parse_params(["controller.esc.normalised_gain=0.1:3:log", "controller.mpc.N=10:2000:int",
                       "P=1:5"])
    assert ps.names == ("controller.esc.normalised_gain", "N", "P")  # MPC's: short names
    assert ps.integer == (1,) and ps.log == (0,)
    assert overrides(ps.names, (0.5, 30.0, 2.5), ps.integer) == {
        "controller": {"esc": {"normalised_gain": 0.5}, "mpc": {"N": 30, "P": 2.5}}}


@pytest.mark.parametrize(("item", "message"), [
    ("controller.esc.bogus=1:2", "controller.esc has no field 'bogus'"),
    ("controller.esc=1:2", "is a whole section"),
    ("faults.wheel_dropout_prob=0:1", "faults are sweep-only"),
    ("controller.esc.gain=5:1", "expected finite LOWER < UPPER"),
    ("controller.esc.gain=1:5:lin", "expected scales from int, log"),
    ("controller.esc.gain=0:5:log", "needs LOWER > 0"),
    ("controller.mpc.N=1.5:20:int", "needs integral bounds"),
    ("controller.esc.gain", "expected PATH=LOWER:UPPER"),
])
def test_bad_param_is_one_line_exit_2(tmp_path, item, message):
    f = tmp_path / "p.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--param", item, *FAST)
    assert r.exit_code == 2 and r.output.startswith("error: --param"), r.output
    assert r.output.count("\n") == 1 and message in r.output
    assert not f.exists()


def test_config_refusing_the_range_is_caught_before_a_session(tmp_path):
    f = tmp_path / "p.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--param", "controller.mpc.N=10:99",
             *FAST)
    assert r.exit_code == 2 and "needs :int" in r.output and r.output.count("\n") == 1
    r = _run("tune", "--oracle", "engineer", "--session", f, "--param",
             "controller.esc.gain=-10:20", *FAST)
    assert r.exit_code == 2 and "controller.esc.gain" in r.output and not f.exists()
    # a field the configuration switches off (the normalised gain replaces the plain one)
    r = _run("tune", "--oracle", "engineer", "--session", f, "--param",
             "controller.esc.gain=10:300", *FAST)
    assert r.exit_code == 2 and r.output.count("\n") == 1 and not f.exists()
    assert "controller.esc.gain: has no effect on mpc-esc" in r.output
    with pytest.raises(TunerError, match="either --param or --bounds"):
        from wheelslip.tune.app import tune
        tune(f, oracle="engineer", bounds=["P=1:2"], params=["controller.mpc.Q=1:2"])


def test_log_box_round_trip_is_exact_and_inside():
    box = Box([1e-3, 10.0], [1e-1, 300.0], integer=[], log=[0])
    rng = np.random.default_rng(0)
    s = box.project(2 * rng.random((200, 2)) - 1)
    assert np.all(np.abs(s) <= 1.0)
    x = box.from_unit(s)
    assert np.array_equal(box.from_unit(box.to_unit(x)), x)
    # log scaling: the middle of the scaled box is the geometric mean
    assert box.from_unit(np.zeros(2))[0] == pytest.approx(1e-2)
    opt = CGLISp([1e-3, 10.0], [1e-1, 300.0], log=[0], n_initial=3, max_evals=6, seed=1)
    for _ in range(6):
        x, best = opt.ask()
        opt.tell(None if best is None else (-1 if x[0] < best[0] else 1))
    again = CGLISp([1e-3, 10.0], [1e-1, 300.0], log=[0], n_initial=3, max_evals=6, seed=1)
    again.replay(opt.history, verify=True)
    assert np.array_equal(again.best, opt.best)


def test_tune_any_fields_resume_refusal_and_best_toml_for_other_commands(tmp_path):
    f = tmp_path / "g.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, *PARAMS, *FAST)
    assert r.exit_code == 0, r.output
    assert "normalised_gain, Q, N" in r.output and "0.6, 250, 1450" in r.output  # hand-set 0.6
    before = f.read_bytes()
    for other in (PARAMS[:2], PARAMS[:2] + ["--param", "controller.mpc.Q=1:500"]
                  + PARAMS[4:6], [p.replace(":log", "") for p in PARAMS]):
        r = _run("tune", "--oracle", "engineer", "--session", f, *other)
        assert r.exit_code == 2 and r.output.count("\n") == 1, r.output
        assert "--param" in r.output and "start a new session file" in r.output, r.output
    assert f.read_bytes() == before
    assert _run("tune", "--session", f, *PARAMS).exit_code == 0  # the same set resumes
    out = tmp_path / "ex"
    assert _run("tune-export", f, "--out", out, "--no-verify").exit_code == 0
    assert (out / "landscape.png").stat().st_size > 10_000
    from wheelslip.tune.session import TuningSession
    from wheelslip.tune.session_plots import plot_landscape

    with TuningSession.open(f) as s:
        fig = plot_landscape(s)
        axes = fig.axes[:3]
        assert [ax.get_xlabel() for ax in axes] == ["controller.esc.normalised_gain", "Q", "N"]
        assert [ax.get_xscale() for ax in axes] == ["log", "linear", "linear"]
        # every sample is a point in each panel, at its parameter value and its stored score
        pts = axes[1].collections[0].get_offsets()
        scores = [r["metrics"]["score"] for r in s.rows if r["feasible"]]
        assert len(pts) == len(scores) and np.allclose(sorted(pts[:, 1]), sorted(scores))
    data = read_toml(out / "best.toml")
    gain, q, n = data["controller"]["esc"]["normalised_gain"], data["controller"]["mpc"]["Q"], \
        data["controller"]["mpc"]["N"]
    assert 0.1 <= gain <= 3 and 1 <= q <= 1000 and isinstance(n, int) and 10 <= n <= 200
    cfg = load_config(out / "best.toml")
    assert (cfg.controller.esc.normalised_gain, cfg.controller.mpc.N) == (gain, n)
    r = _run("simulate", "paper-tuning-manoeuvre", "--config", out / "best.toml", "--controller",
             "mpc-esc", "--duration", "0.3", "--no-plots", "--out", tmp_path / "sim")
    assert r.exit_code == 0, r.output
    r = _run("export-c", "--config", out / "best.toml", "--out", tmp_path / "ecu")
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("config", [None, "examples/gt_car.toml", "examples/fs_car.toml"])
def test_sample_zero_runs_exactly_as_the_configuration_does(config):
    """The start of a new session is the configuration's own controller (derived values as
    the car derives them): its runs equal the configuration's, sample for sample."""
    from pathlib import Path

    from wheelslip.tune.evaluate import EvalSpec, evaluate
    from wheelslip.tune.params import start_point

    path = None if config is None else str(Path(config).resolve())
    ps = parse_params(["P=1:1000:log", "Q=1:1000:log", "N=10:2000:int",
                       "controller.esc.normalised_gain=0.05:3:log",
                       "controller.esc.kappa_init=0.005:0.2"])
    x, why = start_point(path, ps.names, ps.lower, ps.upper, ps.integer)
    assert x is not None, why
    assert why.startswith("the configuration's values: P ")
    spec = EvalSpec("paper-tuning-manoeuvre", 0, 3.0, "mpc-esc", path, ps.names, ps.integer)
    plain = EvalSpec("paper-tuning-manoeuvre", 0, 3.0, "mpc-esc", path, (), ())
    a, b = evaluate(x, spec), evaluate((), plain)
    np.testing.assert_array_equal(a.traces["motor_torque_cmd"], b.traces["motor_torque_cmd"])
    assert a.metrics == b.metrics


def test_a_multi_motor_car_starts_from_its_motors_values_where_they_agree():
    """A field every motor's stack takes the same: sample 0 is it, and its runs equal the
    configuration's; a field derived per motor (the ESC's start at each axle's load) differs,
    so no one value starts from them all and the design stays."""
    from pathlib import Path

    from wheelslip.tune.evaluate import EvalSpec, evaluate
    from wheelslip.tune.params import start_point

    path = str(Path("examples/fs_4wd_car.toml").resolve())
    ps = parse_params(["P=1:1000:log", "Q=1:1000:log", "controller.esc.normalised_gain=0.05:3"])
    x, why = start_point(path, ps.names, ps.lower, ps.upper, ps.integer)
    assert x is not None, why
    spec = EvalSpec("paper-tuning-manoeuvre", 0, 2.0, "mpc-esc", path, ps.names, ps.integer)
    plain = EvalSpec("paper-tuning-manoeuvre", 0, 2.0, "mpc-esc", path, (), ())
    a, b = evaluate(x, spec), evaluate((), plain)
    np.testing.assert_array_equal(a.traces["motor_torque_cmd"], b.traces["motor_torque_cmd"])
    assert a.metrics == b.metrics
    per = parse_params(["controller.esc.kappa_init=0.005:0.2"])
    x, why = start_point(path, per.names, per.lower, per.upper, per.integer)
    assert x is None and why.startswith("controller.esc.kappa_init differs per motor (RL 0.046")


def test_a_start_off_the_ranges_leaves_the_design_alone(tmp_path):
    from wheelslip.tune.params import start_point

    ps = parse_params(["N=10:200:int"])
    assert start_point(None, ps.names, ps.lower, ps.upper, ps.integer) == (
        None, "controller.mpc.N = 1450 is off its range 10..200")
    f = tmp_path / "s.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--param", "P=1:1000:log",
             "--param", "Q=1:1000:log", *FAST)
    assert r.exit_code == 0, r.output
    assert "sample 0: the configuration's values: P 250, Q 250" in r.output
    from wheelslip.tune.session import TuningSession

    with TuningSession.open(f) as s:
        assert s.spec.start == (250.0, 250.0) and tuple(s.rows[0]["x"]) == (250.0, 250.0)
