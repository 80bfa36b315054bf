"""CLI details: --version, placeholders, flags, and one style of error everywhere."""

from __future__ import annotations

import re

import pytest
import typer.main
from typer.testing import CliRunner

from wheelslip import __version__
from wheelslip.cli import app

runner = CliRunner()


def _err(args, *needles):
    res = runner.invoke(app, [str(a) for a in args])
    err = res.output.strip()
    assert res.exit_code == 2, err
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    for n in needles:
        assert n in err, err
    return err


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_version(flag):
    res = runner.invoke(app, [flag])
    assert res.exit_code == 0 and res.output == f"wheelslip {__version__}\n"


def _all_commands(cmd, path=()):
    for name, sub in getattr(cmd, "commands", {}).items():
        yield from _all_commands(sub, (*path, name)) if hasattr(sub, "commands") else [
            (*path, name)]


@pytest.mark.parametrize("path", list(_all_commands(typer.main.get_command(app))),
                         ids=" ".join)
def test_help_has_no_bool_or_brace_placeholders(path):
    res = runner.invoke(app, [*path, "--help"])
    assert res.exit_code == 0, res.output
    assert "<bool>" not in res.output and not re.search(r"\{\w+\}", res.output), res.output


def test_a_flag_given_a_value_says_it_is_a_flag(tmp_path):
    _err(["export-c", "--out", tmp_path, "--check", "true"],
         "--check is a flag without a value: write --check or leave it out")
    _err(["simulate", "launch", "--plots", "false"], "write --plots or --no-plots")


def test_usage_errors_are_one_line():
    _err(["simulate"], "Missing argument 'SCENARIO'")
    _err(["simulate", "launch", "--seed", "abc"], "--seed")
    _err(["simulate", "launch", "--bogus"], "No such option: --bogus")
    _err(["simulate", "launch", "--seed", "-5"], "--seed: expected an integer >= 0, got -5")


@pytest.mark.parametrize(("toml", "needles"), [
    ("[vehicle.body]\nmasss = 3\n",
     ("c.toml: vehicle.body.masss: unknown key 'masss' (valid keys: mass, yaw_inertia",)),
    ("[controller.mpc]\nP = -5\n", ("c.toml: controller.mpc.P: expected a finite weight >= 0, "
                                    "got -5.0",)),
    ("[tire]\nLMUX = -1\n", ("c.toml: tire.LMUX: expected a finite number >= 0, got -1",)),
    ("[road]\nmuu = 1\n", ("c.toml: road.muu: unknown key 'muu' (valid keys: mu, ",)),
])
def test_config_errors_name_the_file_the_field_and_say_got_once(tmp_path, toml, needles):
    (tmp_path / "c.toml").write_text(toml)
    err = _err(["simulate", "launch", "--duration", "0.1", "--no-plots", "--config",
                tmp_path / "c.toml", "--out", tmp_path / "o"], *needles)
    assert err.count("got") <= 1 and "Value error" not in err and "with_scaling" not in err


def test_a_diverging_car_points_at_the_configuration(tmp_path):
    (tmp_path / "c.toml").write_text("[vehicle.body]\nmass = 1e6\n")
    _err(["simulate", "launch", "--duration", "1", "--no-plots", "--config", tmp_path / "c.toml",
          "--out", tmp_path / "o"], "simulation diverged", "check the configuration",
         "c.toml")


@pytest.mark.parametrize("value", ["inf", "1e9", "nan", "-1", "0"])
@pytest.mark.parametrize("command", ["simulate", "sil"])
def test_a_duration_no_run_can_record_is_one_line(command, value, tmp_path):
    _err([command, "launch", "--duration", value, "--out", tmp_path], "--duration", "(0, 3600]")


def test_the_python_front_door_refuses_the_same_durations():
    import wheelslip as ws
    from wheelslip.errors import ConfigError

    for value in (float("inf"), 1e9, 0.0):
        with pytest.raises(ConfigError, match=r"^duration: expected a number of seconds"):
            ws.simulate("launch", controller="none", duration=value)


def test_a_misspelt_manoeuvre_key_is_named_with_its_likely_meaning(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text('[scenario]\nname = "mine"\nduraton = 5.0\n'
                 '[scenario.driver]\nthrottle = [[0.0, 1.0]]\n')
    _err(["simulate", f, "--no-plots", "--out", tmp_path / "o"],
         "scenario.duraton: unknown key 'duraton' (valid keys: ", "did you mean 'duration'?")


def test_python_dash_m_runs_the_command_line():
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "wheelslip", "--version"], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and run.stdout == f"wheelslip {__version__}\n"
