"""Three-run questions (``candidates=3``): the best and two new candidates, two answers per
question, stored as ordinary rows; every interface and the resume give the same session."""

from __future__ import annotations

import sqlite3
import time

import numpy as np
import pytest

from wheelslip.errors import SessionError, TunerError
from wheelslip.tune.cglisp import CGLISp
from wheelslip.tune.loop import TuningLoop
from wheelslip.tune.oracle import get_oracle, run_oracle
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.session import TuningSession
from wheelslip.tune.session_plots import convergence
from wheelslip.tune.terminal import run_terminal

from .conftest import SMALL, synthetic_labels, synthetic_pref

THREE = {**SMALL, "iterations": 4, "candidates": 3}


def _better(a, b, pref):
    return b if pref == -1 else a


def answer_three(s: TuningSession, n: int | None = None) -> list:
    """Answer up to ``n`` three-run questions like the synthetic person."""
    shown = []
    while (c := s.current()) is not None and (n is None or len(shown) < n):
        shown.append(c)
        pref = synthetic_pref(c.a, c.b)
        s.answer(pref, synthetic_labels(c.b),
                 synthetic_labels(c.a) if c.a_labels is None else None,
                 c_pref=synthetic_pref(_better(c.a, c.b, pref), c.c),
                 c_labels=synthetic_labels(c.c))
    return shown


def _rows(s):
    return [(r["x"], r["best"], r["pref"], r["feasible"], r["satisfactory"]) for r in s.rows]


def _quadratic_pref(x, best):
    f = lambda v: float(np.sum((np.asarray(v) - [0.3, -0.2]) ** 2))  # noqa: E731
    return None if best is None else (0 if abs(f(x) - f(best)) < 1e-9 else
                                      (-1 if f(x) < f(best) else 1))


def test_optimizer_proposes_two_per_question_and_replays_them():
    opt = CGLISp([-1, -1], [1, 1], n_initial=5, max_evals=21, seed=3, candidates=3)
    while not opt.done:
        xs, _ = opt.ask_question()
        assert len(xs) == (1 if opt.n_evals == 0 else 2)
        for x in xs:  # told in order: each against the best after the one before
            np.testing.assert_array_equal(opt.ask()[0], x)
            opt.tell(_quadratic_pref(x, opt.best))
    assert opt.best is not None and np.sum((opt.best - [0.3, -0.2]) ** 2) < 0.05
    assert [opt.question_of(i) for i in range(7)] == [1, 1, 1, 2, 2, 3, 3]
    again = CGLISp([-1, -1], [1, 1], n_initial=5, max_evals=21, seed=3, candidates=3)
    again.replay(opt.history, verify=True)  # every active sample recomputed bit for bit
    np.testing.assert_array_equal(again.best, opt.best)
    for stop in (7, 8, 13, 14):  # a replay that ends inside a question proposes what was shown
        part = CGLISp([-1, -1], [1, 1], n_initial=5, max_evals=21, seed=3, candidates=3)
        part.replay(opt.history[:stop])
        np.testing.assert_array_equal(part.ask()[0], opt.history[stop].x)
    # the two samples of a question differ, the second proposed without the first's answer
    h = opt.history
    assert all(h[i].x != h[i + 1].x for i in range(5, 20, 2))


@pytest.mark.parametrize(("kw", "message"), [
    (dict(candidates=4), "candidates: expected 2 or 3"),
    (dict(candidates=True), "candidates: expected 2 or 3"),
    (dict(candidates=3, n_initial=2), "n_initial: expected at least candidates=3"),
])
def test_optimizer_refuses_bad_candidates(kw, message):
    with pytest.raises(TunerError, match=message):
        CGLISp([0, 0], [1, 1], **{"n_initial": 4, "max_evals": 10, **kw})


def test_session_stores_two_rows_per_question_and_resumes(new_session, tmp_path):
    s = new_session("three.sqlite", **THREE)
    assert s.spec.max_evals == 2 * THREE["iterations"] + 1
    first = s.current()
    assert (first.k, first.a_index, first.b_index, first.c_index) == (1, 0, 1, 2)
    shown = answer_three(s, 2)
    assert s.n_samples == 5 and s.n_answered == 2
    rows = s.rows
    # C's row is against the better of A and B
    for c in shown:
        b_row, c_row = rows[c.b_index], rows[c.c_index]
        assert b_row["best"] == c.a_index
        assert c_row["best"] == (c.b_index if b_row["pref"] == -1 else c.a_index)
    nxt = s.current()
    s.close()
    with TuningSession.open(tmp_path / "three.sqlite") as again:
        c = again.current()
        assert (c.k, c.b_index, c.c_index) == (3, 5, 6)
        np.testing.assert_array_equal(c.b, nxt.b)
        np.testing.assert_array_equal(c.c, nxt.c)
        answer_three(again)
        resumed = _rows(again)
    with TuningSession.open(tmp_path / "whole.sqlite", **THREE) as whole:
        answer_three(whole)
        assert _rows(whole) == resumed
        assert whole.done and whole.n_answered == THREE["iterations"]
        assert convergence(whole)["k"] == [1, 2, 3, 4]  # one entry per question
    with pytest.raises(SessionError, match=r"created with candidates=3, requested "
                                           r"candidates=2 \(--candidates\)"):
        TuningSession.open(tmp_path / "three.sqlite", candidates=2)


