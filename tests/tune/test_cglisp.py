"""C-GLISp ask/tell: determinism, replay, integer variables, bad input, short benchmarks."""

import numpy as np
import pytest

import wheelslip.tune as tune
from wheelslip.errors import TunerError, WheelslipError
from wheelslip.tune import Answer, CGLISp
from wheelslip.tune.benchmarks import (
    PROBLEMS,
    compare,
    format_benchmark,
    get_problem,
    run_benchmark,
    run_problem,
)

CAMEL = PROBLEMS["camel_six_humps"]


def drive(opt, problem, n):
    """Answer n questions with the synthetic comparator; return the asked pairs."""
    asked = []
    for _ in range(n):
        x, best = opt.ask()
        asked.append((x.copy(), None if best is None else best.copy()))
        pref = None if best is None else compare(problem, x, best)
        opt.tell(pref, feasible=problem.feasible(x), satisfactory=problem.satisfactory(x))
    return asked


def small(seed=0, **kw):
    kw = {"n_initial": 6, "max_evals": 16, "seed": seed} | kw
    return CGLISp(CAMEL.lower, CAMEL.upper, **kw)


def test_package_exports_the_optimiser():
    assert tune.CGLISp is CGLISp


def test_first_ask_has_no_best_and_ask_is_idempotent():
    opt = small()
    x0, best = opt.ask()
    assert best is None and opt.best is None
    np.testing.assert_array_equal(opt.ask()[0], x0)
    opt.tell(None)
    np.testing.assert_array_equal(opt.best, x0)
    drive(opt, CAMEL, 7)  # into the active phase
    a = opt.ask()
    b = opt.ask()
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_same_seed_same_sequence_other_seed_other_sequence():
    a = drive(small(seed=3), CAMEL, 12)
    b = drive(small(seed=3), CAMEL, 12)
    c = drive(small(seed=4), CAMEL, 12)
    for (xa, ba), (xb, bb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(xa, xb)
        if ba is not None:
            np.testing.assert_array_equal(ba, bb)
    assert not np.array_equal(a[0][0], c[0][0])
    assert not np.array_equal(a[-1][0], c[-1][0])


def test_best_follows_the_answers_and_history_is_plain_data():
    opt = small()
    drive(opt, CAMEL, 10)
    h = opt.history
    assert len(h) == 10 and h[0].best is None and h[0].pref is None
    best = 0
    for k, a in enumerate(h[1:], start=1):
        assert a.best == best
        if a.pref == -1:
            best = k
    assert opt.best_index == best
    np.testing.assert_array_equal(opt.best, h[best].x)
    d = h[3].to_dict()
    assert set(d) == {"x", "best", "pref", "feasible", "satisfactory"}
    assert isinstance(d["x"], list) and Answer.coerce(d) == h[3]


def test_replay_equals_live_run():
    live = small(seed=7)
    drive(live, CAMEL, 12)  # crosses a calibration step (n_initial) and several acquisitions
    x_live, best_live = live.ask()
    stored = [a.to_dict() for a in live.history]
    # bools stored as 0/1, as SQLite does
    stored = [d | {"feasible": int(d["feasible"]), "satisfactory": int(d["satisfactory"])}
              for d in stored]
    for verify in (False, True):
        resumed = small(seed=7).replay(stored, verify=verify)
        x, best = resumed.ask()
        np.testing.assert_array_equal(x, x_live)
        np.testing.assert_array_equal(best, best_live)
        assert resumed.history == live.history
        assert resumed.theta == live.theta
    # and both continue identically
    resumed = small(seed=7).replay(stored)
    rest_live = drive(live, CAMEL, 4)
    rest_res = drive(resumed, CAMEL, 4)
    for (xa, _), (xb, _) in zip(rest_live, rest_res, strict=True):
        np.testing.assert_array_equal(xa, xb)


def test_replay_refuses_foreign_answers_and_changes_nothing():
    live = small(seed=1)
    drive(live, CAMEL, 8)
    stored = [a.to_dict() for a in live.history]
    other = small(seed=2)
    with pytest.raises(TunerError, match=r"answers\[0\]\.x: expected the optimiser's sample"):
        other.replay(stored)
    assert other.history == [] and other.ask()[1] is None
    bad_best = [dict(d) for d in stored]
    bad_best[5]["best"] = 4 if stored[5]["best"] != 4 else 3
    fresh = small(seed=1)
    with pytest.raises(TunerError, match=r"answers\[5\]\.best"):
        fresh.replay(bad_best)
    assert fresh.history == []
    bad_pref = [dict(d) for d in stored]
    bad_pref[6]["pref"] = 5
    with pytest.raises(TunerError, match=r"answers\[6\]\.pref"):
        small(seed=1).replay(bad_pref)
    with pytest.raises(TunerError, match="fresh optimiser"):
        live.replay(stored)
    # active samples are checked too when verify=True
    drive(live, CAMEL, 3)
    tampered = [a.to_dict() for a in live.history]
    tampered[-1]["x"] = [0.0, 0.0]
    small(seed=1).replay(tampered)  # a valid point: accepted as stored
    with pytest.raises(TunerError, match=r"answers\[10\]\.x"):
        small(seed=1).replay(tampered, verify=True)


def test_integer_variables_come_out_integer_and_in_bounds():
    def f(x):  # optimum near x = (0.3, 7), an integer horizon-like variable in [1, 12]
        return (x[0] - 0.3) ** 2 + 0.05 * (x[1] - 7.0) ** 2

    opt = CGLISp([-1.0, 1.0], [1.0, 12.0], integer=[1], n_initial=6, max_evals=18, seed=0)
    seen = []
    while not opt.done:
        x, best = opt.ask()
        seen.append(x)
        pref = None
        if best is not None:
            pref = -1 if f(x) < f(best) - 1e-9 else (1 if f(x) > f(best) + 1e-9 else 0)
        opt.tell(pref)
    X = np.array(seen)
    assert np.all(X[:, 1] == np.round(X[:, 1]))
    assert np.all((X[:, 1] >= 1) & (X[:, 1] <= 12) & (np.abs(X[:, 0]) <= 1))
    assert len({tuple(x) for x in X}) == len(X)  # no sample proposed twice
    assert abs(opt.best[1] - 7.0) <= 2.0


@pytest.mark.parametrize(
    "pref, match",
    [(2, "pref: expected -1"), (True, "pref"), (None, "pref"), ("better", "pref"), (0.5, "pref")],
)
def test_bad_preference_is_refused_and_nothing_is_lost(pref, match):
    opt = small()
    drive(opt, CAMEL, 8)
    before = (list(opt.history), opt.ask()[0].copy())
    with pytest.raises(TunerError, match=match) as e:
        opt.tell(pref)
    assert isinstance(e.value, WheelslipError) and "\n" not in str(e.value)
    assert opt.history == before[0]
    np.testing.assert_array_equal(opt.ask()[0], before[1])
    opt.tell(1)  # a valid answer still goes through
    assert len(opt.history) == 9


def test_bad_flags_and_options_are_refused():
    opt = small()
    with pytest.raises(TunerError, match="feasible: expected True or False"):
        opt.tell(None, feasible="yes")
    with pytest.raises(TunerError, match="satisfactory"):
        opt.tell(None, satisfactory=2)
    assert opt.history == []
    with pytest.raises(TunerError, match=r"bounds\[0\]: expected lower < upper"):
        CGLISp([1.0, 0.0], [1.0, 1.0])
    with pytest.raises(TunerError, match="max_evals"):
        CGLISp([0.0], [1.0], n_initial=13, max_evals=10)
    with pytest.raises(TunerError, match="n_initial"):
        CGLISp([0.0], [1.0], n_initial=1)
    with pytest.raises(TunerError, match="seed"):
        CGLISp([0.0], [1.0], seed=-1)


def test_budget_is_enforced():
    opt = CGLISp([0.0], [1.0], n_initial=3, max_evals=5, seed=0)
    for _ in range(5):
        x, best = opt.ask()
        opt.tell(None if best is None else (-1 if x[0] < best[0] else 1))
    assert opt.done
    with pytest.raises(TunerError, match="max_evals=5"):
        opt.ask()
    with pytest.raises(TunerError, match="max_evals=5"):
        opt.tell(1)


def test_unknown_problem_is_refused():
    with pytest.raises(TunerError, match="problem: expected one of"):
        get_problem("rosenbrock")


def test_benchmark_optima_are_right():
    """The stated optima are feasible points with the stated values, and no better grid point."""
    for p in PROBLEMS.values():
        assert p.feasible(p.x_opt) and p.satisfactory(p.x_opt)
        assert p.f(p.x_opt) == pytest.approx(p.f_opt, abs=2e-3)
        g0 = np.linspace(p.lower[0], p.upper[0], 201)
        g1 = np.linspace(p.lower[1], p.upper[1], 201)
        vals = [p.f(np.array([a, b])) for a in g0 for b in g1
                if p.feasible(np.array([a, b])) and p.satisfactory(np.array([a, b]))]
        assert min(vals) >= p.f_opt - 1e-3


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_short_run_improves_on_initial_design_and_ends_feasible(name):
    """CI version of the benchmark: 2 seeds, 20 evaluations."""
    p = PROBLEMS[name]
    for seed in (0, 1):
        opt = run_problem(name, seed, max_evals=20, n_initial=13)
        X = [np.array(a.x) for a in opt.history]
        good = [p.f(x) for x in X[:13] if p.feasible(x) and p.satisfactory(x)]
        best = opt.best
        assert p.feasible(best) and p.satisfactory(best)
        assert p.f(best) < min(good, default=np.inf)
        active_good = np.mean([p.feasible(x) and p.satisfactory(x) for x in X[13:]])
        assert active_good > len(good) / 13  # the constraint model steers the search


def test_run_benchmark_reports_per_seed_results():
    r = run_benchmark("mishra_bird", seeds=[0], max_evals=15, n_initial=13)
    assert r["n_runs"] == 1 and len(r["runs"]) == 1
    run = r["runs"][0]
    assert set(run) >= {"seed", "f_best", "success", "s_per_iter_mean", "s_per_iter_max"}
    assert run["f_best"] == pytest.approx(PROBLEMS["mishra_bird"].f(np.array(run["x_best"])))
    assert "successes" in format_benchmark(r)


@pytest.mark.slow
@pytest.mark.parametrize("name, at_least", [("mishra_bird", 8), ("camel_six_humps", 4)])
def test_full_benchmark(name, at_least):
    """10 seeds, 50 evaluations, 13 initial samples (reference glis: 5-7/10 and 1/10)."""
    r = run_benchmark(name, seeds=range(10), max_evals=50, n_initial=13)
    print(format_benchmark(r))
    assert r["successes"] >= at_least
    assert r["s_per_iter_mean"] < 0.5


def test_a_start_point_is_sample_zero_and_the_rest_of_the_design_stays():
    start = [0.25, -0.5]
    plain, started = small(seed=5), small(seed=5, start=start)
    a, b = drive(plain, CAMEL, 6), drive(started, CAMEL, 6)  # the whole initial design
    np.testing.assert_array_equal(b[0][0], start)
    for (xa, _), (xb, _) in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(xa, xb)
    resumed = small(seed=5, start=start).replay([h.to_dict() for h in started.history],
                                                verify=True)
    np.testing.assert_array_equal(resumed.ask()[0], started.ask()[0])


def test_the_best_leaves_the_start_only_for_a_better_point():
    """Started at the optimum of the synthetic comparator, the best never moves; started
    elsewhere, every best it moves to is better than the start."""
    opt = small(seed=2, start=CAMEL.x_opt, max_evals=14)
    drive(opt, CAMEL, 14)
    assert opt.best_index == 0
    for start in ([0.3, 0.3], [-1.0, 0.2], [1.5, 0.8]):
        opt = small(seed=2, start=start, max_evals=14)
        drive(opt, CAMEL, 14)
        assert opt.best_index == 0 or compare(CAMEL, opt.best, np.array(start)) == -1


@pytest.mark.parametrize("start, match", [([9.0, 0.0], r"start\[0\]: expected a value in"),
                                          ([0.0], "expected 2 finite values"),
                                          ([0.0, float("nan")], "finite")])
def test_a_start_off_the_bounds_is_refused(start, match):
    with pytest.raises(TunerError, match=match):
        small(start=start)
