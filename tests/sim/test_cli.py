"""The command line: outputs written, bad input refused in one line with a non-zero exit."""

import json

import pytest
from typer.testing import CliRunner

from wheelslip.cli import app

runner = CliRunner()


def _run(*args):
    return runner.invoke(app, list(args))


def test_scenarios_lists_the_paper_manoeuvres():
    res = _run("scenarios")
    assert res.exit_code == 0
    for name in (
        "launch",
        "coast-down",
        "step-steer",
        "paper-braking-mu-drop",
        "paper-esc-cycles",
        "paper-tuning-manoeuvre",
    ):
        assert name in res.output


def test_simulate_writes_csv_metrics_and_plots(tmp_path):
    out = tmp_path / "run"
    res = _run("simulate", "paper-braking-mu-drop", "--duration", "1.0", "--out", str(out))
    assert res.exit_code == 0, res.output
    assert "paper-braking-mu-drop" in res.output and res.output.count("\n") == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["duration_s"] == pytest.approx(1.0)
    header = (out / "result.csv").read_text().splitlines()[0].split(",")
    assert {"t", "vx", "kappa_RL", "fz_RR", "motor_torque", "mu_FL"} <= set(header)
    for name in ("speeds", "slips", "forces", "loads", "torques", "friction"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def _simulate_with_config(tmp_path, toml):
    """Run a short simulation with the configuration text ``toml``."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    return _run("simulate", "launch", "--duration", "0.1", "--config", str(cfg), "--out",
                str(tmp_path / "o"))


def _one_line_error(res, *needles):
    assert res.exit_code == 2, res.output
    err = res.output.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    for n in needles:
        assert n in err, err


def test_unknown_scenario_is_one_line_with_suggestion(tmp_path):
    res = _run("simulate", "paper-braking", "--out", str(tmp_path))
    _one_line_error(res, "unknown scenario 'paper-braking'", "paper-braking-mu-drop")


def test_unknown_controller_is_refused(tmp_path):
    res = _run("simulate", "launch", "--controller", "lqr", "--out", str(tmp_path))
    _one_line_error(res, "--controller", "mpc-esc")


@pytest.mark.parametrize(
    "toml, needles",
    [
        ("[vehicle.body]\nmass = -5.0\n",
         ("c.toml: vehicle.body.mass", "expected a number > 0", "got -5.0")),
        ("[vehicle.body]\nmas = 1000.0\n",
         ("vehicle.body.mas", "unknown key 'mas' (valid keys: mass, ")),
        ("[controller.mpc]\nN = 0\n", ("mpc.N",)),
        ("[tire]\nLMUZ = 1.0\n", ("LMUZ",)),
        ("[wheels]\nfoo = 1\n", ("unknown section 'wheels'",)),
        ("[simulation]\ndt = 0.003\n", ("dt",)),
        ("[vehicle.body\nmass = 1\n", ("invalid TOML",)),
    ],
)
def test_bad_config_is_one_line_naming_the_field(tmp_path, toml, needles):
    _one_line_error(_simulate_with_config(tmp_path, toml), *needles)


def test_malformed_tire_file_is_one_line(tmp_path):
    tir = tmp_path / "bad.tir"
    tir.write_text("[MODEL]\nFITTYP = 6\n[VERTICAL]\nFNOMIN = abc\n")
    _one_line_error(_simulate_with_config(tmp_path, '[tire]\nfile = "bad.tir"\n'), "FNOMIN")


def test_tune_benchmark_command_runs_a_short_benchmark():
    res = _run("tune-benchmark", "--problem", "camel_six_humps", "--seeds", "1", "--evals", "14",
               "--initial", "6", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)["camel_six_humps"]
    assert out["n_runs"] == 1 and out["max_evals"] == 14
    run = out["runs"][0]
    assert run["seed"] == 0 and run["f_best"] == pytest.approx(run["f_best"])  # finite, not NaN
    assert out["successes"] == int(run["success"])
    _one_line_error(_run("tune-benchmark", "--problem", "rosenbrock"), "camel_six_humps")


def test_the_papers_scheme_runs_from_the_cli_as_reproduce_runs_it(tmp_path):
    """Every stack in a figure runs from the CLI: ``mpc-esc-paper`` is reproduce's run."""
    import wheelslip as ws
    from wheelslip.setup.stacks import paper_scheme

    out = runner.invoke(app, ["simulate", "paper-braking-mu-drop", "--controller", "mpc-paper",
                              "--duration", "1", "--no-plots", "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    assert "[mpc-paper]" in out.output
    m = json.loads((tmp_path / "metrics.json").read_text())
    res = ws.simulate("paper-braking-mu-drop", controller="mpc", duration=1.0,
                      config=paper_scheme(ws.load_config()))
    assert m == ws.compute_metrics(res, ws.load_config())


def test_simulate_backend_option(tmp_path):
    """``--backend python`` and the default (the compiled loop) write the same result.csv; a
    name that is no backend is refused in one line."""
    csv = []
    for extra in ((), ("--backend", "python")):
        out = tmp_path / ("run" + "".join(extra))
        res = _run("simulate", "launch", "--controller", "pid", "--duration", "0.5", "--no-plots",
                   "--out", str(out), *extra)
        assert res.exit_code == 0, res.output
        csv.append((out / "result.csv").read_bytes())
    assert csv[0] == csv[1]
    res = _run("simulate", "launch", "--backend", "fast", "--out", str(tmp_path / "x"))
    assert res.exit_code != 0 and "--backend: expected one of compiled, python" in res.output
