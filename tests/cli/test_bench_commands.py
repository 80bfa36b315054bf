"""``wheelslip bench --commands``: whole-process wall times of the commands a person waits for,
medians over runs after a warm-up, measured from outside the process."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from wheelslip.bench import COMMANDS, command_wall_s
from wheelslip.cli import app
from wheelslip.errors import BenchError


def test_each_command_is_timed_from_outside_after_a_warm_up(tmp_path):
    marks = tmp_path / "runs.txt"
    script = f"open({str(marks)!r}, 'a').write('x')"
    out = command_wall_s(runs=3, commands={"a_s": ("-c", script), "b_s": ("-c", "pass")})
    assert set(out) == {"a_s", "b_s"} and all(v > 0.0 for v in out.values())
    assert marks.read_text() == "xxxx"  # the warm-up and three timed runs


def test_a_failing_command_is_one_line_naming_it(monkeypatch):
    with pytest.raises(BenchError, match=r"^bench: -c raise SystemExit\(3\) exited with 3"):
        command_wall_s(runs=1, commands={"bad_s": ("-c", "raise SystemExit(3)")})
    import wheelslip.bench as bench  # through the command: one line, exit 2, no traceback

    monkeypatch.setattr(bench, "run_all", dict)
    monkeypatch.setattr(bench, "COMMANDS", {"bad_s": ("-c", "raise SystemExit(3)")})
    r = CliRunner().invoke(app, ["bench", "--commands"])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "exited with 3" in r.output, \
        r.output


def test_the_commands_are_the_ones_the_docs_time():
    assert set(COMMANDS) == {"wait_import_s", "wait_simulate_s", "wait_simulate_no_plots_s",
                             "wait_tire_report_s", "wait_reproduce_s"}
    assert all("{out}" in a for k, a in COMMANDS.items() if k != "wait_import_s")
