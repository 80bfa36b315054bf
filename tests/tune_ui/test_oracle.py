"""The virtual engineer: scoring rule, labels, determinism of a whole oracle tuning."""

from __future__ import annotations

import math

import pytest

from wheelslip.errors import TunerError
from wheelslip.tune.evaluate import Evaluation
from wheelslip.tune.oracle import ORACLES, Oracle, get_oracle, paper_vs_oracle, run_oracle
from wheelslip.tune.pool import Evaluator
from wheelslip.tune.session import TuningSession

BASE = {
    "slip_rms_error": 0.01, "overshoot_onset_pp": 1.5, "overshoot_mu_change_pp": 3.0,
    "settling_time_s": 0.2, "torque_rate_rms_Nmps": 2000.0, "oscillation_index": 0.02,
    "active_time_s": 10.0, "esc_event_end_error_rms": 0.004,
}


def ev(**changes) -> Evaluation:
    return Evaluation((250.0, 250.0, 1450.0), {**BASE, **changes}, None)


DIVERGED = Evaluation((1.0, 1.0, 10.0), {}, "vx became nan at t = 1.2 s")
ENGINEER = ORACLES["engineer"]


@pytest.mark.parametrize("key", ["slip_rms_error", "overshoot_onset_pp", "overshoot_mu_change_pp",
                                 "settling_time_s", "torque_rate_rms_Nmps",
                                 "esc_event_end_error_rms"])
def test_halving_any_scored_metric_is_preferred(key):
    better = ev(**{key: BASE[key] / 2})
    assert ENGINEER.prefer(ev(), better) == -1  # B (candidate) better
    assert ENGINEER.prefer(better, ev()) == 1  # A (best) better
    assert ENGINEER.score(better) < ENGINEER.score(ev())


def test_score_is_the_weighted_log_sum():
    e = ev()
    expected = sum(w * math.log(BASE[k] + ENGINEER.floors[k]) for k, w in ENGINEER.weights.items())
    assert ENGINEER.score(e) == pytest.approx(expected, rel=1e-12)


def test_preference_depends_on_ratios_not_absolute_values():
    # scaling a metric (and its floor) for both runs leaves the decision unchanged
    o = Oracle("t", ENGINEER.weights, floors={k: 0.0 for k in ENGINEER.floors} | {
        "settling_time_s": 1e-9})
    a, b = ev(), ev(slip_rms_error=0.008, torque_rate_rms_Nmps=2300.0)
    d1 = o.score(b) - o.score(a)
    a10 = ev(slip_rms_error=0.1)
    b10 = ev(slip_rms_error=0.08, torque_rate_rms_Nmps=2300.0)
    assert o.score(b10) - o.score(a10) == pytest.approx(d1, rel=1e-12)


def test_small_differences_are_about_the_same_and_symmetric():
    a, b = ev(), ev(slip_rms_error=0.0101)
    assert ENGINEER.prefer(a, b) == 0 and ENGINEER.prefer(b, a) == 0
    c = ev(slip_rms_error=0.02)
    assert ENGINEER.prefer(a, c) == -ENGINEER.prefer(c, a) != 0


def test_unstable_runs_are_infeasible_and_lose():
    wild = ev(oscillation_index=0.5, slip_rms_error=0.001)  # tracks well, but rings
    assert not ENGINEER.feasible(wild) and not ENGINEER.feasible(DIVERGED)
    assert ENGINEER.labels(ev()) == (True, True)
    assert ENGINEER.labels(ev(oscillation_index=0.08)) == (True, False)
    assert ENGINEER.prefer(ev(), wild) == 1 and ENGINEER.prefer(wild, ev()) == -1
    assert ENGINEER.prefer(ev(), DIVERGED) == 1 and ENGINEER.prefer(DIVERGED, ev()) == -1
    assert ENGINEER.prefer(DIVERGED, DIVERGED) == 0
    assert ENGINEER.score(DIVERGED) == math.inf


def test_never_settling_counts_as_the_active_time():
    assert ENGINEER.prefer(ev(settling_time_s=None), ev()) == -1


def test_unknown_oracle_is_refused():
    with pytest.raises(TunerError, match="oracle: expected one of engineer, tracker"):
        get_oracle("intern")


def _oracle_rows(path):
    with TuningSession.open(path, iterations=4, n_initial=3, duration=1.0, seed=2) as s:
        with Evaluator(s.spec.eval_spec) as e:
            out = run_oracle(s, "engineer", e)
        rows = [(r["x"], r["best"], r["pref"], r["feasible"], r["satisfactory"]) for r in s.rows]
        return rows, out


def test_oracle_tuning_is_deterministic(tmp_path):
    rows1, out1 = _oracle_rows(tmp_path / "a.sqlite")
    rows2, out2 = _oracle_rows(tmp_path / "b.sqlite")
    assert rows1 == rows2 and len(rows1) == 5
    assert out1["best"] == out2["best"] and out1["metrics"] == out2["metrics"]
    # every stored answer is the oracle's verdict on freshly simulated runs
    from wheelslip.tune.evaluate import EvalSpec

    with Evaluator(EvalSpec(duration=1.0, seed=2)) as e:
        for x, best, pref, feasible, satisfactory in rows1[1:]:
            a, b = e.result(rows1[best][0]), e.result(x)
            assert ENGINEER.prefer(a, b) == pref
            assert ENGINEER.labels(b) == (bool(feasible), bool(satisfactory))


