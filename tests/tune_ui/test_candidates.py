"""Three-run questions (``candidates=3``): the best and two new candidates, the person picks the
best of three, stored as two ordinary rows; every interface and the resume give the same
session."""

from __future__ import annotations

import sqlite3
import time

import numpy as np
import pytest

from wheelslip.errors import SessionError, TunerError
from wheelslip.tune.cglisp import CGLISp
from wheelslip.tune.labels import pick_rows
from wheelslip.tune.loop import TuningLoop
from wheelslip.tune.oracle import get_oracle, run_oracle
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.session import TuningSession
from wheelslip.tune.session_plots import convergence
from wheelslip.tune.terminal import run_terminal

from .conftest import SMALL, synthetic_labels, synthetic_pref

THREE = {**SMALL, "iterations": 4, "candidates": 3}


def synthetic_pick(c) -> str:
    """The synthetic person's best of A, B, C (A kept unless another is strictly better)."""
    best = "A"
    for tag, x in (("B", c.b), ("C", c.c)):
        if synthetic_pref({"A": c.a, "B": c.b}[best], x) == -1:
            best = tag
    return best


def answer_three(s: TuningSession, n: int | None = None) -> list:
    """Answer up to ``n`` three-run questions like the synthetic person."""
    shown = []
    while (c := s.current()) is not None and (n is None or len(shown) < n):
        shown.append(c)
        s.answer(synthetic_pick(c), synthetic_labels(c.b),
                 synthetic_labels(c.a) if c.a_labels is None else None,
                 c_labels=synthetic_labels(c.c))
    return shown


def _rows(s):
    return [(r["x"], r["best"], r["pref"], r["feasible"], r["satisfactory"]) for r in s.rows]


def test_optimizer_proposes_two_per_question_and_replays_them():
    opt = CGLISp([-1, -1], [1, 1], n_initial=5, max_evals=21, seed=3, candidates=3)
    picked_c = 0
    while not opt.done:
        xs, best = opt.ask_question()
        assert len(xs) == (1 if opt.n_evals == 0 else 2)
        if len(xs) == 1 or best is None:
            opt.tell(None)
            continue
        # the best of three, told as pick_rows says
        f = [float(np.sum((np.asarray(v) - [0.3, -0.2]) ** 2)) for v in (best, *xs)]
        pick = int(np.argmin(f)) if min(f) < f[0] else 0
        (pb, nb), (pc, _) = pick_rows(pick)
        np.testing.assert_array_equal(opt.ask()[0], xs[0])
        opt.tell(pb, against_next=nb)
        np.testing.assert_array_equal(opt.ask()[0], xs[1])
        opt.tell(pc)
        picked_c += pick == 2
        np.testing.assert_array_equal(opt.best, (best, *xs)[pick])
    assert picked_c >= 1  # the deferred row (B against C) was exercised
    assert opt.best is not None and np.sum((opt.best - [0.3, -0.2]) ** 2) < 0.05
    with pytest.raises(TunerError, match="against_next is for the first new sample"):
        CGLISp([-1, -1], [1, 1], n_initial=5, max_evals=21, candidates=3).tell(
            None, against_next=True)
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


def test_three_run_calibration_keeps_the_shape_near_the_default():
    """With picks of three told as pairwise rows the leave-one-out calibration chose wide
    surrogates on the reference grid; a three-run session calibrates within a factor 2."""
    from wheelslip.tune.cglisp import THREE_RUN_THETAS

    pairwise = CGLISp([-1, -1], [1, 1], n_initial=5, max_evals=21, seed=3)
    assert pairwise.thetas.min() < 0.2 and pairwise.thetas.max() > 4.0  # the reference grid
    opt = CGLISp([-1, -1], [1, 1], n_initial=5, max_evals=41, seed=3, candidates=3)
    np.testing.assert_array_equal(opt.thetas, THREE_RUN_THETAS)
    seen = set()
    while not opt.done:
        xs, best = opt.ask_question()
        if len(xs) == 1 or best is None:
            opt.tell(None)
            continue
        # a bumpy objective, so that the calibration has something to choose
        f = [float(np.sum(np.sin(4 * np.asarray(v)) + np.asarray(v) ** 2)) for v in (best, *xs)]
        pick = int(np.argmin(f)) if min(f) < f[0] else 0
        (pb, nb), (pc, _) = pick_rows(pick)
        opt.tell(pb, against_next=nb)
        opt.tell(pc)
        seen.add(opt.theta)
    assert seen and all(0.5 <= t <= 2.0 for t in seen)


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
    # the rows say the pick: B against A (or against C when C is best), C against the best
    for c in shown:
        b_row, c_row = rows[c.b_index], rows[c.c_index]
        pick = synthetic_pick(c)
        assert (b_row["best"], b_row["pref"], c_row["best"], c_row["pref"]) == {
            "A": (c.a_index, 1, c.a_index, 1), "B": (c.a_index, -1, c.b_index, 1),
            "C": (c.c_index, 1, c.a_index, -1)}[pick]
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
    with pytest.raises(TunerError, match="expected the best of three"):
        s.answer("D")
    with pytest.raises(TunerError, match="expected the best of three"):
        s.answer(-1)  # a pairwise code is not a pick
    with pytest.raises(TunerError, match="c_labels"):
        s.answer("C", c_labels=("yes", True))
    assert s.n_samples == 0
    two = new_session("two.sqlite")
    with pytest.raises(TunerError, match="c_labels are for three-run questions"):
        two.answer("A", c_labels=(True, True))
    with pytest.raises(TunerError, match="preference"):
        two.answer("C")
    assert two.n_samples == 0


