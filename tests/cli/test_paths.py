"""The rule for paths: every path argument of every command refuses each kind of bad path with
one line naming the argument and what was expected (exit 2), before any work is done."""

from __future__ import annotations

import inspect
import os
from pathlib import Path

import pytest
import typer.main
from typer.core import TyperArgument
from typer.testing import CliRunner

from wheelslip.cli import app

ROOT = Path(__file__).resolve().parents[2]
TIR = ROOT / "src/wheelslip/data/default_tire.tir"
SWEEP = ROOT / "examples/sweep_friction.toml"

# command -> (arguments that make it run, {path argument: role}); role "dir" is an output
# directory, "file" an output file, "in" an input file. The sentinel {} is where the path goes.
COMMANDS = {
    "simulate": (["simulate", "launch", "--duration", "0.05", "--no-plots"],
                 {"--out": "dir", "--config": "in", "--map": "in"}),
    "reproduce": (["reproduce", "--no-tuning"], {"--out": "dir", "--config": "in"}),
    "sweep": (["sweep", "SWEEP_FILE"], {"SWEEP_FILE": "in", "--out": "dir"}),
    "export-c": (["export-c"], {"--out": "dir", "--config": "in", "--session": "in",
                                "--gain-set": "in"}),
    "export-fmu": (["export-fmu"], {"--out": "file", "--config": "in", "--session": "in"}),
    "tune": (["tune", "--oracle", "engineer", "--iterations", "1"],
             {"--session": "file", "--config": "in"}),
    "tune-export": (["tune-export", "SESSION"], {"SESSION": "in", "--out": "dir",
                                                    "--verify-sweep": "in"}),
    "tire report": (["tire", "report", "FILE"], {"FILE": "in", "--out": "dir"}),
    "tire fit": (["tire", "fit", "DATA"], {"DATA": "in", "--start": "in", "--out": "file",
                                           "--report": "dir"}),
    "replay": (["replay", "LOG", "--controller", "mpc"],
               {"LOG": "in", "--out": "dir", "--config": "in", "--map": "in", "--dbc": "in",
                "--fmu-map": "in"}),
    "sil": (["sil", "launch", "--duration", "0.05"], {"--out": "dir", "--config": "in",
                                                       "--map": "in"}),
    "check-config": (["check-config", "CONFIG"], {"CONFIG": "in"}),
}

GOOD = {"LOG": TIR, "SWEEP_FILE": SWEEP, "SESSION": TIR, "FILE": TIR, "DATA": TIR, "--start": TIR}


def _path_params(cmd, prefix=""):
    """``{"command": {label, ...}}`` of every parameter annotated as a Path."""
    found = {}
    for name, sub in getattr(cmd, "commands", {}).items():
        if hasattr(sub, "commands"):
            found.update(_path_params(sub, f"{prefix}{name} "))
            continue
        sig = inspect.signature(sub.callback, eval_str=True)
        labels = set()
        for p in sub.params:
            if "Path" in str(sig.parameters[p.name].annotation):
                labels.add(p.name.upper() if isinstance(p, TyperArgument) else p.opts[0])
        if labels:
            found[f"{prefix}{name}"] = labels
    return found


def test_the_table_covers_every_path_argument_of_every_command():
    found = _path_params(typer.main.get_command(app))
    assert {c: set(roles) for c, (_, roles) in COMMANDS.items()} == found


@pytest.fixture
def places(tmp_path):
    """Bad paths by kind: a file, a path under a file, a read-only directory, a missing file."""
    f = tmp_path / "a_file.txt"
    f.write_text("x")
    if os.geteuid() == 0:  # root writes through file modes; /sys refuses even root
        ro = Path("/sys")
    else:
        ro = tmp_path / "read_only"
        ro.mkdir()
        ro.chmod(0o555)
    yield {"file": f, "under_file": f / "sub", "read_only": ro, "in_read_only": ro / "new",
           "dir": tmp_path, "missing": tmp_path / "missing.toml"}
    if ro.is_relative_to(tmp_path):
        ro.chmod(0o755)


BAD = {
    "dir": ("file", "under_file", "read_only", "in_read_only"),
    "file": ("dir", "under_file", "in_read_only"),
    "in": ("dir", "missing", "under_file"),
}
CASES = [(c, label, kind) for c, (_, roles) in COMMANDS.items() for label, role in roles.items()
         for kind in BAD[role]]


@pytest.mark.parametrize(("command", "label", "kind"), CASES,
                         ids=[f"{c}:{a}:{k}" for c, a, k in CASES])
def test_a_bad_path_is_one_line_naming_the_argument(command, label, kind, places, tmp_path,
                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)
    base, roles = COMMANDS[command]
    args = [str(places[kind]) if a == label else str(GOOD.get(a, a)) for a in base]
    for other, role in roles.items():
        if other.startswith("--") and other != label and role != "in":
            args += [other, str(tmp_path / f"good{other}")]
    if label.startswith("--"):
        args += [label, str(places[kind])]
    res = CliRunner().invoke(app, args)
    err = res.output.strip()
    assert res.exit_code == 2, err
    assert err.startswith(f"error: {label}: expected ") and "\n" not in err, err
    assert "Traceback" not in err


def test_a_path_that_fails_late_is_still_one_line(tmp_path, monkeypatch):
    """An OSError after the checks (here: the output directory is removed and replaced by a
    file while the command runs) names the argument."""
    from wheelslip import cli

    out = tmp_path / "out"

    def sabotage(*a, **k):
        out.rmdir()
        out.write_text("x")
        (out / "result.csv").write_text("")

    monkeypatch.setattr("wheelslip.sim.runner.simulate", sabotage)
    res = CliRunner().invoke(cli.app, ["simulate", "launch", "--out", str(out)])
    assert res.exit_code == 2 and res.output.startswith("error: --out: "), res.output
    assert res.output.count("\n") == 1
