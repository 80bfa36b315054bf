"""``wheelslip tune`` / ``tune-export``: oracle run, resume, refusals as one line, export."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest
from typer.testing import CliRunner

from wheelslip.cli import app
from wheelslip.errors import TunerError
from wheelslip.tune.app import parse_bounds

runner = CliRunner()
FAST = ["--duration", "1", "--n-initial", "2", "--robustness", "none"]


def _run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_oracle_tuning_then_resume_and_export(tmp_path):
    import signal

    f = tmp_path / "o.sqlite"
    before = signal.getsignal(signal.SIGTERM)
    r = _run("tune", "--oracle", "engineer", "--session", f, "--iterations", 3, "--seed", 0, *FAST)
    assert r.exit_code == 0, r.output
    assert signal.getsignal(signal.SIGTERM) is before  # tune's SIGTERM-as-Ctrl-C is undone
    assert "P, Q, N" in r.output and "250, 250, 1450" in r.output and "oracle prefers" in r.output
    rows = sqlite3.connect(f).execute("SELECT source FROM answers").fetchall()
    assert rows == [("oracle:engineer",)] * 4
    # resuming the finished session with only --session: the stored interface (oracle) again
    r2 = _run("tune", "--session", f)
    assert r2.exit_code == 0 and "P, Q, N" in r2.output
    assert sqlite3.connect(f).execute("SELECT count(*) FROM answers").fetchone()[0] == 4
    out = tmp_path / "export"
    r3 = _run("tune-export", f, "--out", out, "--no-verify")
    assert r3.exit_code == 0, r3.output
    assert json.loads((out / "session.json").read_text())["comparisons_answered"] == 3
    assert (out / "answers.csv").exists() and (out / "convergence.png").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seed", "5"], "created with seed=0, requested seed=5"),
        (["--bounds", "P=1:500"], "created with upper=(1000, 1000, 2000), requested upper="),
        (["--iterations", "9"], "created with iterations=3"),
        (["--scenario", "paper-braking-mu-drop"], "created with scenario="),
        (["--scenario", "paper-tuning-manoeuvre", "--scenario", "paper-braking-mu-drop"],
         "created with extra_scenarios=(), requested extra_scenarios=(paper-braking-mu-drop)"),
        (["--param", "controller.esc.normalised_gain=0.1:3"], "created with parameters P, Q, N"),
        (["--candidates", "3"], "created with candidates=2, requested candidates=3"),
    ],
)
def test_mismatched_resume_is_one_line_and_exit_2(tmp_path, extra, message):
    f = tmp_path / "m.sqlite"
    assert _run("tune", "--oracle", "engineer", "--session", f, "--iterations", 3, *FAST
                ).exit_code == 0
    before = f.read_bytes()
    r = _run("tune", "--oracle", "engineer", "--session", f, *extra)
    assert r.exit_code == 2
    assert r.output.count("\n") == 1 and r.output.startswith("error: ") and message in r.output
    assert f.read_bytes() == before


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--bounds", "P=5:1"], "--bounds P: expected lower < upper, received 5 >= 1"),
        (["--bounds", "R=1:2"], "expected NAME=LOWER:UPPER with NAME one of P, Q, N"),
        (["--bounds", "P=a:b"], "expected two numbers"),
        (["--oracle", "intern"], "oracle: expected one of engineer, tracker"),
        (["--web", "--terminal"], "expected one of --web, --terminal, --oracle NAME"),
        (["--oracle", "engineer", "--scenario", "nope"], "nope"),
        (["--oracle", "engineer", "--iterations", "0"], "iterations: expected an integer >= 1"),
    ],
)
def test_bad_input_is_refused_before_a_file_exists(tmp_path, args, message):
    f = tmp_path / "new.sqlite"
    r = _run("tune", "--session", f, *args)
    assert r.exit_code == 2 and message in r.output, r.output
    assert not f.exists()


def test_foreign_file_is_refused(tmp_path):
    f = tmp_path / "notes.sqlite"
    con = sqlite3.connect(f)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    r = _run("tune", "--oracle", "engineer", "--session", f)
    assert r.exit_code == 2 and "not a wheelslip tuning session" in r.output
    r = _run("tune-export", f, "--out", tmp_path / "o")
    assert r.exit_code == 2 and "not a wheelslip tuning session" in r.output


def test_parse_bounds():
    assert parse_bounds(None) is None
    assert parse_bounds(["N=20:100", "P=2:3"]) == ((2.0, 1.0, 20.0), (3.0, 1000.0, 100.0))
    with pytest.raises(TunerError):
        parse_bounds(["N=20"])


def test_convergence_figure_has_one_axis_per_quantity_each_with_a_legend(tmp_path):
    from wheelslip.tune.session import open_session
    from wheelslip.tune.session_plots import plot_convergence

    f = tmp_path / "c.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--iterations", 2, *FAST)
    assert r.exit_code == 0, r.output
    with open_session(f) as s:
        fig = plot_convergence(s)
    assert len(fig.axes) == 3  # parameters, slip RMS error, score: no twin y axes
    for ax in fig.axes:
        assert ax.get_legend() is not None and ax.get_ylabel()
    assert "(pp)" in fig.axes[1].get_ylabel()


def test_three_runs_per_question_from_the_command_line(tmp_path):
    f = tmp_path / "three.sqlite"
    r = _run("tune", "--oracle", "engineer", "--session", f, "--iterations", 2, "--candidates",
             3, "--duration", 1, "--n-initial", 3, "--robustness", "none")
    assert r.exit_code == 0, r.output
    assert sqlite3.connect(f).execute("SELECT count(*) FROM answers").fetchone()[0] == 5
    r2 = _run("tune", "--session", f, "--candidates", 3)  # matching value: resumes (complete)
    assert r2.exit_code == 0, r2.output
    out = tmp_path / "export"
    assert _run("tune-export", f, "--out", out, "--no-verify").exit_code == 0
    data = json.loads((out / "session.json").read_text())
    assert data["comparisons_answered"] == 2
    for bad, message in ((["--candidates", 4], "candidates: expected 2 or 3 runs per question"),
                         (["--candidates", 3, "--n-initial", 2],
                          "n_initial: expected at least candidates=3")):
        g = tmp_path / "bad.sqlite"
        r = _run("tune", "--oracle", "engineer", "--session", g, *bad)
        assert r.exit_code == 2 and r.output.startswith("error: ") and message in r.output
        assert not g.exists()


def test_tune_export_refuses_contradictory_options_in_one_line(tmp_path):
    f = tmp_path / "s.sqlite"
    f.write_bytes(b"")  # refused before the session is read
    sweep = Path(__file__).resolve().parents[2] / "examples" / "sweep_gt.toml"
    for args, needle in ((["--verify-sweep", sweep, "--no-verify"], "--verify-sweep: expected"),
                         (["--workers", 0], "--workers: expected a positive number")):
        r = _run("tune-export", f, "--out", tmp_path / "out", *args)
        assert r.exit_code == 2 and needle in r.output, r.output
        assert len(r.output.strip().splitlines()) == 1
        assert not (tmp_path / "out" / "best.toml").exists()