def test_oracle_answers_three_runs_as_it_judges_pairs(new_session):
    s = new_session("three.sqlite", **THREE)
    o = get_oracle("engineer")
    with Evaluator(s.spec.eval_spec, workers=0) as ev:
        run_oracle(s, o, ev)
        rows = s.rows
        for q in range(4):  # each question's rows are the oracle's pick among its three runs
            b_row, c_row = rows[2 * q + 1], rows[2 * q + 2]
            a_row = rows[b_row["best"] if b_row["best"] != c_row["sample"] else c_row["best"]]
            runs = [ev.result(r["x"]) for r in (a_row, b_row, c_row)]
            pick = o.pick(*runs)
            (pb, nb), (pc, _) = pick_rows({"A": 0, "B": 1, "C": 2, "same": None}[pick])
            assert (b_row["pref"], b_row["best"] == c_row["sample"], c_row["pref"]) == (
                pb, nb, pc)
            for r, run in zip((b_row, c_row), runs[1:], strict=True):
                assert (bool(r["feasible"]), bool(r["satisfactory"])) == o.labels(run)
    assert len(rows) == 9 and all(r["metrics"]["score"] is not None for r in rows)


def _ev(score_terms, finished=True, osc=0.0):
    """An Evaluation whose oracle score is ``score_terms`` (slip RMS error only)."""
    from wheelslip.tune.evaluate import Evaluation

    return Evaluation((0.0,), {"slip_rms_error": score_terms, "oscillation_index": osc},
                      None if finished else "diverged")


@pytest.mark.parametrize(("errors", "osc", "expected"), [
    ((0.010, 0.010, 0.010), (0, 0, 0), "same"),      # all within the tie
    ((0.010, 0.005, 0.007), (0, 0, 0), "B"),
    ((0.010, 0.007, 0.005), (0, 0, 0), "C"),
    ((0.010, 0.0100001, 0.020), (0, 0, 0), "A"),     # A kept: nothing better by more than tie
    ((0.010, 0.005, 0.004), (0, 0.5, 0), "C"),       # B rings: infeasible loses
    ((0.010, 0.005, 0.004), (0.5, 0.5, 0), "C"),
    ((0.003, 0.009, 0.008), (0.5, 0, 0), "C"),       # infeasible A loses to feasible B, C
])
def test_oracle_pick(errors, osc, expected):
    o = get_oracle("engineer")
    assert o.pick(*(_ev(e, osc=x) for e, x in zip(errors, osc, strict=True))) == expected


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
                while (spec_on and len(loop._spec) < 4 and c.k < s.spec.iterations
                       and time.monotonic() < deadline):
                    time.sleep(0.02)
                if spec_on and c.k < s.spec.iterations:  # let the speculations finish
                    for f in list(loop._spec.values()):
                        f.result(timeout=60)
                before = s.optimizer
                loop.answer(synthetic_pick(c), k=c.k)
                adopted += s.optimizer is not before
            with pytest.raises(TunerError, match="complete"):
                loop.answer("A")
            loop.close()
        results.append(_rows(s))
        if spec_on:
            assert adopted == 2  # every question but the last had its speculation adopted
        s.close()
    assert results[0] == results[1]


def test_terminal_asks_for_the_best_of_three(tmp_path):
    s = TuningSession.open(tmp_path / "t.sqlite", **{**THREE, "iterations": 2})
    answers = iter(["zz", "c", "", "", "n",   # not an answer; C best; labels A, B, C
                    "b", "u", "o"])           # B best; labels B, C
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
    assert [r["best"] for r in rows] == [None, 2, 0, 2, 3]
    assert (rows[2]["feasible"], rows[2]["satisfactory"]) == (True, False)
    assert (rows[3]["feasible"], rows[4]["feasible"]) == (False, True)
    assert prompts[0].startswith("Which is best?  [a] A   [b] B   [c] C")
    assert prompts[1] == prompts[0]
    assert (tmp_path / "t.png").stat().st_size > 0
    s.close()


def test_web_state_and_answer_of_a_three_run_question(tmp_path):
    from wheelslip.tune.web.server import TuneServer

    from .test_web import _post, _ready_state

    s = TuningSession.open(tmp_path / "w.sqlite", **THREE)
    with Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e, speculate=False)
        srv = TuneServer(loop, "127.0.0.1", 0).start()
        try:
            st = _ready_state(srv)
            assert st["c"]["sample"] == 2 and "traces" in st["c"]
            code, res, _ = _post(srv, {"k": 1, "pref": "D"})
            assert code == 400 and "best of three" in res["error"]
            code, res, _ = _post(srv, {"k": 1, "pref": "B",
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
