"""TuningLoop: prefetch and speculation never change what is stored or shown."""

from __future__ import annotations

import time

import numpy as np
import pytest

from wheelslip.errors import TunerError
from wheelslip.tune.evaluate import candidate_overrides, evaluate
from wheelslip.tune.loop import TuningLoop
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.session import TuningSession

from .conftest import SMALL, synthetic_labels, synthetic_pref


def _drive(loop: TuningLoop, pause: float = 0.0) -> list:
    shown = []
    while (c := loop.comparison()) is not None:
        ev_a, ev_b = loop.evaluations(timeout=60)
        np.testing.assert_array_equal(ev_a.x, c.a)
        shown.append((c.k, c.a.tolist(), c.b.tolist()))
        if pause:
            time.sleep(pause)  # the person looks: the speculations finish meanwhile
        loop.answer(synthetic_pref(c.a, c.b), synthetic_labels(c.b),
                    synthetic_labels(c.a) if c.a_labels is None else None, k=c.k)
    return shown


def test_speculation_gives_the_same_session_as_none(tmp_path):
    results = []
    for name, spec_on, workers in (("plain", False, 0), ("spec", True, 0), ("pool", True, 2)):
        s = TuningSession.open(tmp_path / f"{name}.sqlite", **{**SMALL, "iterations": 5})
        with Evaluator(s.spec.eval_spec, workers=workers) as e:
            loop = TuningLoop(s, e, speculate=spec_on)
            shown = _drive(loop, pause=0.2 if spec_on else 0.0)
            loop.close()
        results.append((shown, [(r["x"], r["best"], r["pref"], r["feasible"],
                                 r["satisfactory"]) for r in s.rows]))
        s.close()
    assert results[0] == results[1] == results[2]


def test_matching_speculation_is_adopted(tmp_path):
    s = TuningSession.open(tmp_path / "s.sqlite", **SMALL)
    with Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e)
        # answer comparisons with the proposed labels: the speculated optimiser is taken over
        adopted = 0
        while (c := loop.comparison()) is not None:
            loop.evaluations()
            deadline = time.monotonic() + 30
            while len(loop._spec) < 3 and c.k < s.spec.iterations and time.monotonic() < deadline:
                time.sleep(0.02)
            before = s.optimizer
            loop.answer("B")
            adopted += s.optimizer is not before
        loop.close()
    assert adopted == SMALL["iterations"] - 1  # every answer but the last had a speculation
    s.close()


def test_stale_or_bad_answers_are_refused(tmp_path):
    s = TuningSession.open(tmp_path / "s.sqlite", **SMALL)
    with Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e, speculate=False)
        loop.answer("a", k=1)
        with pytest.raises(TunerError, match="expected an answer to comparison 2, received one "
                                             "for comparison 1"):
            loop.answer("a", k=1)
        with pytest.raises(TunerError, match="preference"):
            loop.answer("better", k=2)
        with pytest.raises(TunerError, match="b_labels"):
            loop.answer("a", b_labels=("yes", True), k=2)
        assert s.n_answered == 1
        loop.close()
    s.close()


def test_default_labels_follow_the_run(tmp_path):
    s = TuningSession.open(tmp_path / "s.sqlite", **SMALL)
    with Evaluator(s.spec.eval_spec) as e:
        loop = TuningLoop(s, e, speculate=False)
        loop.answer("same")
        ev_a = e.result(s.rows[0]["x"])
        assert s.rows[0]["feasible"] == ev_a.finished
        loop.close()
    s.close()


def test_evaluation_holds_metrics_and_decimated_traces():
    ev = evaluate((250.0, 250.0, 1450.0))
    assert ev.finished and ev.metrics["slip_rms_error"] > 0
    assert 0 <= ev.metrics["oscillation_index"] < 1
    n = len(ev.traces["t"])
    assert 500 <= n <= 1000 and all(len(v) == n for v in ev.traces.values())
    assert ev.traces["t"][-1] == pytest.approx(14.0, abs=0.05)


def test_candidate_overrides_are_checked():
    assert candidate_overrides((1.5, 2.0, 30.0)) == {"controller": {"mpc": {"P": 1.5, "Q": 2.0,
                                                                              "N": 30}}}
    with pytest.raises(TunerError, match="N: expected an integer"):
        candidate_overrides((1.0, 1.0, 10.5))
    with pytest.raises(TunerError, match="expected 3 values"):
        candidate_overrides((1.0, 1.0))