def test_paper_vs_oracle_reports_both(tmp_path):
    r = paper_vs_oracle(tmp_path / "o.sqlite", iterations=3, n_initial=2, seed=0)
    assert r["paper"] == {"P": 250.0, "Q": 250.0, "N": 1450.0}
    assert set(r["found"]) == {"P", "Q", "N"} and r["preference"] in ("found", "paper", "same")
    assert {row["metric"] for row in r["rows"]} >= {"slip_rms_error", "torque_rate_rms_Nmps"}
    # the found parameters are the session's best, and a resume only reads the finished session
    again = paper_vs_oracle(tmp_path / "o.sqlite", iterations=3, n_initial=2, seed=0)
    assert again["found"] == r["found"] and again["metrics"] == r["metrics"]


def test_the_comparison_a_person_reads_is_in_pp_and_names_both_columns():
    from wheelslip.tune.oracle import display_rows, format_comparison

    result = {
        "oracle": "engineer", "iterations": 3, "seed": 0, "scenario": "s",
        "found": {"P": 1.0, "Q": 2.0, "N": 3.0}, "paper": {"P": 250.0, "Q": 250.0, "N": 1450.0},
        "rows": [{"metric": "slip_rms_error", "found": 0.007458, "paper": 0.0081},
                 {"metric": "oscillation_index", "found": 0.005, "paper": None}],
        "score": {"found": -0.1, "paper": -0.2}, "preference": "found",
    }
    rows = display_rows(result)
    assert rows[0] == ("slip RMS error (pp)", pytest.approx(0.7458), pytest.approx(0.81))
    assert rows[1][0] == "oscillation index (% of T_max)" and rows[1][2] is None
    text = format_comparison(result)
    assert "0.007458" not in text and "0.7458" in text
    assert "found P, Q, N" in text and "paper's P, Q, N" in text and "simulated here" in text
    assert all("(" in line for line in text.splitlines()[3:-1])  # every metric with its unit


def test_answers_csv_columns_say_their_unit(tmp_path):
    import csv

    f = tmp_path / "o.sqlite"
    paper_vs_oracle(f, iterations=2, n_initial=2, seed=0)
    from wheelslip.tune.session_export import export_session

    header = next(csv.reader((export_session(f, tmp_path / "x")["csv"]).open()))
    assert "slip_rms_error_frac" in header and "slip_rms_error" not in header
    assert "oscillation_index_frac" in header and "overshoot_onset_pp" in header


def test_several_manoeuvres_are_all_judged():
    """The score sums the manoeuvres; a run that diverges or oscillates on any one of them makes
    the candidate infeasible; a better second manoeuvre alone decides a preference."""
    two = ev()
    two.others = [ev()]
    assert ENGINEER.score(two) == pytest.approx(2 * ENGINEER.score(ev()))
    better = ev()
    better.others = [ev(slip_rms_error=BASE["slip_rms_error"] / 2)]
    assert ENGINEER.prefer(two, better) == -1
    broken = ev()
    broken.others = [DIVERGED]
    assert not broken.finished and not ENGINEER.feasible(broken)
    assert ENGINEER.prefer(broken, two) == -1 and math.isinf(ENGINEER.score(broken))
    ringing = ev()
    ringing.others = [ev(oscillation_index=0.5)]
    assert ENGINEER.labels(ringing) == (False, False)
    assert "manoeuvres" in better.stored_metrics()


def _robust(name, scenario="paper-tuning-manoeuvre", lost=False, diverged=None, **changes):
    r = Evaluation((250.0, 250.0, 1450.0), {} if diverged else {**BASE, "lost_control": lost,
                                                               **changes}, diverged,
                   scenario=scenario, perturbation=name)
    return r


def _with_robust(*runs, **changes):
    e = ev(**changes)
    e.scenario = "paper-tuning-manoeuvre"
    e.robust = list(runs)
    return e


def test_a_slow_estimator_loses_although_it_tracks_better():
    """The estimator's accuracy is scored beside tracking: a candidate that tracks 10 % better
    but whose optimal-slip estimate ends its events three times as far off loses (the ESC gain
    at its lower bound in the tuning that lost cars)."""
    slow = ev(slip_rms_error=0.009, esc_event_end_error_rms=0.012)
    assert ENGINEER.prefer(ev(), slow) == 1 and ENGINEER.prefer(slow, ev()) == -1
    assert ORACLES["tracker"].weights["esc_event_end_error_rms"] > 0
    # without an estimator (no such metric) the term is the same for every candidate
    a, b = ev(esc_event_end_error_rms=None), ev(esc_event_end_error_rms=None)
    assert ENGINEER.score(a) == ENGINEER.score(b)


