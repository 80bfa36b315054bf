"""Terminal interface: figure, prompts, re-asking, quitting and Ctrl-C keep the session."""

from __future__ import annotations

import sqlite3

import pytest

from wheelslip.tune.loop import TuningLoop
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.session import TuningSession
from wheelslip.tune.terminal import run_terminal

from .conftest import SMALL


def _script(answers):
    it = iter(answers)
    prompts = []

    def ask(prompt):
        prompts.append(prompt)
        v = next(it)
        if isinstance(v, BaseException):
            raise v
        return v

    return ask, prompts


@pytest.fixture
def loop(tmp_path):
    s = TuningSession.open(tmp_path / "t.sqlite", **SMALL)
    e = Evaluator(s.spec.eval_spec)
    lp = TuningLoop(s, e, speculate=False)
    yield lp
    lp.close()
    e.close()
    s.close()


def test_invalid_answers_are_asked_again_then_stored(loop, tmp_path):
    ask, prompts = _script(["maybe", "B", "x", "u", "", "q"])
    said = []
    done = run_terminal(loop, tmp_path / "pair.png", ask=ask, say=said.append, viewer=False)
    assert not done
    assert (tmp_path / "pair.png").read_bytes()[:4] == b"\x89PNG"
    assert any("not an answer: 'maybe'" in m for m in said)
    assert any("not an answer: 'x'" in m for m in said)
    rows = sqlite3.connect(loop.session.path).execute(
        "SELECT sample, pref, feasible, satisfactory FROM answers").fetchall()
    # A labelled unstable; B's empty answer keeps the proposal (the run finished: ok)
    assert rows == [(0, None, 0, 0), (1, -1, 1, 1)]
    assert prompts[-1].startswith("Which is better?")


@pytest.mark.parametrize("stop", [KeyboardInterrupt(), EOFError()])
def test_ctrl_c_and_end_of_input_keep_the_session(loop, tmp_path, stop):
    ask, _ = _script(["a", "o", "o", "s", stop])
    said = []
    assert not run_terminal(loop, tmp_path / "p.png", ask=ask, say=said.append, viewer=False)
    assert "2 answers saved" in said[-1] or "1 answers saved" in said[-1]
    s = TuningSession.open(loop.session.path)
    assert s.n_answered == 1 and s.current().k == 2
    s.close()


def test_complete_session(tmp_path):
    with TuningSession.open(tmp_path / "c.sqlite", **{**SMALL, "iterations": 2, "n_initial": 2}
                            ) as s, Evaluator(s.spec.eval_spec) as e:
        lp = TuningLoop(s, e, speculate=False)
        ask, _ = _script(["a", "o", "o", "b", "n"])
        said = []
        assert run_terminal(lp, tmp_path / "p.png", ask=ask, say=said.append, viewer=False)
        lp.close()
        assert s.done and said[-1].startswith("session complete: best P=")
        assert [(r["pref"], r["feasible"], r["satisfactory"]) for r in s.rows] == [
            (None, 1, 1), (1, 1, 1), (-1, 1, 0)]


def test_figure_adds_a_slip_row_per_further_manoeuvre():
    from wheelslip.tune.evaluate import EvalSpec, evaluate
    from wheelslip.tune.terminal import plot_pair

    spec = EvalSpec(duration=0.4, extra_scenarios=("paper-braking-mu-drop",))
    a, b = evaluate((250.0, 250.0, 1450.0), spec), evaluate((60.0, 500.0, 200.0), spec)
    assert [p.scenario for p in a.parts] == ["paper-tuning-manoeuvre", "paper-braking-mu-drop"]
    fig = plot_pair(a, b, "t")
    titles = [ax.get_title() for ax in fig.axes]
    assert titles.count("paper-braking-mu-drop") == 2 and len(fig.axes) == 10
    lines = [ax for ax in fig.axes if ax.get_title() == "paper-braking-mu-drop"][0].get_lines()
    assert len(lines) == 3 and lines[0].get_ydata().min() < -1.0  # braking: negative slip (%)