def test_session_refuses_incomplete_or_misplaced_answers(new_session):
    s = new_session("three.sqlite", **THREE)
    with pytest.raises(TunerError, match="three-run question needs c_pref"):
        s.answer("A")
    with pytest.raises(TunerError, match="c_labels"):
        s.answer("A", c_pref="B", c_labels=("yes", True))
    assert s.n_samples == 0
    two = new_session("two.sqlite")
    with pytest.raises(TunerError, match="c_pref and c_labels are for three-run questions"):
        two.answer("A", c_pref="B")
    assert two.n_samples == 0


def test_oracle_answers_three_runs_as_it_judges_pairs(new_session):
    s = new_session("three.sqlite", **THREE)
    o = get_oracle("engineer")
    with Evaluator(s.spec.eval_spec, workers=0) as ev:
        run_oracle(s, o, ev)
        rows = s.rows
        for r in rows[1:]:  # every stored preference is the oracle's verdict on that pair
            a, b = ev.result(rows[r["best"]]["x"]), ev.result(r["x"])
            assert r["pref"] == o.prefer(a, b)
            assert (bool(r["feasible"]), bool(r["satisfactory"])) == o.labels(b)
    assert len(rows) == 9 and all(r["metrics"]["score"] is not None for r in rows)


def test_loop_speculation_gives_the_same_three_run_session(tmp_path):
    results = []
    for name, spec_on in (("plain", False), ("spec", True)):
        s = TuningSession.open(tmp_path / f"{name}.sqlite", **{**THREE, "iterations": 3})
        adopted = 0
        with Evaluator(s.spec.eval_spec, workers=0) as e:
            loop = TuningLoop(s, e, speculate=spec_on)
            while (c := loop.comparison()) is not None:
                runs = loop.evaluations(timeout=60)
                assert len(runs) == 3
                deadline = time.monotonic() + 60
                while (spec_on and len(loop._spec) < 9 and c.k < s.spec.iterations
                       and time.monotonic() < deadline):
                    time.sleep(0.02)
                if spec_on and c.k < s.spec.iterations:  # let the speculations finish
                    for f in list(loop._spec.values()):
                        f.result(timeout=60)
                before = s.optimizer
                pref = synthetic_pref(c.a, c.b)
                loop.answer(pref, k=c.k, c_pref=synthetic_pref(_better(c.a, c.b, pref), c.c))
                adopted += s.optimizer is not before
            with pytest.raises(TunerError, match="complete"):
                loop.answer("A", c_pref="A")
            loop.close()
        results.append(_rows(s))
        if spec_on:
            assert adopted == 2  # every question but the last had its speculation adopted
        s.close()
    assert results[0] == results[1]


def test_terminal_asks_a_second_question_about_c(tmp_path):
    s = TuningSession.open(tmp_path / "t.sqlite", **{**THREE, "iterations": 2})
    answers = iter(["a", "zz", "c", "", "", "n",   # A vs B: A; C vs A: C; labels A, B, C
                    "b", "a", "b", "u", "o"])      # A vs B: B; 'a' is not an answer; B wins
    prompts = []

    def ask(p):
        prompts.append(p)
        return next(answers)

    with Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e, speculate=False)
        assert run_terminal(loop, tmp_path / "t.png", ask=ask, say=lambda m: None,
                            viewer=False)
        loop.close()
    rows = s.rows
    assert [r["pref"] for r in rows] == [None, 1, -1, -1, 1]
    assert [r["best"] for r in rows] == [None, 0, 0, 2, 3]
    assert (rows[2]["feasible"], rows[2]["satisfactory"]) == (True, False)
    assert (rows[3]["feasible"], rows[4]["feasible"]) == (False, True)
    assert "And C against A?" in prompts[1] and "And C against B?" in prompts[7]
    assert (tmp_path / "t.png").stat().st_size > 0
    s.close()


def test_web_state_and_answer_of_a_three_run_question(tmp_path):
    from .test_web import _post, _ready_state

    from wheelslip.tune.web.server import TuneServer

    s = TuningSession.open(tmp_path / "w.sqlite", **THREE)
    with Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e, speculate=False)
        srv = TuneServer(loop, "127.0.0.1", 0).start()
        try:
            st = _ready_state(srv)
            assert st["c"]["sample"] == 2 and "traces" in st["c"]
            code, res, _ = _post(srv, {"k": 1, "pref": "B", "b": {"unstable": False,
                                                                "acceptable": True}})
            assert code == 400 and "c_pref" in res["error"]
            code, res, _ = _post(srv, {"k": 1, "pref": "B", "c_pref": "A",
                                       "c": {"unstable": True, "acceptable": False}})
            assert code == 200 and res["next"] == 2
            st = _ready_state(srv)
            assert (st["k"], st["b"]["sample"], st["c"]["sample"]) == (2, 3, 4)
        finally:
            srv.stop()
            loop.close()
    con = sqlite3.connect(s.path)
    got = con.execute("SELECT sample, best, pref, feasible FROM answers").fetchall()
    con.close()
    assert got == [(0, None, None, 1), (1, 0, -1, 1), (2, 1, 1, 0)]
    s.close()