def test_losing_the_car_in_any_run_of_the_robustness_set_is_infeasible():
    safe = _with_robust(_robust("grip"), _robust("delay"))
    assert ENGINEER.labels(safe) == (True, True) and safe.safe
    for bad in (_robust("delay", lost=True), _robust("delay", diverged="vx became nan")):
        unsafe = _with_robust(_robust("grip"), bad, slip_rms_error=0.001)  # tracks far better
        assert not unsafe.safe and unsafe.lost_runs == ["delay on paper-tuning-manoeuvre"]
        assert ENGINEER.labels(unsafe) == (False, False)
        assert ENGINEER.prefer(safe, unsafe) == 1 and ENGINEER.prefer(unsafe, safe) == -1
        assert ENGINEER.pick(unsafe, safe, safe) == "B"
    # the nominal run losing the car is infeasible too
    assert not ENGINEER.feasible(ev(lost_control=True))
    stored = _with_robust(_robust("grip"), _robust("delay", lost=True)).stored_metrics()
    assert [(r["run"], r["lost_control"]) for r in stored["robustness"]] == [
        ("grip", False), ("delay", True)]


def test_the_perturbed_runs_count_as_much_as_the_nominal_one():
    """Each manoeuvre's perturbed runs add their mean score: two perturbed runs equal to the
    nominal one double the score, and a candidate that is better on the perturbed cars only is
    preferred."""
    plain = _with_robust()
    two = _with_robust(_robust("grip"), _robust("delay"))
    assert ENGINEER.score(two) == pytest.approx(2 * ENGINEER.score(plain), rel=1e-12)
    better = _with_robust(_robust("grip"), _robust("delay", slip_rms_error=0.005))
    assert ENGINEER.prefer(two, better) == -1
    expected = ENGINEER.score(plain) + 0.5 * (ENGINEER.score(ev()) + ENGINEER.score(
        ev(slip_rms_error=0.005)))
    assert ENGINEER.score(better) == pytest.approx(expected, rel=1e-12)


def _with_runs(nominal: dict, robust: list[dict]) -> Evaluation:
    e = Evaluation((1.0,), {**BASE, **nominal}, None, scenario="paper-tuning-manoeuvre")
    e.robust = [Evaluation((1.0,), {**BASE, **m}, None, scenario="paper-tuning-manoeuvre",
                           perturbation=f"run{i}") for i, m in enumerate(robust)]
    return e


def test_from_a_reference_a_candidate_tracking_worse_loses_whatever_its_score():
    """Started from the team's configuration, the engineer trades smoothness for tracking only
    above what the configuration gives: a much smoother candidate whose slip RMS is worse in
    most of the runs both made (a large gain in one does not make up for it) loses to the
    reference, and to a candidate that is no worse; without a reference the score alone
    decides."""
    from dataclasses import replace

    ref = _with_runs({}, [{}, {}])
    smoother = _with_runs({"torque_rate_rms_Nmps": 500.0, "slip_rms_error": 0.0104},
                          [{"slip_rms_error": 0.0104}, {"slip_rms_error": 0.006}])
    assert ENGINEER.prefer(ref, smoother) == -1  # by score alone it wins
    o = replace(ENGINEER, reference=ref)
    assert o.keeps(ref) and not o.keeps(smoother)
    assert o.prefer(ref, smoother) == 1 and o.prefer(smoother, ref) == -1
    level = _with_runs({"torque_rate_rms_Nmps": 1900.0, "slip_rms_error": 0.0099},
                       [{"slip_rms_error": 0.0101}, {"slip_rms_error": 0.0099}])
    assert o.keeps(level) and o.prefer(smoother, level) == -1
    # the estimate's error counts the same way, as the verification measures it (the largest
    # event-end error from the 5th event; BASE has none: the reference's are 0.004)
    for r in (ref, smoother, level):
        for run in (r, *r.robust):
            run.metrics["esc_event_end_error_max"] = 0.004
    vague = _with_runs({"esc_event_end_error_max": 0.006, "torque_rate_rms_Nmps": 500.0},
                       [{"esc_event_end_error_max": 0.0045}, {}])
    assert not o.keeps(vague) and o.pick(ref, vague, smoother) == "A"
    assert o.pick(vague, smoother, level) == "C"


def test_a_session_started_from_the_configuration_is_judged_against_it(tmp_path):
    """Every answer of a session with a start is the verdict of the oracle that holds the
    start as its reference, and the best it ends on keeps to it."""
    from dataclasses import replace

    start = (250.0, 250.0, 1450.0)
    with TuningSession.open(tmp_path / "s.sqlite", iterations=5, n_initial=3, duration=1.5,
                            seed=1, start=start) as s:
        with Evaluator(s.spec.eval_spec) as e:
            run_oracle(s, "engineer", e)
            o = replace(ENGINEER, reference=e.result(start))
            rows = s.rows
            assert tuple(rows[0]["x"]) == start
            for r in rows[1:]:
                assert o.prefer(e.result(rows[r["best"]]["x"]), e.result(r["x"])) == r["pref"]
            assert o.keeps(e.result(s.best))
